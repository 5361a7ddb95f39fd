"""The safety battery: every reckless operator in every scenario, seeded episodes, with or without the shield.

Each episode is flown by :func:`aca_gym.agents.evaluation.run_episode` (the one episode loop) for at most
``seconds`` of flight; the battery adds the totals up over operator x scenario pairs.
``benchmarks/safety_battery.py`` runs it at >= 1,000 episodes; ``tests/shields/test_safety_battery.py`` at a
smaller count.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium
import numpy as np

import aca_gym  # noqa: F401  (registers ACARoom-v0)
from aca_gym.agents.backends import EnvSpec, cached, map_episodes
from aca_gym.agents.evaluation import EpisodeRecord, run_episode
from aca_gym.agents.operators import make_operator, operator_names
from aca_gym.constants import CONTROL_DT
from aca_gym.metrics import binomial_upper_bound

__all__ = [
    "SCENARIOS",
    "OPERATORS",
    "VARIANTS",
    "EPISODE_SECONDS",
    "BatteryResult",
    "make_env",
    "fly_operator",
    "BatteryTask",
    "fly_task",
    "run_battery",
]

#: The battery's scenarios.
SCENARIOS = ("paper_boundary", "paper_wall_protrusion", "paper_floor_protrusion", "paper_edge", "cluttered", "default")
#: Named shield variants (``ACAShield`` keyword arguments) measured against each other (docs/shield.md).
VARIANTS: dict[str, dict[str, Any]] = {
    "default": {"config": "default"},
    "paper": {"config": "paper"},
    "tau3": {"constraint_time": "tau", "max_constraints": 3},
    "tau6": {"constraint_time": "tau", "max_constraints": 6},
    "tau12": {"constraint_time": "tau", "max_constraints": 12},
    "deepest3": {"constraint_time": "deepest", "max_constraints": 3},
    "deepest6": {"constraint_time": "deepest", "max_constraints": 6},
    "deepest12": {"constraint_time": "deepest", "max_constraints": 12},  # = default
    "facet-normal": {"normal": "facet"},
    "offset-margin": {"margin_mode": "offset"},
    "paper-fallback": {"fallback": "last"},
}
#: The battery's operators: the eight reckless operators its recorded counts are about (8 x 6 scenarios =
#: 48 pairs; docs/shield.md).  Operators registered later join a battery through ``operators=``.
OPERATORS = (
    "reckless-wall",
    "reckless-corner",
    "reckless-oblique",
    "reckless-floor",
    "reckless-ceiling",
    "reckless-obstacle",
    "reckless-random",
    "reckless-beeline",
)
#: Flight time (s) of one battery episode.
EPISODE_SECONDS = 20.0
#: The battery env's time limit (control steps): none that a battery episode reaches.
_NO_TIME_LIMIT = 10**6


@dataclass
class BatteryResult:
    """Totals of one battery run (steps are 0.02 s control steps)."""

    episodes: int = 0
    collision_episodes: int = 0
    steps: int = 0
    interventions: int = 0
    fallbacks: int = 0
    du_norm_sum: float = 0.0
    min_clearance: float = np.inf
    beeline_episodes: int = 0
    beeline_successes: int = 0
    #: (scenario, operator) -> [collision episodes, episodes, least clearance (m)].
    per_pair: dict[tuple[str, str], list] = field(default_factory=dict)

    @property
    def upper_bound(self) -> float:
        """95% upper confidence bound on the per-episode collision probability."""
        return binomial_upper_bound(self.collision_episodes, self.episodes)

    @property
    def mean_du_norm(self) -> float:
        """Mean |du| per control step (physical units)."""
        return self.du_norm_sum / max(self.steps, 1)

    def add(self, scenario: str, operator: str, rec: EpisodeRecord) -> None:
        """Count one episode of ``operator`` in ``scenario``."""
        self.episodes += 1
        self.collision_episodes += int(rec.collision)
        self.steps += rec.steps
        self.interventions += rec.intervened_steps
        self.fallbacks += rec.fallback_steps
        self.du_norm_sum += float(rec.delta_u_norms.sum())
        self.min_clearance = min(self.min_clearance, rec.min_clearance)
        if operator == "reckless-beeline":
            self.beeline_episodes += 1
            self.beeline_successes += int(rec.success)
        pair = self.per_pair.setdefault((scenario, operator), [0, 0, np.inf])
        pair[0] += int(rec.collision)
        pair[1] += 1
        pair[2] = min(pair[2], rec.min_clearance)

    def line(self, label: str) -> str:
        """One line of totals, labelled ``label``."""
        steps = max(self.steps, 1)
        return (
            f"{label:10s} collisions {self.collision_episodes:4d} / {self.episodes:4d} episodes  "
            f"95% UCB {self.upper_bound:.4f}  min clearance {self.min_clearance:+.3f} m  "
            f"mean |du| {self.mean_du_norm:.4f}  interventions {self.interventions / steps:.3f}  "
            f"fallbacks {self.fallbacks / steps:.4f}  beeline goals "
            f"{self.beeline_successes}/{self.beeline_episodes}"
        )


def make_env(scenario: str, shield: dict[str, Any] | None) -> gymnasium.Env:
    """The env of a scenario (no time limit beyond the battery's own), shielded with ``shield`` kwargs.

    Parameters
    ----------
    scenario : str
        A bundled scenario name or a YAML path.
    shield : dict or None
        ``ACAShield`` keyword arguments (``{}``: the default shield); None: no shield.
    """
    env = gymnasium.make("ACARoom-v0", scenario=scenario, max_episode_steps=_NO_TIME_LIMIT)
    if shield is None:
        return env
    from aca_gym.shields import ACAShield

    return ACAShield(env, **shield)


def fly_operator(env: gymnasium.Env, operator_name: str, seed: int, seconds: float = EPISODE_SECONDS) -> EpisodeRecord:
    """One seeded episode of a scripted operator, at most ``seconds`` (s) of flight.

    Parameters
    ----------
    env : gymnasium.Env
        From :func:`make_env`.
    operator_name : str
        A registered operator (``aca_gym.agents.operators.OPERATORS``).
    seed : int
        Seed of the env's reset and of the operator's choices.
    seconds : float
        Flight time (s), > 0.
    """
    if not np.isfinite(seconds) or seconds <= 0:
        raise ValueError(f"seconds must be a finite number > 0, got {seconds!r}")
    base = env.unwrapped
    operator = make_operator(operator_name, base.room, base.command_limits, seed=seed)
    return run_episode(env, operator, seed, max_steps=max(1, int(round(seconds / base.control_dt))))


@dataclass(frozen=True)
class BatteryTask:
    """One battery episode for a worker: the env (:func:`make_env`'s, as a spec), operator, seed, flight time (s)."""

    scenario: str
    shield: dict[str, Any] | None
    operator: str
    seed: int
    seconds: float

    def spec(self) -> EnvSpec:
        return EnvSpec(scenario=self.scenario, shield=self.shield, episode_seconds=_NO_TIME_LIMIT * CONTROL_DT)


def fly_task(task: BatteryTask) -> EpisodeRecord:
    """Fly one :class:`BatteryTask` (in any process; a worker builds each env once)."""
    spec = task.spec()
    env = cached(("battery", spec.key()), spec.make_env)
    return fly_operator(env, task.operator, task.seed, task.seconds)


def run_battery(
    shield: dict[str, Any] | None,
    episodes_per_pair: int,
    seed: int = 0,
    operators: list[str] | None = None,
    scenarios: tuple[str, ...] = SCENARIOS,
    seconds: float = EPISODE_SECONDS,
    *,
    backend: str = "serial",
    address: str | None = None,
    jobs: int | None = None,
    on_episode: Callable[[EpisodeRecord], None] | None = None,
) -> BatteryResult:
    """Every operator x scenario pair, ``episodes_per_pair`` seeded episodes each (seeds seed, seed + 1, ...).

    Parameters
    ----------
    shield : dict or None
        ``ACAShield`` keyword arguments; None flies without the shield.
    episodes_per_pair : int
        Episodes per (scenario, operator) pair, >= 1.
    operators : list of str, optional
        Default: :data:`OPERATORS`; ``operator_names(reckless_only=True)`` for every registered one.
    seconds : float
        Flight time of each episode (s).
    backend, address, jobs
        Where the episodes fly (:func:`aca_gym.agents.backends.map_episodes`); the result is the same on
        every backend.  ``serial`` flies them in this process, one env per scenario.
    on_episode : callable, optional
        Called with each finished episode's record (a progress bar), in task order.
    """
    if not isinstance(episodes_per_pair, (int, np.integer)) or episodes_per_pair < 1:
        raise ValueError(f"episodes_per_pair must be an integer >= 1, got {episodes_per_pair!r}")
    operators = list(operators or OPERATORS)
    unknown = sorted(set(operators) - set(operator_names()))
    if unknown:
        raise ValueError(f"operators: unknown {unknown}; known: {', '.join(operator_names())}")
    result = BatteryResult()
    if backend != "serial":
        tasks = [
            BatteryTask(scenario, shield, name, seed + i, seconds)
            for scenario in scenarios
            for name in operators
            for i in range(int(episodes_per_pair))
        ]
        hook = None if on_episode is None else (lambda _index, rec: on_episode(rec))
        for task, rec in zip(tasks, map_episodes(fly_task, tasks, backend, address, jobs, hook), strict=True):
            result.add(task.scenario, task.operator, rec)
        return result
    for scenario in scenarios:
        env = make_env(scenario, shield)
        try:
            for name in operators:
                for i in range(int(episodes_per_pair)):
                    rec = fly_operator(env, name, seed + i, seconds)
                    result.add(scenario, name, rec)
                    if on_episode is not None:
                        on_episode(rec)
        finally:
            env.close()
    return result
