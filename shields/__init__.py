"""The ACA shield: the paper's collision-avoidance filter as an exact, fast action-shielding wrapper.

``ACAShield`` (the Gymnasium wrapper), ``ACAFilter`` (one control cycle, independent of Gymnasium),
``solve_min_change`` / ``InfeasibleError`` (the exact minimum-change QP), and the obstacle sources the
shield reads its geometry from (``ObstacleSource``, ``EnvFacets``, ``FixedFacets``).  See docs/shield.md and
docs/api.md.  This package never imports ``aca_gym.envs``: it reads envs through
:mod:`aca_gym.shields.protocol`.
"""

from aca_gym.shields.filter import ACAFilter, Decision
from aca_gym.shields.obstacles import EnvFacets, FixedFacets, ObstacleSource
from aca_gym.shields.solver import InfeasibleError, solve_min_change
from aca_gym.shields.wrapper import ACAShield

__all__ = [
    "ACAShield",
    "ACAFilter",
    "Decision",
    "solve_min_change",
    "InfeasibleError",
    "ObstacleSource",
    "EnvFacets",
    "FixedFacets",
]
