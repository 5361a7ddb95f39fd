"""The shield's quadrotor model and its RK4 extrapolation, compiled with numba.

State ``x = [p (m), v (m/s), r (rotation vector, rad), w (rad/s)]`` (12,), command
``u = [u1 vertical velocity (m/s), u2 roll (rad), u3 pitch (rad)]`` (3,)::

    p' = v
    v' = -k_drag v + R(r) [0, 0, a]^T - [0, 0, g]^T
    r' = w
    w' = [k_p2 (u2 - r_x) - k_d w_x,  k_p2 (u3 - r_y) - k_d w_y,  -k_p3 w_z]

with the collective thrust per unit mass ``a`` of one of two structures:

* the paper's Eq. 13 (with gravity restored): ``a = g + k_p1 (u1 - v_z)``;
* tilt-compensated (``tilt_compensation``): ``a = (g + k_p1 (u1 - v_z) + k_drag v_z) / cos(tilt)``, the
  collective of an onboard vertical-velocity loop that divides by the cosine of the tilt (floored at 0.5)
  and cancels the vertical drag, so that ``v_z' = k_p1 (u1 - v_z)`` at any tilt.

``R(r) = exp([r])`` (Rodrigues); only its third column (the thrust direction, whose z component is
cos(tilt)) is needed.  The coefficient vector ``coef`` is ``(k_drag, k_p1, k_p2, k_p3, k_d, g)`` (Eq. 13)
or ``(k_drag, k_p1, k_p2, k_p3, k_d, g, 1.0)`` (tilt-compensated); :func:`model_coefficients` builds it
from a model config.  An 11-entry vector ``(..., g, comp, d_x, d_y, d_z, s)`` (``comp`` 0 or 1 selects the
collective) adds a constant world-frame acceleration bias ``d`` (m/s^2) to v' and multiplies the
collective by the thrust scale ``s`` (-; the ratio of the true to the modelled thrust acceleration: a mass,
rotor-gain or battery error), the disturbance observer's estimate (:mod:`aca_gym.shields.observer`)::

    v' = -k_drag v + s R(r) [0, 0, a]^T - [0, 0, g]^T + d

:func:`with_bias` builds it.  A constant bias does not change the equations of the sensitivities dp/du,
only the path they are evaluated along; the scale multiplies every derivative of the thrust term.  With
s = 1 and d = 0 every kernel returns the unbiased model's numbers bit for bit (x 1.0 and + 0.0 are exact).

Every kernel is ``numba.njit(cache=True)``: compiled once per machine and cached on disk
(``NUMBA_CACHE_DIR``); :func:`warm_up` compiles them outside any timed region.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from aca_gym.constants import GRAVITY
from aca_gym.shields.config import HORIZON_PER_HALF_RISE  # re-exported: its home before the config field

__all__ = [
    "horizon_steps",
    "tilt_half_rise_time",
    "HORIZON_PER_HALF_RISE",
    "derivative",
    "rollout_states",
    "rollout_positions",
    "perturbed_positions",
    "position_sensitivity",
    "rollout_with_sensitivity",
    "sensitivity_at",
    "warm_up",
    "model_coefficients",
    "with_bias",
    "thrust_acceleration",
    "MIN_COS_TILT",
]

#: Floor (-) of cos(tilt) in the tilt-compensated collective (the onboard controller's own floor).
MIN_COS_TILT = 0.5


def model_coefficients(model: object, tilt_compensation: bool | None = None) -> np.ndarray:
    """The compiled model's coefficient vector (6,) or (7,) of a model config (see the module docstring).

    Parameters
    ----------
    model : ModelConfig
        Provides ``coefficients`` ``(k_drag, k_p1, k_p2, k_p3, k_d, g)`` and ``tilt_compensation``.
    tilt_compensation : bool, optional
        Overrides the model's structure.
    """
    if tilt_compensation is None:
        tilt_compensation = bool(model.tilt_compensation)
    coef = [float(c) for c in model.coefficients]
    return np.array(coef + [1.0] if tilt_compensation else coef, dtype=np.float64)


def with_bias(coef: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """The 11-entry coefficient vector of ``coef`` (6, 7, 10 or 11) with the observer's estimate ``bias``.

    Parameters
    ----------
    coef : numpy.ndarray
        A coefficient vector of :func:`model_coefficients` (or one with an estimate, which is replaced).
    bias : array_like, shape (3,) or (4,)
        ``(d_x, d_y, d_z)``: world-frame acceleration added to v' (m/s^2), with the thrust scale 1; or
        ``(d_x, d_y, d_z, s)``: the same and the thrust scale s (-) that multiplies the collective.
    """
    bias = np.asarray(bias, dtype=np.float64)
    if bias.shape not in ((3,), (4,)):
        raise ValueError(f"bias has shape {bias.shape}; it must be (3,) (d_x, d_y, d_z) or (4,) (d_x, d_y, d_z, s)")
    comp = float(coef[6]) if coef.shape[0] > 6 else 0.0
    out = np.empty(11)
    out[:6] = coef[:6]
    out[6] = comp
    out[7:10] = bias[:3]
    out[10] = bias[3] if bias.shape[0] == 4 else 1.0
    return out


def horizon_steps(tau: float, step: float) -> tuple[int, float]:
    """Number of RK4 steps and their length (s) so that the steps end exactly at ``tau`` and are <= ``step``.

    Parameters
    ----------
    tau : float
        Horizon (s), > 0.
    step : float
        Largest allowed step (s), > 0.
    """
    n = max(1, int(math.ceil(tau / step - 1e-9)))
    return n, tau / n


def _expm2(m: np.ndarray) -> np.ndarray:
    """exp(m) of a 2 x 2 matrix (scaling and squaring of a degree-16 Taylor sum)."""
    squarings = max(0, int(math.ceil(math.log2(max(float(np.abs(m).sum()), 1e-300)))) + 1)
    scaled = m / 2.0**squarings
    term = np.eye(2)
    out = np.eye(2)
    for k in range(1, 17):
        term = term @ scaled / k
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out


def tilt_half_rise_time(k_p2: float, k_d: float, limit: float = 60.0) -> float:
    """Time (s) the model's tilt takes to reach half of a commanded step from rest.

    The attitude rows of the model, r'' = k_p2 (u - r) - k_d r', for a unit step of u: the error e = r - 1 obeys
    the linear system (e, e')' = A (e, e'), stepped exactly by exp(A dt) (stable for any damping), with steps of
    at most 1 ms, 1 % of 1 / sqrt(k_p2) and limit / 20,000; the crossing is interpolated within a step.

    Parameters
    ----------
    k_p2 : float
        Attitude stiffness (1/s^2), > 0.
    k_d : float
        Attitude rate damping (1/s), >= 0.
    limit : float
        Returned (s) if half the step is not reached by then.
    """
    if not k_p2 > 0.0:
        raise ValueError(f"k_p2 = {k_p2} 1/s^2 must be > 0")
    if not k_d >= 0.0:
        raise ValueError(f"k_d = {k_d} 1/s must be >= 0")
    dt = min(1e-3, 0.01 / math.sqrt(k_p2), limit / 20000.0)
    step = _expm2(np.array([[0.0, 1.0], [-k_p2, -k_d]]) * dt)
    a, b, c, d = float(step[0, 0]), float(step[0, 1]), float(step[1, 0]), float(step[1, 1])
    e, rate, t = -1.0, 0.0, 0.0
    while t < limit:
        e_next, rate = a * e + b * rate, c * e + d * rate
        if e_next >= -0.5:
            return t + dt * (-0.5 - e) / (e_next - e)
        e, t = e_next, t + dt
    return limit


@njit(cache=True, inline="always")
def _rodrigues(th2: float) -> tuple[float, float, float]:
    """(sin(th)/th, cos(th), (1 - cos th)/th^2) of th = sqrt(th2) (rad): Taylor series up to th^8 below
    th = 0.7 rad (error < 1e-9; no sqrt/sin/cos in the inner loop, tilts are <= 0.4 rad in flight), else exact.

    The series are evaluated by Estrin's scheme (independent products, a short dependency chain) with the
    reciprocals of the factorials as constants (multiplications, no divisions)."""
    if th2 < 0.49:
        t2 = th2 * th2
        s = (1.0 - th2 * (1.0 / 6.0)) + t2 * ((1.0 / 120.0 - th2 * (1.0 / 5040.0)) + t2 * (1.0 / 362880.0))
        c1 = (0.5 - th2 * (1.0 / 24.0)) + t2 * ((1.0 / 720.0 - th2 * (1.0 / 40320.0)) + t2 * (1.0 / 3628800.0))
        c_hi = 1.0 / 40320.0 - th2 * (1.0 / 3628800.0)
        c = (1.0 - 0.5 * th2) + t2 * ((1.0 / 24.0 - th2 * (1.0 / 720.0)) + t2 * c_hi)
        return s, c, c1
    th = math.sqrt(th2)
    c = math.cos(th)
    return math.sin(th) / th, c, (1.0 - c) / th2


@njit(cache=True, inline="always")
def _thrust_direction(rx: float, ry: float, rz: float) -> tuple[float, float, float]:
    """Third column of exp([r]): the body z axis in the world frame."""
    s, c, c1 = _rodrigues(rx * rx + ry * ry + rz * rz)
    # R e_z = cos(th) e_z + sin(th)/th (r x e_z) + (1 - cos th)/th^2 r_z r
    return s * ry + c1 * rz * rx, -s * rx + c1 * rz * ry, c + c1 * rz * rz


@njit(cache=True, inline="always")
def _f(vx, vy, vz, rx, ry, rz, wx, wy, wz, u0, u1, u2, k_drag, k_p1, k_p2, k_p3, k_d, g, comp, dx, dy, dz, ts):
    """f(x, u) on scalars (the position does not enter): returns (p', v', r', w') as 12 floats.

    ``comp`` selects the collective: 0 the paper's Eq. 13, 1 tilt-compensated (module docstring);
    (dx, dy, dz) is the constant acceleration bias (m/s^2) added to v', ``ts`` the thrust scale (-) that
    multiplies the collective (1: the model's own thrust; x 1.0 is exact, so 1 reproduces the unscaled model
    bit for bit)."""
    bx, by, bz = _thrust_direction(rx, ry, rz)
    if comp:
        thrust = (g + k_p1 * (u0 - vz) + k_drag * vz) / max(bz, MIN_COS_TILT) * ts
    else:
        thrust = (g + k_p1 * (u0 - vz)) * ts
    return (
        vx,
        vy,
        vz,
        -k_drag * vx + bx * thrust + dx,
        -k_drag * vy + by * thrust + dy,
        -k_drag * vz + bz * thrust - g + dz,
        wx,
        wy,
        wz,
        k_p2 * (u1 - rx) - k_d * wx,
        k_p2 * (u2 - ry) - k_d * wy,
        -k_p3 * wz,
    )


@njit(cache=True, inline="always")
def _compensated(coef: np.ndarray) -> bool:
    """Whether a coefficient vector selects the tilt-compensated collective (a 7th entry != 0)."""
    return coef.shape[0] > 6 and coef[6] != 0.0


@njit(cache=True, inline="always")
def _bias(coef: np.ndarray) -> tuple[float, float, float]:
    """The constant acceleration bias (m/s^2, world frame) of a coefficient vector: entries 7-9, else 0."""
    if coef.shape[0] > 9:
        return coef[7], coef[8], coef[9]
    return 0.0, 0.0, 0.0


@njit(cache=True, inline="always")
def _scale(coef: np.ndarray) -> float:
    """The thrust scale (-) of a coefficient vector: entry 10, else 1."""
    if coef.shape[0] > 10:
        return coef[10]
    return 1.0


@njit(cache=True)
def derivative(x: np.ndarray, u: np.ndarray, coef: np.ndarray, out: np.ndarray) -> None:
    """Write f(x, u) (12,) into ``out``; see the module docstring for the equations."""
    dx, dy, dz = _bias(coef)
    ts = _scale(coef)
    f = _f(
        x[3],
        x[4],
        x[5],
        x[6],
        x[7],
        x[8],
        x[9],
        x[10],
        x[11],
        u[0],
        u[1],
        u[2],
        coef[0],
        coef[1],
        coef[2],
        coef[3],
        coef[4],
        coef[5],
        _compensated(coef),
        dx,
        dy,
        dz,
        ts,
    )
    for i in range(12):
        out[i] = f[i]


@njit(cache=True)
def _integrate_into(x0: np.ndarray, u: np.ndarray, coef: np.ndarray, dt: float, n_steps: int, out: np.ndarray) -> None:
    """Classical RK4 on scalars (registers, no temporaries) under the constant command ``u``.

    Writes the first ``out.shape[1]`` state entries (3: positions, 12: full states) at t = 0, dt, ...,
    n_steps dt into ``out`` (n_steps + 1, 3 or 12).
    """
    m = out.shape[1]
    k_drag, k_p1, k_p2, k_p3, k_d, g = coef[0], coef[1], coef[2], coef[3], coef[4], coef[5]
    comp = _compensated(coef)
    dx, dy, dz = _bias(coef)
    ts = _scale(coef)
    u0, u1, u2 = u[0], u[1], u[2]
    x = np.empty(12)  # the state, unpacked into scalars for the loop
    for i in range(12):
        x[i] = x0[i]
    for i in range(m):
        out[0, i] = x[i]
    px, py, pz, vx, vy, vz = x[0], x[1], x[2], x[3], x[4], x[5]
    rx, ry, rz, wx, wy, wz = x[6], x[7], x[8], x[9], x[10], x[11]
    h = 0.5 * dt
    c = dt / 6.0
    for k in range(n_steps):
        a = _f(vx, vy, vz, rx, ry, rz, wx, wy, wz, u0, u1, u2, k_drag, k_p1, k_p2, k_p3, k_d, g, comp, dx, dy, dz, ts)
        b = _f(
            vx + h * a[3],
            vy + h * a[4],
            vz + h * a[5],
            rx + h * a[6],
            ry + h * a[7],
            rz + h * a[8],
            wx + h * a[9],
            wy + h * a[10],
            wz + h * a[11],
            u0,
            u1,
            u2,
            k_drag,
            k_p1,
            k_p2,
            k_p3,
            k_d,
            g,
            comp,
            dx,
            dy,
            dz,
            ts,
        )
        e = _f(
            vx + h * b[3],
            vy + h * b[4],
            vz + h * b[5],
            rx + h * b[6],
            ry + h * b[7],
            rz + h * b[8],
            wx + h * b[9],
            wy + h * b[10],
            wz + h * b[11],
            u0,
            u1,
            u2,
            k_drag,
            k_p1,
            k_p2,
            k_p3,
            k_d,
            g,
            comp,
            dx,
            dy,
            dz,
            ts,
        )
        d = _f(
            vx + dt * e[3],
            vy + dt * e[4],
            vz + dt * e[5],
            rx + dt * e[6],
            ry + dt * e[7],
            rz + dt * e[8],
            wx + dt * e[9],
            wy + dt * e[10],
            wz + dt * e[11],
            u0,
            u1,
            u2,
            k_drag,
            k_p1,
            k_p2,
            k_p3,
            k_d,
            g,
            comp,
            dx,
            dy,
            dz,
            ts,
        )
        px += c * (a[0] + 2.0 * b[0] + 2.0 * e[0] + d[0])
        py += c * (a[1] + 2.0 * b[1] + 2.0 * e[1] + d[1])
        pz += c * (a[2] + 2.0 * b[2] + 2.0 * e[2] + d[2])
        vx += c * (a[3] + 2.0 * b[3] + 2.0 * e[3] + d[3])
        vy += c * (a[4] + 2.0 * b[4] + 2.0 * e[4] + d[4])
        vz += c * (a[5] + 2.0 * b[5] + 2.0 * e[5] + d[5])
        rx += c * (a[6] + 2.0 * b[6] + 2.0 * e[6] + d[6])
        ry += c * (a[7] + 2.0 * b[7] + 2.0 * e[7] + d[7])
        rz += c * (a[8] + 2.0 * b[8] + 2.0 * e[8] + d[8])
        wx += c * (a[9] + 2.0 * b[9] + 2.0 * e[9] + d[9])
        wy += c * (a[10] + 2.0 * b[10] + 2.0 * e[10] + d[10])
        wz += c * (a[11] + 2.0 * b[11] + 2.0 * e[11] + d[11])
        out[k + 1, 0], out[k + 1, 1], out[k + 1, 2] = px, py, pz
        if m == 12:
            out[k + 1, 3], out[k + 1, 4], out[k + 1, 5] = vx, vy, vz
            out[k + 1, 6], out[k + 1, 7], out[k + 1, 8] = rx, ry, rz
            out[k + 1, 9], out[k + 1, 10], out[k + 1, 11] = wx, wy, wz


@njit(cache=True)
def rollout_states(x0: np.ndarray, u: np.ndarray, coef: np.ndarray, dt: float, n_steps: int) -> np.ndarray:
    """States (n_steps + 1, 12) at t = 0, dt, ..., n_steps dt under the constant command ``u``."""
    out = np.empty((n_steps + 1, 12))
    _integrate_into(x0, u, coef, dt, n_steps, out)
    return out


@njit(cache=True)
def rollout_positions(x0: np.ndarray, u: np.ndarray, coef: np.ndarray, dt: float, n_steps: int) -> np.ndarray:
    """Positions (n_steps + 1, 3) (m) of the predicted path p̂(t) = c(g(x0, u, t))."""
    out = np.empty((n_steps + 1, 3))
    _integrate_into(x0, u, coef, dt, n_steps, out)
    return out


@njit(cache=True)
def thrust_acceleration(x: np.ndarray, u: np.ndarray, coef: np.ndarray) -> tuple[float, float, float]:
    """The unscaled model's thrust acceleration R(r) e_z a (m/s^2, world frame, 3 floats) in state ``x`` (12,)
    under ``u`` (3,): the term of v' that the thrust scale multiplies (the derivative of v' by s)."""
    lin = _linearisation(x[5], x[6], x[7], x[8], u[0], coef[0], coef[1], coef[5], _compensated(coef), 1.0)
    return lin[0] * lin[4], lin[1] * lin[4], lin[2] * lin[4]


@njit(cache=True)
def perturbed_positions(
    x0: np.ndarray, u: np.ndarray, coef: np.ndarray, dt: float, n_steps: int, h: np.ndarray
) -> np.ndarray:
    """Central-difference sensitivity G(t) = dp/du (n_steps + 1, 3, 3) of the path at every step.

    ``G[k, :, j] = (p(t_k; u + h_j e_j) - p(t_k; u - h_j e_j)) / (2 h_j)``, from 6 rollouts.
    """
    plus = np.empty((n_steps + 1, 3))
    minus = np.empty((n_steps + 1, 3))
    G = np.empty((n_steps + 1, 3, 3))
    up = u.copy()
    for j in range(3):
        up[:] = u
        up[j] = u[j] + h[j]
        _integrate_into(x0, up, coef, dt, n_steps, plus)
        up[j] = u[j] - h[j]
        _integrate_into(x0, up, coef, dt, n_steps, minus)
        inv = 0.5 / h[j]
        for k in range(n_steps + 1):
            for i in range(3):
                G[k, i, j] = (plus[k, i] - minus[k, i]) * inv
    return G


@njit(cache=True, inline="always")
def _thrust_direction_jacobian(rx: float, ry: float, rz: float) -> tuple:
    """d(R(r) e_z)/dr (9 entries, row-major), of the same formula (series or Rodrigues) as :func:`_thrust_direction`."""
    th2 = rx * rx + ry * ry + rz * rz
    s, c, c1 = _rodrigues(th2)
    if th2 < 0.49:
        # Derivatives (by th2) of the series of s and c1, and of c = 1 - th2 c1.
        t2 = th2 * th2
        ds = (th2 * (1.0 / 60.0) - 1.0 / 6.0) + t2 * (th2 * (1.0 / 90720.0) - 1.0 / 1680.0)
        dc1 = (th2 * (1.0 / 360.0) - 1.0 / 24.0) + t2 * (th2 * (1.0 / 907200.0) - 1.0 / 13440.0)
        dc = -c1 - th2 * dc1
    else:
        ds = (c - s) / (2.0 * th2)
        dc = -0.5 * s
        dc1 = (0.5 * s - c1) / th2
    # b = (s ry + c1 rz rx, -s rx + c1 rz ry, c + c1 rz^2), s, c, c1 functions of th2 = |r|^2.
    gx = ds * ry + dc1 * rz * rx
    gy = -ds * rx + dc1 * rz * ry
    gz = dc + dc1 * rz * rz
    return (
        2.0 * rx * gx + c1 * rz,
        2.0 * ry * gx + s,
        2.0 * rz * gx + c1 * rx,
        2.0 * rx * gy - s,
        2.0 * ry * gy + c1 * rz,
        2.0 * rz * gy + c1 * ry,
        2.0 * rx * gz,
        2.0 * ry * gz,
        2.0 * rz * gz + 2.0 * c1 * rz,
    )


@njit(cache=True, inline="always")
def _linearisation(vz, rx, ry, rz, u0, k_drag, k_p1, g, comp, ts):
    """What the tangent of f needs at one stage: b = R(r) e_z, its Jacobian (9, row-major), the collective
    ``thrust`` of the unscaled model, the reciprocal ``inv`` of its divisor, whether the divisor depends on the
    tilt (not floored), and the thrust scale ``ts`` that multiplies the collective and all its derivatives."""
    bx, by, bz = _thrust_direction(rx, ry, rz)
    jac = _thrust_direction_jacobian(rx, ry, rz)
    if comp:
        den = max(bz, MIN_COS_TILT)
        thrust = (g + k_p1 * (u0 - vz) + k_drag * vz) / den  # as in _f, before the scale
        inv = 1.0 / den
        tilted = bz > MIN_COS_TILT
    else:
        inv = 1.0
        thrust = g + k_p1 * (u0 - vz)
        tilted = False
    return bx, by, bz, jac, thrust, inv, tilted, ts


@njit(cache=True, inline="always")
def _tangent_vertical(t, lin, k_drag, k_p1, comp):
    """d/dt of the tangent dv/du_1 (3-tuple) of the vertical command (its d(r, w)/du_1 is 0: the attitude
    loop sees neither u_1 nor v)."""
    bx, by, bz, jac, thrust, inv, tilted, ts = lin
    if comp:
        dthrust = (k_p1 * (1.0 - t[2]) + k_drag * t[2]) * inv * ts
    else:
        dthrust = k_p1 * (1.0 - t[2]) * ts
    return -k_drag * t[0] + bx * dthrust, -k_drag * t[1] + by * dthrust, -k_drag * t[2] + bz * dthrust


@njit(cache=True, inline="always")
def _tangent_tilt(t, dr, jx, jy, jz, lin, k_drag, k_p1, comp):
    """d/dt of the tangent dv/du_j (3-tuple) of a tilt command, whose attitude tangent is ``dr`` (the tilted
    axis' angle; the other attitude entries stay 0) and (jx, jy, jz) = d(R e_z)/d(that angle)."""
    bx, by, bz, jac, thrust, inv, tilted, ts = lin
    dbx = jx * dr
    dby = jy * dr
    dbz = jz * dr
    if comp:
        dthrust = (k_drag - k_p1) * t[2] * inv
        if tilted:
            dthrust -= thrust * inv * dbz
    else:
        dthrust = -k_p1 * t[2]
    # The scaled collective ts * thrust and its derivative ts * dthrust (ts is a constant of the rollout).
    dthrust = dthrust * ts
    thrust = thrust * ts
    return (
        -k_drag * t[0] + dbx * thrust + bx * dthrust,
        -k_drag * t[1] + dby * thrust + by * dthrust,
        -k_drag * t[2] + dbz * thrust + bz * dthrust,
    )


@njit(cache=True, inline="always")
def _tangent_attitude(att, k_p2, k_d):
    """d/dt of (d r_x/d u_2, d w_x/d u_2), equal to (d r_y/d u_3, d w_y/d u_3): the attitude loop is linear
    and the same on both axes, and the rest of d(r, w)/du stays 0."""
    return att[1], k_p2 * (1.0 - att[0]) - k_d * att[1]


@njit(cache=True, inline="always")
def _shifted3(t, h, d):
    """t + h d for 3-tuples."""
    return t[0] + h * d[0], t[1] + h * d[1], t[2] + h * d[2]


@njit(cache=True, inline="always")
def _rk4_sum3(t, c, d1, d2, d3, d4):
    """t + c (d1 + 2 d2 + 2 d3 + d4) on the first 3 entries."""
    return (
        t[0] + c * (d1[0] + 2.0 * d2[0] + 2.0 * d3[0] + d4[0]),
        t[1] + c * (d1[1] + 2.0 * d2[1] + 2.0 * d3[1] + d4[1]),
        t[2] + c * (d1[2] + 2.0 * d2[2] + 2.0 * d3[2] + d4[2]),
    )


@njit(cache=True)
def _sensitivity_into(
    x0: np.ndarray, u: np.ndarray, coef: np.ndarray, dt: float, n_steps: int, path: np.ndarray, G: np.ndarray
) -> None:
    """The RK4 rollout with its forward-mode tangents (see :func:`position_sensitivity`).

    ``G`` (n_steps + 1, 3, 3) receives dp/du at every step, ``path`` (n_steps + 1, 3) the positions (the
    same numbers as :func:`rollout_positions`: the state is integrated by the same arithmetic); with
    ``G`` of shape (1, 3, 3) and an empty ``path`` only the final G is written (into ``G[0]``).
    """
    every = G.shape[0] == n_steps + 1 and path.shape[0] == n_steps + 1
    k_drag, k_p1, k_p2, k_p3, k_d, g = coef[0], coef[1], coef[2], coef[3], coef[4], coef[5]
    comp = _compensated(coef)
    dx, dy, dz = _bias(coef)
    ts = _scale(coef)
    u0, u1, u2 = u[0], u[1], u[2]
    px, py, pz = x0[0], x0[1], x0[2]
    vx, vy, vz = x0[3], x0[4], x0[5]
    rx, ry, rz = x0[6], x0[7], x0[8]
    wx, wy, wz = x0[9], x0[10], x0[11]
    t0 = (0.0, 0.0, 0.0)  # dv/du_j at the step's start
    t1 = (0.0, 0.0, 0.0)
    t2 = (0.0, 0.0, 0.0)
    at = (0.0, 0.0)  # (d r_x/d u_2, d w_x/d u_2) = (d r_y/d u_3, d w_y/d u_3)
    p0 = (0.0, 0.0, 0.0)  # dp/du_j
    p1 = (0.0, 0.0, 0.0)
    p2 = (0.0, 0.0, 0.0)
    h = 0.5 * dt
    c = dt / 6.0
    if every:
        path[0, 0], path[0, 1], path[0, 2] = px, py, pz
        for i in range(3):
            for j in range(3):
                G[0, i, j] = 0.0
    for step in range(n_steps):
        a = _f(vx, vy, vz, rx, ry, rz, wx, wy, wz, u0, u1, u2, k_drag, k_p1, k_p2, k_p3, k_d, g, comp, dx, dy, dz, ts)
        lin = _linearisation(vz, rx, ry, rz, u0, k_drag, k_p1, g, comp, ts)
        j = lin[3]
        a0 = _tangent_vertical(t0, lin, k_drag, k_p1, comp)
        a1 = _tangent_tilt(t1, at[0], j[0], j[3], j[6], lin, k_drag, k_p1, comp)
        a2 = _tangent_tilt(t2, at[0], j[1], j[4], j[7], lin, k_drag, k_p1, comp)
        aa = _tangent_attitude(at, k_p2, k_d)
        s = (vx + h * a[3], vy + h * a[4], vz + h * a[5], rx + h * a[6], ry + h * a[7], rz + h * a[8])
        sw = (wx + h * a[9], wy + h * a[10], wz + h * a[11])
        b = _f(
            s[0],
            s[1],
            s[2],
            s[3],
            s[4],
            s[5],
            sw[0],
            sw[1],
            sw[2],
            u0,
            u1,
            u2,
            k_drag,
            k_p1,
            k_p2,
            k_p3,
            k_d,
            g,
            comp,
            dx,
            dy,
            dz,
            ts,
        )
        lin = _linearisation(s[2], s[3], s[4], s[5], u0, k_drag, k_p1, g, comp, ts)
        j = lin[3]
        q0, q1, q2 = _shifted3(t0, h, a0), _shifted3(t1, h, a1), _shifted3(t2, h, a2)
        qa = (at[0] + h * aa[0], at[1] + h * aa[1])
        b0 = _tangent_vertical(q0, lin, k_drag, k_p1, comp)
        b1 = _tangent_tilt(q1, qa[0], j[0], j[3], j[6], lin, k_drag, k_p1, comp)
        b2 = _tangent_tilt(q2, qa[0], j[1], j[4], j[7], lin, k_drag, k_p1, comp)
        ba = _tangent_attitude(qa, k_p2, k_d)
        s = (vx + h * b[3], vy + h * b[4], vz + h * b[5], rx + h * b[6], ry + h * b[7], rz + h * b[8])
        sw = (wx + h * b[9], wy + h * b[10], wz + h * b[11])
        e = _f(
            s[0],
            s[1],
            s[2],
            s[3],
            s[4],
            s[5],
            sw[0],
            sw[1],
            sw[2],
            u0,
            u1,
            u2,
            k_drag,
            k_p1,
            k_p2,
            k_p3,
            k_d,
            g,
            comp,
            dx,
            dy,
            dz,
            ts,
        )
        lin = _linearisation(s[2], s[3], s[4], s[5], u0, k_drag, k_p1, g, comp, ts)
        j = lin[3]
        r0, r1, r2 = _shifted3(t0, h, b0), _shifted3(t1, h, b1), _shifted3(t2, h, b2)
        ra = (at[0] + h * ba[0], at[1] + h * ba[1])
        e0 = _tangent_vertical(r0, lin, k_drag, k_p1, comp)
        e1 = _tangent_tilt(r1, ra[0], j[0], j[3], j[6], lin, k_drag, k_p1, comp)
        e2 = _tangent_tilt(r2, ra[0], j[1], j[4], j[7], lin, k_drag, k_p1, comp)
        ea = _tangent_attitude(ra, k_p2, k_d)
        s = (vx + dt * e[3], vy + dt * e[4], vz + dt * e[5], rx + dt * e[6], ry + dt * e[7], rz + dt * e[8])
        sw = (wx + dt * e[9], wy + dt * e[10], wz + dt * e[11])
        d = _f(
            s[0],
            s[1],
            s[2],
            s[3],
            s[4],
            s[5],
            sw[0],
            sw[1],
            sw[2],
            u0,
            u1,
            u2,
            k_drag,
            k_p1,
            k_p2,
            k_p3,
            k_d,
            g,
            comp,
            dx,
            dy,
            dz,
            ts,
        )
        lin = _linearisation(s[2], s[3], s[4], s[5], u0, k_drag, k_p1, g, comp, ts)
        j = lin[3]
        z0, z1, z2 = _shifted3(t0, dt, e0), _shifted3(t1, dt, e1), _shifted3(t2, dt, e2)
        za = (at[0] + dt * ea[0], at[1] + dt * ea[1])
        d0 = _tangent_vertical(z0, lin, k_drag, k_p1, comp)
        d1 = _tangent_tilt(z1, za[0], j[0], j[3], j[6], lin, k_drag, k_p1, comp)
        d2 = _tangent_tilt(z2, za[0], j[1], j[4], j[7], lin, k_drag, k_p1, comp)
        da = _tangent_attitude(za, k_p2, k_d)
        # dp' = dv: the position tangents gather the stages' velocity tangents.
        p0 = _rk4_sum3(p0, c, t0, q0, r0, z0)
        p1 = _rk4_sum3(p1, c, t1, q1, r1, z1)
        p2 = _rk4_sum3(p2, c, t2, q2, r2, z2)
        t0, t1, t2 = (
            _rk4_sum3(t0, c, a0, b0, e0, d0),
            _rk4_sum3(t1, c, a1, b1, e1, d1),
            _rk4_sum3(t2, c, a2, b2, e2, d2),
        )
        at = (
            at[0] + c * (aa[0] + 2.0 * ba[0] + 2.0 * ea[0] + da[0]),
            at[1] + c * (aa[1] + 2.0 * ba[1] + 2.0 * ea[1] + da[1]),
        )
        vx += c * (a[3] + 2.0 * b[3] + 2.0 * e[3] + d[3])
        vy += c * (a[4] + 2.0 * b[4] + 2.0 * e[4] + d[4])
        vz += c * (a[5] + 2.0 * b[5] + 2.0 * e[5] + d[5])
        rx += c * (a[6] + 2.0 * b[6] + 2.0 * e[6] + d[6])
        ry += c * (a[7] + 2.0 * b[7] + 2.0 * e[7] + d[7])
        rz += c * (a[8] + 2.0 * b[8] + 2.0 * e[8] + d[8])
        wx += c * (a[9] + 2.0 * b[9] + 2.0 * e[9] + d[9])
        wy += c * (a[10] + 2.0 * b[10] + 2.0 * e[10] + d[10])
        wz += c * (a[11] + 2.0 * b[11] + 2.0 * e[11] + d[11])
        if every:
            px += c * (a[0] + 2.0 * b[0] + 2.0 * e[0] + d[0])
            py += c * (a[1] + 2.0 * b[1] + 2.0 * e[1] + d[1])
            pz += c * (a[2] + 2.0 * b[2] + 2.0 * e[2] + d[2])
            path[step + 1, 0], path[step + 1, 1], path[step + 1, 2] = px, py, pz
            for i in range(3):
                G[step + 1, i, 0], G[step + 1, i, 1], G[step + 1, i, 2] = p0[i], p1[i], p2[i]
    if not every:
        for i in range(3):
            G[0, i, 0], G[0, i, 1], G[0, i, 2] = p0[i], p1[i], p2[i]


@njit(cache=True)
def position_sensitivity(x0: np.ndarray, u: np.ndarray, coef: np.ndarray, dt: float, n_steps: int) -> np.ndarray:
    """G = dp(t)/du (3, 3) at t = n_steps dt: the exact derivative of the RK4 rollout, by forward mode.

    The tangents dx/du_j are integrated with the derivative of every RK4 stage in the same loop as the
    state (on scalars, like :func:`rollout_positions`).  Of d(r, w)/du only d(r_x, w_x)/du_2 =
    d(r_y, w_y)/du_3 is not 0 (the attitude loop is linear, decoupled, and sees neither u_1 nor v), so it is
    integrated once; ``G[i, j] = d p_i / d u_j``.  It is the limit of :func:`perturbed_positions` as
    its step goes to 0, and differs from it by the central difference's truncation error, O(h^2).
    """
    G = np.empty((1, 3, 3))
    _sensitivity_into(x0, u, coef, dt, n_steps, np.empty((0, 3)), G)
    return G[0]


@njit(cache=True)
def rollout_with_sensitivity(
    x0: np.ndarray, u: np.ndarray, coef: np.ndarray, dt: float, n_steps: int, path: np.ndarray, G: np.ndarray
) -> None:
    """The predicted positions (n_steps + 1, 3) (m) into ``path`` and G(t) = dp(t)/du (n_steps + 1, 3, 3) at
    every step into ``G``, in one pass: the same numbers as :func:`rollout_positions` and
    :func:`position_sensitivity` (``G[k]`` that of ``n_steps = k``), for about the cost of the latter."""
    _sensitivity_into(x0, u, coef, dt, n_steps, path, G)


@njit(cache=True)
def sensitivity_at(
    x0: np.ndarray, u: np.ndarray, coef: np.ndarray, dt: float, t_idx: int, forward: bool, h: np.ndarray
) -> np.ndarray:
    """G = dp/du (3, 3) at step ``t_idx``: :func:`position_sensitivity` (``forward``), or central differences
    with steps ``h`` (3,) of rollouts that stop at ``t_idx`` (the same numbers as
    ``perturbed_positions(...)[t_idx]``: an RK4 step does not depend on the horizon)."""
    if forward:
        return position_sensitivity(x0, u, coef, dt, t_idx)
    plus = np.empty((t_idx + 1, 3))
    minus = np.empty((t_idx + 1, 3))
    G = np.empty((3, 3))
    up = u.copy()
    for j in range(3):
        up[:] = u
        up[j] = u[j] + h[j]
        _integrate_into(x0, up, coef, dt, t_idx, plus)
        up[j] = u[j] - h[j]
        _integrate_into(x0, up, coef, dt, t_idx, minus)
        inv = 0.5 / h[j]
        for i in range(3):
            G[i, j] = (plus[t_idx, i] - minus[t_idx, i]) * inv
    return G


def warm_up() -> None:
    """Compile (or load from the cache) every kernel of this module; call it outside timed regions."""
    x = np.zeros(12)
    u = np.zeros(3)
    coef = np.array([0.3, 3.0, 100.0, 10.0, 15.0, GRAVITY])
    out = np.empty(12)
    derivative(x, u, coef, out)
    rollout_states(x, u, coef, 0.02, 2)
    rollout_positions(x, u, coef, 0.02, 2)
    perturbed_positions(x, u, coef, 0.02, 2, np.full(3, 1e-3))
    position_sensitivity(x, u, coef, 0.02, 2)
    rollout_with_sensitivity(x, u, coef, 0.02, 2, np.empty((3, 3)), np.empty((3, 3, 3)))
    sensitivity_at(x, u, coef, 0.02, 2, True, np.full(3, 1e-3))
    sensitivity_at(x, u, coef, 0.02, 2, False, np.full(3, 1e-3))
    compensated = np.append(coef, 1.0)
    rollout_states(x, u, compensated, 0.02, 2)
    rollout_positions(x, u, compensated, 0.02, 2)
    perturbed_positions(x, u, compensated, 0.02, 2, np.full(3, 1e-3))
    position_sensitivity(x, u, compensated, 0.02, 2)
    scaled = with_bias(compensated, np.array([0.0, 0.0, 0.0, 1.0]))
    rollout_states(x, u, scaled, 0.02, 2)
    rollout_positions(x, u, scaled, 0.02, 2)
    position_sensitivity(x, u, scaled, 0.02, 2)
    rollout_with_sensitivity(x, u, scaled, 0.02, 2, np.empty((3, 3)), np.empty((3, 3, 3)))
    thrust_acceleration(x, u, scaled)
