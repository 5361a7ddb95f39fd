"""A disturbance observer: the model's constant acceleration error, estimated online from the states seen.

Every control cycle it compares the velocity measured now with the one the shield's model, with the
current estimate ``d`` added, predicts for the command applied in the last cycle from the state seen then,
and low-pass filters the difference per unit time::

    v̂_k = v(T; x_{k-1}, u_{k-1}, d_{k-1})                     (one control period of the biased model)
    d_k = d_{k-1} + T / (T_c + T) (v_k - v̂_k) / T             (m/s^2)

with T the control period and T_c the time constant.  Its fixed point is exact for a constant bias (the
residual vanishes when d is the bias, whatever the model's velocity loops do within a period).  ``d``
enters the prediction as a constant world-frame acceleration added to v'
(:func:`aca_gym.shields.model.with_bias`).  It captures what the model cannot know: a mass or thrust
error (a heavier vehicle sinks at a steady rate under a hover command, because the onboard vertical loop
has no integral term), a steady wind.  It starts at 0.
"""

from __future__ import annotations

import numpy as np

from aca_gym.shields.model import horizon_steps, rollout_states, with_bias

__all__ = ["DisturbanceObserver"]


class DisturbanceObserver:
    """Low-pass estimate of the model's acceleration error (m/s^2, world frame, (3,)).

    Parameters
    ----------
    coef : numpy.ndarray
        The model's coefficient vector (:func:`~aca_gym.shields.model.model_coefficients`); any bias in it
        is replaced by the estimate.
    control_period : float
        T (s), > 0: the time between two observed states.
    time_constant : float
        T_c (s), > 0, of the low-pass filter.
    step : float
        Largest RK4 step (s) of the one-cycle prediction.
    axes : numpy.ndarray, shape (3,)
        1 for each world axis (x, y, z) whose bias is estimated, 0 for those held at 0.
    """

    def __init__(
        self, coef: np.ndarray, control_period: float, time_constant: float, step: float, axes: np.ndarray
    ) -> None:
        if not np.isfinite(control_period) or control_period <= 0:
            raise ValueError(f"control_period = {control_period!r} s must lie in (0, inf)")
        if not np.isfinite(time_constant) or time_constant <= 0:
            raise ValueError(f"time_constant = {time_constant!r} s must lie in (0, inf)")
        self.coef = with_bias(np.asarray(coef, dtype=np.float64), np.zeros(3))
        self.period = float(control_period)
        self.gain = self.period / (float(time_constant) + self.period)
        self.n_steps, self.dt = horizon_steps(self.period, step)
        self.axes = np.asarray(axes, dtype=np.float64)
        #: The current estimate d (m/s^2).
        self.bias = np.zeros(3)
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    def update(self, state: np.ndarray) -> np.ndarray:
        """Fold in the state (12,) seen now (the outcome of the last :meth:`applied` command); return d (3,)."""
        if self._last is not None:
            previous, command = self._last
            biased = with_bias(self.coef, self.bias)
            predicted = rollout_states(previous, command, biased, self.dt, self.n_steps)[-1]
            self.bias += self.gain * self.axes * (state[3:6] - predicted[3:6]) / self.period
        return self.bias

    def applied(self, state: np.ndarray, command: np.ndarray) -> None:
        """Record the state (12,) and the command (3,) applied from it, for the next :meth:`update`."""
        self._last = (state.copy(), np.array(command, dtype=np.float64))
