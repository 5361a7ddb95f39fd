"""What every baseline shares: the time to collision of the command (the ACA prediction) and the brake."""

from __future__ import annotations

import numpy as np

from aca_gym.shields.collision import DEEPER_TOLERANCE
from aca_gym.shields.filter import ACAFilter, Decision

__all__ = ["BaselineFilter", "brake_command", "DEEPER_TOLERANCE"]


def brake_command(state: np.ndarray, limits: np.ndarray, stop_speed: float) -> np.ndarray:
    """Brake to hover: full tilt against the horizontal velocity until it is below ``stop_speed``, vz = 0.

    Parameters
    ----------
    state : numpy.ndarray, shape (12,)
        ``[p, v, r, w]`` (m, m/s, rad, rad/s).
    limits : numpy.ndarray, shape (3,)
        ``(vz_max m/s, tilt_max rad, tilt_max rad)``.
    stop_speed : float
        Horizontal speed (m/s) below which the attitude is levelled.

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``(vz = 0 m/s, roll rad, pitch rad)``; a direction ``d`` maps to pitch = tilt_max d_x / |d|_inf,
        roll = -tilt_max d_y / |d|_inf (pitch accelerates toward +x, roll toward -y; larger axis at full stick).
    """
    vx, vy = float(state[3]), float(state[4])
    norm = max(abs(vx), abs(vy))
    if np.hypot(vx, vy) <= stop_speed or norm == 0.0:
        return np.zeros(3)
    return np.array([0.0, limits[1] * vy / norm, -limits[2] * vx / norm])


class BaselineFilter(ACAFilter):
    """Base of the baselines: the ACA filter's setup (model, facets, R, limits), another :meth:`decide`.

    Subclasses implement :meth:`decide`; they use :meth:`time_to_collision` for the record's
    ``time_to_collision`` and :meth:`decision` to build the :class:`~aca_gym.shields.filter.Decision`.
    """

    def time_to_collision(self, state: np.ndarray, command: np.ndarray) -> tuple[float, np.ndarray]:
        """(s, path): first predicted hit of the facets grown by r (+ margin) under ``command`` (inf if none),
        and the predicted positions (N + 1, 3) (m)."""
        path = self.predict(state, command)
        k, s, j = self.facets.first_hit(path, self.detection_inflate, DEEPER_TOLERANCE)
        return ((k + s) * self.dt if j >= 0 else np.inf), path

    def decision(
        self,
        state: np.ndarray,
        command: np.ndarray,
        applied: np.ndarray | None,
        ttc: float,
        path: np.ndarray,
        *,
        fallback: bool = False,
        constraints: int = 0,
        active: int = 0,
    ) -> Decision:
        """The cycle's record: pass-through (du = 0 exactly) if ``applied`` is None or equals ``command``,
        else ``applied`` clipped to the limits, its du, du^T R du and its predicted path."""
        self.decisions += 1
        if applied is None or np.array_equal(applied, command):
            return Decision(command, np.zeros(3), 0.0, False, False, constraints, active, ttc, path)
        applied = np.clip(applied, -self.limits, self.limits)
        du = applied - command
        self.interventions += 1
        self.fallbacks += int(fallback)
        return Decision(
            applied,
            du,
            float(du @ self.R @ du),
            True,
            fallback,
            constraints,
            active,
            ttc,
            self.predict(state, applied),
        )
