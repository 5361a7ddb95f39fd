"""Faults between the nominal vehicle and the flown one: wind, gusts, latency, state noise, model error, a weak rotor.

A :class:`DisturbanceConfig` is given to the env as ``gymnasium.make("ACARoom-v0", disturbances={...})`` or
as a ``disturbances:`` block of a scenario YAML; every field is off by default, and the defaults reproduce
the undisturbed env exactly::

    DisturbanceConfig.load({"wind": [0.2, 0, 0], "latency_steps": 1, "state_noise": 0.01})
    DisturbanceConfig.load({"state_noise": {"position": 0.01, "velocity": 0.02}})
    DisturbanceConfig.load(None).active      # False

The env applies them: forces in the world frame (N), latency in control cycles, noise on the state that the
policy and the shield see (collision and clearance always use the true state), and the scales on the true
vehicle, while the shield keeps the nominal model it was identified on.  Random faults (gusts, noise) draw
from their own generator seeded from the reset seed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from aca_gym.config import Config, param
from aca_gym.constants import CONTROL_DT

__all__ = ["DisturbanceConfig", "STATE_NOISE_GROUPS"]

#: The four groups of the 12-D state ``[p, v, r, w]`` that ``state_noise`` gives one std each (m, m/s, rad, rad/s).
STATE_NOISE_GROUPS = ("position", "velocity", "attitude", "rate")


def _state_noise_form(value: Any, label: str) -> Any:
    """One number (every group), a mapping ``{position, velocity, attitude, rate}`` (absent: 0) or 4 numbers."""
    if isinstance(value, bool):
        raise TypeError(f"{label} must be a number, 4 numbers or a mapping of {', '.join(STATE_NOISE_GROUPS)}")
    if isinstance(value, (int, float, np.integer, np.floating)):
        return (float(value),) * len(STATE_NOISE_GROUPS)
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(STATE_NOISE_GROUPS), key=str)
        if unknown:
            raise ValueError(f"{label}: unknown key {unknown[0]!r}; known keys: {', '.join(STATE_NOISE_GROUPS)}")
        return tuple(value.get(group, 0.0) for group in STATE_NOISE_GROUPS)
    return value


@dataclass(frozen=True)
class DisturbanceConfig(Config):
    """Faults applied by the env; the defaults switch every one of them off (``active`` is False)."""

    wind: tuple[float, ...] = param(
        (0.0, 0.0, 0.0), unit="N", low=-50.0, high=50.0, length=3, doc="constant world-frame force (Fx, Fy, Fz)"
    )
    gust: float = param(
        0.0, unit="N", low=0.0, high=50.0, doc="peak random horizontal force (magnitude at most this; 0: none)"
    )
    gust_period: float = param(
        1.0, unit="s", low=CONTROL_DT, high=60.0, doc="the gust force is redrawn this often (about 1 s)"
    )
    latency_steps: int = param(
        0, unit="steps", low=0, high=50, doc="control cycles between a command and its actuation"
    )
    state_noise: tuple[float, ...] = param(
        (0.0, 0.0, 0.0, 0.0),
        unit="m, m/s, rad, rad/s",
        low=0.0,
        high=10.0,
        length=4,
        convert=_state_noise_form,
        doc="Gaussian std on the seen state per group (position, velocity, attitude, rate); one number sets all",
    )
    mass_scale: float = param(
        1.0, unit="-", low=0.0, low_open=True, high=10.0, doc="true mass / the nominal vehicle's mass"
    )
    drag_scale: float = param(
        1.0, unit="-", low=0.0, low_open=True, high=10.0, doc="true drag coefficient / the nominal one"
    )
    thrust_scale: float = param(
        1.0, unit="-", low=0.0, low_open=True, high=10.0, doc="true rotor thrust per command / the nominal one"
    )
    motor_failure: float = param(
        0.0, unit="-", low=0.0, high=1.0, doc="fraction of failed_rotor's thrust that is lost (1: the rotor is dead)"
    )
    failed_rotor: int = param(0, unit="-", choices=(0, 1, 2, 3), doc="index of the rotor that motor_failure weakens")

    @property
    def active(self) -> bool:
        """Whether any fault is switched on (False: the env runs exactly as without disturbances)."""
        return (
            any(w != 0.0 for w in self.wind)
            or self.gust > 0.0
            or self.latency_steps > 0
            or any(s > 0.0 for s in self.state_noise)
            or self.mass_scale != 1.0
            or self.drag_scale != 1.0
            or self.thrust_scale != 1.0
            or self.motor_failure > 0.0
        )

    @property
    def state_noise_std(self) -> np.ndarray:
        """Std (12,) of the noise on ``[p (m), v (m/s), r (rad), w (rad/s)]``: each group's std three times."""
        return np.repeat(np.asarray(self.state_noise, dtype=np.float64), 3)
