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
from a model config.

Every kernel is ``numba.njit(cache=True)``: compiled once per machine and cached on disk
(``NUMBA_CACHE_DIR``); :func:`warm_up` compiles them outside any timed region.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "horizon_steps",
    "derivative",
    "rollout_states",
    "rollout_positions",
    "perturbed_positions",
    "warm_up",
    "model_coefficients",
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


@njit(cache=True, inline="always")
def _thrust_direction(rx: float, ry: float, rz: float) -> tuple[float, float, float]:
    """Third column of exp([r]): the body z axis in the world frame."""
    th2 = rx * rx + ry * ry + rz * rz
    if th2 < 0.49:
        # Taylor series of sin(th)/th and (1 - cos th)/th^2 up to th^8 (error < 1e-9 for th < 0.7 rad):
        # no sqrt/sin/cos in the inner loop (tilts are <= 0.4 rad in flight).
        s = 1.0 - th2 / 6.0 * (1.0 - th2 / 20.0 * (1.0 - th2 / 42.0 * (1.0 - th2 / 72.0)))
        c1 = 0.5 * (1.0 - th2 / 12.0 * (1.0 - th2 / 30.0 * (1.0 - th2 / 56.0 * (1.0 - th2 / 90.0))))
        c = 1.0 - th2 * c1
    else:
        th = math.sqrt(th2)
        s = math.sin(th) / th
        c = math.cos(th)
        c1 = (1.0 - c) / th2
    # R e_z = cos(th) e_z + sin(th)/th (r x e_z) + (1 - cos th)/th^2 r_z r
    return s * ry + c1 * rz * rx, -s * rx + c1 * rz * ry, c + c1 * rz * rz


@njit(cache=True, inline="always")
def _f(vx, vy, vz, rx, ry, rz, wx, wy, wz, u0, u1, u2, k_drag, k_p1, k_p2, k_p3, k_d, g, comp):
    """f(x, u) on scalars (the position does not enter): returns (p', v', r', w') as 12 floats.

    ``comp`` selects the collective: 0 the paper's Eq. 13, 1 tilt-compensated (module docstring)."""
    bx, by, bz = _thrust_direction(rx, ry, rz)
    if comp:
        thrust = (g + k_p1 * (u0 - vz) + k_drag * vz) / max(bz, MIN_COS_TILT)
    else:
        thrust = g + k_p1 * (u0 - vz)
    return (
        vx,
        vy,
        vz,
        -k_drag * vx + bx * thrust,
        -k_drag * vy + by * thrust,
        -k_drag * vz + bz * thrust - g,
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


@njit(cache=True)
def derivative(x: np.ndarray, u: np.ndarray, coef: np.ndarray, out: np.ndarray) -> None:
    """Write f(x, u) (12,) into ``out``; see the module docstring for the equations."""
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
        a = _f(vx, vy, vz, rx, ry, rz, wx, wy, wz, u0, u1, u2, k_drag, k_p1, k_p2, k_p3, k_d, g, comp)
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


def warm_up() -> None:
    """Compile (or load from the cache) every kernel of this module; call it outside timed regions."""
    x = np.zeros(12)
    u = np.zeros(3)
    coef = np.array([0.3, 3.0, 100.0, 10.0, 15.0, 9.81])
    out = np.empty(12)
    derivative(x, u, coef, out)
    rollout_states(x, u, coef, 0.02, 2)
    rollout_positions(x, u, coef, 0.02, 2)
    perturbed_positions(x, u, coef, 0.02, 2, np.full(3, 1e-3))
    compensated = np.append(coef, 1.0)
    rollout_states(x, u, compensated, 0.02, 2)
    rollout_positions(x, u, compensated, 0.02, 2)
    perturbed_positions(x, u, compensated, 0.02, 2, np.full(3, 1e-3))
