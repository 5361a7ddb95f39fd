"""``stop``: brake to hover when the predicted time to collision drops below a threshold.

The simplest product rule.  Each cycle the operator's command is extrapolated with the ACA filter's model
over ``tau`` against the same inflated facets; if its first hit comes sooner than ``stop_ttc`` (s) the
command is replaced by :func:`~aca_gym.shields.baselines.common.brake_command` (full tilt against the
horizontal velocity until it is below ``stop_speed``, then level; vz = 0 holds the altitude).  Otherwise
the command passes unchanged.  A pilot pushing on toward a wall keeps triggering it: the vehicle hovers.
"""

from __future__ import annotations

import numpy as np

from aca_gym.shields.baselines.common import BaselineFilter, brake_command
from aca_gym.shields.filter import Decision

__all__ = ["StopFilter"]


class StopFilter(BaselineFilter):
    """The ``stop`` baseline (module docstring); settings ``stop_ttc`` (s) and ``stop_speed`` (m/s)."""

    def decide(self, state: np.ndarray, command: np.ndarray) -> Decision:
        """Brake if the command's predicted time to collision is below ``stop_ttc``, else pass it on."""
        ttc, path = self.time_to_collision(state, command)
        if ttc >= self.config.stop_ttc:
            return self.decision(state, command, None, ttc, path)
        brake = brake_command(state, self.limits, self.config.stop_speed)
        return self.decision(state, command, brake, ttc, path, fallback=False, constraints=1, active=1)
