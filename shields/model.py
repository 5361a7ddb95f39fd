"""The shield's quadrotor model (design.md section 4) and its RK4 extrapolation, compiled with numba.

State ``x = [p (m), v (m/s), r (rotation vector, rad), w (rad/s)]`` (12,), command
``u = [u1 vertical velocity (m/s), u2 roll (rad), u3 pitch (rad)]`` (3,)::

    p' = v
    v' = -k_drag v + R(r) [0, 0, g + k_p1 (u1 - v_z)]^T - [0, 0, g]^T
    r' = w
    w' = [k_p2 (u2 - r_x) - k_d w_x,  k_p2 (u3 - r_y) - k_d w_y,  -k_p3 w_z]

``R(r) = exp([r])`` (Rodrigues); only its third column (the thrust direction) is needed.  The coefficient
vector ``coef`` is ``(k_drag, k_p1, k_p2, k_p3, k_d, g)`` (``ModelConfig.coefficients``).

Every kernel is ``numba.njit(cache=True)``: compiled once per machine and cached on disk
(``NUMBA_CACHE_DIR``); :func:`warm_up` compiles them outside any timed region.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["horizon_steps", "derivative", "rollout_states", "rollout_positions",
           "perturbed_positions", "warm_up"]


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


@njit(cache=True)
def _thrust_direction(rx: float, ry: float, rz: float) -> tuple[float, float, float]:
    """Third column of exp([r]): the body z axis in the world frame."""
    th2 = rx * rx + ry * ry + rz * rz
    if th2 < 1e-12:
        s = 1.0 - th2 / 6.0
        c1 = 0.5 - th2 / 24.0
        c = 1.0 - 0.5 * th2
    else:
        th = math.sqrt(th2)
        s = math.sin(th) / th
        c = math.cos(th)
        c1 = (1.0 - c) / th2
    # R e_z = cos(th) e_z + sin(th)/th (r x e_z) + (1 - cos th)/th^2 r_z r
    return s * ry + c1 * rz * rx, -s * rx + c1 * rz * ry, c + c1 * rz * rz


@njit(cache=True)
def derivative(x: np.ndarray, u: np.ndarray, coef: np.ndarray, out: np.ndarray) -> None:
    """Write f(x, u) (12,) into ``out``; see the module docstring for the equations."""
    k_drag, k_p1, k_p2, k_p3, k_d, g = coef[0], coef[1], coef[2], coef[3], coef[4], coef[5]
    bx, by, bz = _thrust_direction(x[6], x[7], x[8])
    thrust = g + k_p1 * (u[0] - x[5])
    out[0] = x[3]
    out[1] = x[4]
    out[2] = x[5]
    out[3] = -k_drag * x[3] + bx * thrust
    out[4] = -k_drag * x[4] + by * thrust
    out[5] = -k_drag * x[5] + bz * thrust - g
    out[6] = x[9]
    out[7] = x[10]
    out[8] = x[11]
    out[9] = k_p2 * (u[1] - x[6]) - k_d * x[9]
    out[10] = k_p2 * (u[2] - x[7]) - k_d * x[10]
    out[11] = -k_p3 * x[11]


@njit(cache=True)
def _rk4_step(x: np.ndarray, u: np.ndarray, coef: np.ndarray, dt: float, k1: np.ndarray, k2: np.ndarray,
              k3: np.ndarray, k4: np.ndarray, tmp: np.ndarray) -> None:
    """Advance ``x`` in place by one classical RK4 step of ``dt`` (s)."""
    derivative(x, u, coef, k1)
    for i in range(12):
        tmp[i] = x[i] + 0.5 * dt * k1[i]
    derivative(tmp, u, coef, k2)
    for i in range(12):
        tmp[i] = x[i] + 0.5 * dt * k2[i]
    derivative(tmp, u, coef, k3)
    for i in range(12):
        tmp[i] = x[i] + dt * k3[i]
    derivative(tmp, u, coef, k4)
    for i in range(12):
        x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def rollout_states(x0: np.ndarray, u: np.ndarray, coef: np.ndarray, dt: float, n_steps: int) -> np.ndarray:
    """States (n_steps + 1, 12) at t = 0, dt, ..., n_steps dt under the constant command ``u``."""
    out = np.empty((n_steps + 1, 12))
    x = x0.copy()
    k1, k2, k3, k4, tmp = np.empty(12), np.empty(12), np.empty(12), np.empty(12), np.empty(12)
    out[0] = x
    for k in range(n_steps):
        _rk4_step(x, u, coef, dt, k1, k2, k3, k4, tmp)
        out[k + 1] = x
    return out


@njit(cache=True)
def _positions_into(x0: np.ndarray, u: np.ndarray, coef: np.ndarray, dt: float, n_steps: int,
                    out: np.ndarray) -> None:
    x = x0.copy()
    k1, k2, k3, k4, tmp = np.empty(12), np.empty(12), np.empty(12), np.empty(12), np.empty(12)
    out[0, 0], out[0, 1], out[0, 2] = x[0], x[1], x[2]
    for k in range(n_steps):
        _rk4_step(x, u, coef, dt, k1, k2, k3, k4, tmp)
        out[k + 1, 0], out[k + 1, 1], out[k + 1, 2] = x[0], x[1], x[2]


@njit(cache=True)
def rollout_positions(x0: np.ndarray, u: np.ndarray, coef: np.ndarray, dt: float, n_steps: int) -> np.ndarray:
    """Positions (n_steps + 1, 3) (m) of the predicted path p̂(t) = c(g(x0, u, t))."""
    out = np.empty((n_steps + 1, 3))
    _positions_into(x0, u, coef, dt, n_steps, out)
    return out


@njit(cache=True)
def perturbed_positions(x0: np.ndarray, u: np.ndarray, coef: np.ndarray, dt: float, n_steps: int,
                        h: np.ndarray) -> np.ndarray:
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
        _positions_into(x0, up, coef, dt, n_steps, plus)
        up[j] = u[j] - h[j]
        _positions_into(x0, up, coef, dt, n_steps, minus)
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
