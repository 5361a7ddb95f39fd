"""A disturbance observer: the model's error, estimated online from the states seen.

Every control cycle it compares the velocity measured now with the one the shield's model, with the
current estimate added, predicts for the command applied in the last cycle from the state seen then, and
folds the residual per unit time into the estimate with a first-order low-pass::

    v̂_k = v(T; x_{k-1}, u_{k-1}, estimate_{k-1})             (one control period of the corrected model)
    r_k = (v_k - v̂_k) / T                                     (m/s^2, world frame)

with T the control period and T_c the time constant, gain K = T / (T_c + T).  Two error models
(``ShieldConfig.observer_model``):

``"bias"``
    A constant world-frame acceleration d (m/s^2) added to v': ``d_k = d_{k-1} + K r_k``.

``"scale"``
    A thrust scale s (-, the ratio of the true to the modelled thrust acceleration: a mass, rotor-gain or
    battery error is of this kind; it scales the braking acceleration under tilt as much as the lift at
    hover) and a horizontal bias (d_x, d_y) (m/s^2, a wind, a gust, a drag error).  With q the unscaled
    model's thrust acceleration R(r) e_z a (:func:`~aca_gym.shields.model.thrust_acceleration`, the
    derivative of v' by s; mean of the period's first and last predicted states), the residual is split
    along q and the horizontal plane, ``r = delta_s q + (delta_x, delta_y, 0)``::

        delta_s = r_z / q_z,        (delta_x, delta_y) = (r_x, r_y) - delta_s (q_x, q_y)
        s_k = s_{k-1} + K delta_s,  d_k = d_{k-1} + K (delta_x, delta_y)

    Both parts are exact for their own kind of error: a scale error leaves no horizontal part, a
    horizontal force changes nothing along z.  A vertical bias is not estimated (d_z = 0): at hover it
    cannot be told from a scale error (q = g e_z), so the whole vertical residual is taken as a scale;
    a true vertical force (a vertical wind) then reads as s - 1 = d_z / g, exact at hover and off by the
    ratio of the collective to g elsewhere.  When q_z < g / 4 (the collective nearly off, which the
    vehicles' command limits never reach) the cycle's vertical residual is not used.  s is kept in
    [0.5, 2] (:data:`SCALE_RANGE`): a thrust error beyond a factor of 2 is not a mismatch the shield can
    fly through.

Their fixed points are exact for a constant error of their kind (the residual vanishes when the estimate
is the error, whatever the model's velocity loops do within a period).  The estimate enters the
prediction through :func:`aca_gym.shields.model.with_bias`.  It starts at d = 0 (and s = 1).

The scale's uncertainty (class (q) of docs/shield.md).  At a reset the estimate s = 1 carries no
information: the true vehicle may be heavier or lighter by the prior's half-width w_0
(``ShieldConfig.observer_scale_prior``).  For a constant scale error e = s_true - s, a cycle whose vertical
residual is used leaves ``e (1 - K eta)``, with ``eta = (dv_z(T)/ds) / (q_z T)``, the model's velocity
response to the scale over the period relative to the response without its vertical loop (a little below 1:
the loop damps a thrust error within the period, more the larger s).  So the error left from the start is
at most ``w_{n+1} = w_n |1 - K eta(s + w_n)|``, eta taken at the upper extreme, where it is smallest: over the
interval the contraction is no slower (:func:`scale_response`).  :attr:`DisturbanceObserver.scale_uncertainty`
is that w_n: the filter predicts with s - w_n and s + w_n as well as s while it is not negligible.  It bounds
the start's error only: what latency, noise or a drag error add to the estimate cycle by cycle is not in it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from aca_gym.constants import GRAVITY
from aca_gym.shields.config import OBSERVER_MODELS
from aca_gym.shields.model import horizon_steps, rollout_states, thrust_acceleration, with_bias

__all__ = ["DisturbanceObserver", "OBSERVER_MODELS", "SCALE_RANGE"]

#: Bounds (-) of the thrust-scale estimate.
SCALE_RANGE = (0.5, 2.0)
#: Least vertical thrust acceleration (m/s^2) at which a cycle's vertical residual informs the scale.
MIN_VERTICAL_THRUST = 0.25 * GRAVITY


class DisturbanceObserver:
    """Low-pass estimate of the model's error: :attr:`bias`, (3,) ``d`` (m/s^2) or (4,) ``(d_x, d_y, 0, s)``.

    Parameters
    ----------
    coef : numpy.ndarray
        The model's coefficient vector (:func:`~aca_gym.shields.model.model_coefficients`); any estimate in
        it is replaced by the observer's.
    control_period : float
        T (s), > 0: the time between two observed states.
    time_constant : float
        T_c (s), > 0, of the low-pass filter.
    step : float
        Largest RK4 step (s) of the one-cycle prediction.
    axes : numpy.ndarray, shape (3,)
        1 for each world axis (x, y, z) whose error is estimated, 0 for those held (bias 0, scale 1); with
        ``model="scale"`` the z entry switches the thrust scale.
    model : {"bias", "scale"}
        The error model (module docstring).
    scale_prior : float
        w_0 (-), in [0, 0.5]: the half-width of the thrust scale's uncertainty at the start (``model="scale"``
        with the z axis estimated; otherwise the uncertainty is 0).
    """

    def __init__(
        self,
        coef: np.ndarray,
        control_period: float,
        time_constant: float,
        step: float,
        axes: np.ndarray,
        model: str = "bias",
        scale_prior: float = 0.0,
    ) -> None:
        if not np.isfinite(control_period) or control_period <= 0:
            raise ValueError(f"control_period = {control_period!r} s must lie in (0, inf)")
        if not np.isfinite(time_constant) or time_constant <= 0:
            raise ValueError(f"time_constant = {time_constant!r} s must lie in (0, inf)")
        if model not in OBSERVER_MODELS:
            raise ValueError(f"model = {model!r} must be one of {', '.join(OBSERVER_MODELS)}")
        if not np.isfinite(scale_prior) or not 0.0 <= scale_prior <= 0.5:
            raise ValueError(f"scale_prior = {scale_prior!r} must lie in [0, 0.5]")
        self.model = model
        self.coef = with_bias(np.asarray(coef, dtype=np.float64), np.zeros(3))
        self.period = float(control_period)
        self.gain = self.period / (float(time_constant) + self.period)
        self.n_steps, self.dt = horizon_steps(self.period, step)
        self.axes = np.asarray(axes, dtype=np.float64)
        #: The current estimate: d (3,) (m/s^2), or (d_x, d_y, d_z = 0, s) (4,) with ``model="scale"``.
        self.bias = np.zeros(3) if model == "bias" else np.array([0.0, 0.0, 0.0, 1.0])
        self._last: tuple[np.ndarray, np.ndarray] | None = None
        #: w_n (-): the half-width of the thrust scale's error left from the start (module docstring).
        self.scale_uncertainty = float(scale_prior) if model == "scale" and self.axes[2] != 0.0 else 0.0

    def update(self, state: np.ndarray) -> np.ndarray:
        """Fold in the state (12,) seen now (the outcome of the last :meth:`applied` command); return the estimate."""
        if self._last is not None:
            previous, command = self._last
            informative, eta = observe(
                np.ascontiguousarray(state, dtype=np.float64),
                previous,
                command,
                self.coef,
                self.bias,
                self.dt,
                self.n_steps,
                self.period,
                self.gain,
                self.axes,
                self.model == "scale",
                self.scale_uncertainty,
            )
            if informative:
                self.scale_uncertainty *= abs(1.0 - self.gain * eta)

        return self.bias

    def applied(self, state: np.ndarray, command: np.ndarray) -> None:
        """Record the state (12,) and the command (3,) applied from it, for the next :meth:`update`."""
        self._last = (state.copy(), np.array(command, dtype=np.float64))


@njit(cache=True)
def observe(
    state: np.ndarray,
    previous: np.ndarray,
    command: np.ndarray,
    coef: np.ndarray,
    bias: np.ndarray,
    dt: float,
    n_steps: int,
    period: float,
    gain: float,
    axes: np.ndarray,
    scale_model: bool,
    uncertainty: float = 0.0,
) -> tuple[bool, float]:
    """One observer step, in place on ``bias`` ((3,), or (4,) with ``scale_model``): the module docstring's
    update from the state seen now (12,), the state one period before (12,) and the command applied then (3,).
    Returns whether the thrust scale was updated (its vertical residual used), and eta at the scale's upper
    extreme s + ``uncertainty`` before the update (:func:`scale_response`; 1 when not updated or without an
    uncertainty).

    ``coef`` is the observer's 11-entry vector without an estimate; the one-period prediction uses it with
    ``bias`` (:func:`~aca_gym.shields.model.with_bias`), in ``n_steps`` RK4 steps of ``dt`` (s) over ``period``
    (s); ``gain`` is K; ``axes`` (3,) the estimated world axes.  One compiled call per control cycle.
    """
    corrected = coef.copy()  # with_bias(coef, bias), coef being 11 entries already
    corrected[7], corrected[8], corrected[9] = bias[0], bias[1], bias[2]
    corrected[10] = bias[3] if bias.shape[0] == 4 else 1.0
    end = rollout_states(previous, command, corrected, dt, n_steps)[n_steps]
    r0 = (state[3] - end[3]) / period
    r1 = (state[4] - end[4]) / period
    r2 = (state[5] - end[5]) / period
    if not scale_model:
        bias[0] += gain * axes[0] * r0
        bias[1] += gain * axes[1] * r1
        bias[2] += gain * axes[2] * r2
        return False, 1.0
    f0, f1, f2 = thrust_acceleration(previous, command, coef)
    e0, e1, e2 = thrust_acceleration(end, command, coef)
    q0, q1, q2 = 0.5 * (f0 + e0), 0.5 * (f1 + e1), 0.5 * (f2 + e2)
    informative = q2 >= MIN_VERTICAL_THRUST and axes[2] != 0.0
    eta = 1.0
    if informative and uncertainty > 0.0:
        eta = scale_response(previous, command, corrected, q2, uncertainty, dt, n_steps, period)
    delta_s = r2 / q2 if informative else 0.0
    bias[0] += gain * axes[0] * (r0 - delta_s * q0)
    bias[1] += gain * axes[1] * (r1 - delta_s * q1)
    bias[3] = min(max(bias[3] + gain * delta_s, SCALE_RANGE[0]), SCALE_RANGE[1])
    return informative, eta


#: Step (-) of the thrust scale in the finite difference of :func:`scale_response`.
SCALE_STEP = 1e-4


@njit(cache=True)
def scale_response(
    previous: np.ndarray,
    command: np.ndarray,
    corrected: np.ndarray,
    q2: float,
    uncertainty: float,
    dt: float,
    n_steps: int,
    period: float,
) -> float:
    """eta of the module docstring at the scale's upper extreme s + w (-): ``(dv_z(T)/ds) / (q_z T)`` for the
    period flown from ``previous`` (12,) under ``command`` (3,), by a forward difference of the one-period
    prediction.  ``corrected`` is :func:`observe`'s 11-entry model with the estimate (s in entry 10), ``q2`` the
    q_z it divides the residual by, ``uncertainty`` w."""
    extreme = corrected.copy()
    extreme[10] = min(corrected[10] + uncertainty, SCALE_RANGE[1] - SCALE_STEP)
    end = rollout_states(previous, command, extreme, dt, n_steps)[n_steps]
    extreme[10] += SCALE_STEP
    stepped = rollout_states(previous, command, extreme, dt, n_steps)[n_steps]
    return (stepped[5] - end[5]) / SCALE_STEP / (q2 * period)
