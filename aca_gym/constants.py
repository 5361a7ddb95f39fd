"""Constants shared by the env, the shield, the agents and the CLI: each is defined here and only here.

This module imports nothing heavy, so the CLI can use it to build its parser.
"""

from __future__ import annotations

__all__ = [
    "GRAVITY",
    "CONTROL_HZ",
    "CONTROL_DT",
    "EPISODE_SECONDS",
    "ACTION_TOLERANCE",
    "ALGOS",
    "EXPERIMENT_NAMES",
    "TAU_SWEEP_TAUS",
]

#: Gravitational acceleration (m/s^2); PyBullet's gravity is ``(0, 0, -GRAVITY)``.
GRAVITY = 9.81
#: The control cycle rate (Hz): the paper's 50 Hz.  The physics rate must be an integer multiple of it.
CONTROL_HZ = 50
#: Control cycle of the env (s): ``1 / CONTROL_HZ``.
CONTROL_DT = 1.0 / CONTROL_HZ
#: Episode length (s of flight) before truncation.
EPISODE_SECONDS = 30.0
#: Largest amount (normalised units) by which an action may exceed [-1, 1]: float32 rounding only.
ACTION_TOLERANCE = 1e-6
#: The SB3 algorithms ``aca-gym train`` and ``--policy PATH.zip`` support.
ALGOS = ("ppo", "sac", "td3")
#: The paper's Section V-D experiments (``aca-gym experiment NAME``; data in ``aca_gym.agents.experiments``).
EXPERIMENT_NAMES = ("boundary", "oblique", "wall-protrusion", "floor-protrusion", "edge")
#: Horizons (s) of the Fig. 4 sweep (``aca-gym tau-sweep``).
TAU_SWEEP_TAUS = (0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.5)
