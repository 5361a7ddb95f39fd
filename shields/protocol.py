"""What the shield reads from an environment (docs/api.md), so it never imports ``aca_gym.envs``.

Any env whose ``unwrapped`` has these attributes can be shielded (``obstacle_facets`` only where the shield
is given no other obstacle source, :mod:`aca_gym.shields.obstacles`):

==========================  ================  ==================================================
``state``                   float64 (12,)     ``[p, v, r, w]`` now (m, m/s, rad, rad/s)
``obstacle_facets(inflate)`` (F, 3, 3)        every surface, normals into free space, grown by inflate (m)
``robot_radius``            float             bounding sphere radius r (m)
``command_limits``          float64 (3,)      ``(vz_max m/s, tilt_max rad, tilt_max rad)``
``vehicle_name``            str               selects ``configs/models/<vehicle_name>.yaml``
``enclosure_facets``        int (optional)    the first N facets bound the room (a convex
                                              enclosure: 12 for a box room); absent: 0, no room
``reset_count``             int (optional)    resets begun so far: lets the shield see a reset
                                              made beneath it (``Autoreset``, shields/chain.py)
==========================  ================  ==================================================
"""

from __future__ import annotations

from typing import Any

import numpy as np

from aca_gym.config import check_finite_vector
from aca_gym.shields.obstacles import EnvFacets, read_source

__all__ = [
    "REQUIRED_ATTRIBUTES",
    "check_protocol",
    "read_state",
    "read_facets",
    "read_limits",
    "read_radius",
    "read_vehicle_name",
]

REQUIRED_ATTRIBUTES = ("state", "obstacle_facets", "robot_radius", "command_limits", "vehicle_name")


def check_protocol(env: Any, facets: bool = True) -> None:
    """Raise TypeError naming every missing attribute if ``env.unwrapped`` cannot be shielded.

    ``facets=False``: the shield has another obstacle source, so ``obstacle_facets`` is not required.
    """
    base = getattr(env, "unwrapped", env)
    required = [name for name in REQUIRED_ATTRIBUTES if facets or name != "obstacle_facets"]
    missing = [name for name in required if not hasattr(base, name)]
    if missing:
        raise TypeError(
            f"{type(base).__name__} cannot be shielded: env.unwrapped lacks {', '.join(missing)} "
            f"(the protocol of docs/api.md: {', '.join(required)})"
        )


def read_state(base: Any) -> np.ndarray:
    """The 12-D state (float64) of ``env.unwrapped``."""
    state = base.state
    if (
        isinstance(state, np.ndarray)
        and state.dtype == np.float64
        and state.shape == (12,)
        and np.isfinite(state).all()
    ):  # the fast path of every control step (no arithmetic: no FP warnings)
        return state
    return check_finite_vector("env.unwrapped.state", state, 12)


def read_facets(base: Any, inflate: float) -> np.ndarray:
    """The env's facets grown by ``inflate`` (m), float64 (F, 3, 3): :class:`EnvFacets` read once."""
    return read_source(EnvFacets(base), inflate)


def read_limits(base: Any) -> np.ndarray:
    """``command_limits`` (3,) (m/s, rad, rad), each > 0."""
    limits = check_finite_vector("env.unwrapped.command_limits", base.command_limits, 3)
    if np.any(limits <= 0):
        raise ValueError(f"env.unwrapped.command_limits = {limits.tolist()} must be positive")
    return limits


def read_radius(base: Any) -> float:
    """``robot_radius`` (m), > 0."""
    radius = float(base.robot_radius)
    if not np.isfinite(radius) or radius <= 0:
        raise ValueError(f"env.unwrapped.robot_radius = {radius!r} m must lie in (0, inf)")
    return radius


def read_vehicle_name(base: Any) -> str:
    """``vehicle_name`` (str)."""
    name = base.vehicle_name
    if not isinstance(name, str) or not name:
        raise TypeError(f"env.unwrapped.vehicle_name must be a non-empty string, got {name!r}")
    return name
