"""Safety battery: every reckless operator in every scenario, seeded 20 s episodes, with and without the shield.

    python benchmarks/safety_battery.py                    # >= 1,000 shielded episodes (default settings)
    python benchmarks/safety_battery.py --episodes 2 --variants default paper deepest3 tau6
    python benchmarks/safety_battery.py --margins 0 0.02 0.05 0.1

Prints, per shield variant: collision episodes, episodes, the 95% upper confidence bound on the
per-episode collision probability (``aca_gym.metrics.binomial_upper_bound``), the least clearance (m),
mean du norm, fallback and intervention rates, goals reached by ``reckless-beeline``; and the same battery
without the shield (collisions in most runs: the battery is hard).

``tests/shields/test_safety_battery.py`` imports :func:`run_battery` from here (a smaller count).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field
from typing import Any

import gymnasium
import numpy as np

import aca_gym  # noqa: F401  (registers ACARoom-v0)
from aca_gym.agents.operators import make_operator, operator_names
from aca_gym.metrics import binomial_upper_bound
from aca_gym.shields import ACAShield

SCENARIOS = ("paper_boundary", "paper_wall_protrusion", "paper_floor_protrusion", "paper_edge", "cluttered",
             "default")
#: Named shield variants measured against each other (docs/shield.md).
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
EPISODE_SECONDS = 20.0


@dataclass
class BatteryResult:
    """Totals of one battery run."""

    episodes: int = 0
    collision_episodes: int = 0
    steps: int = 0
    interventions: int = 0
    fallbacks: int = 0
    du_norm_sum: float = 0.0
    min_clearance: float = np.inf
    beeline_episodes: int = 0
    beeline_successes: int = 0
    per_pair: dict[tuple[str, str], list] = field(default_factory=dict)
    """(scenario, operator) -> [collision episodes, episodes, least clearance (m)]."""

    @property
    def upper_bound(self) -> float:
        return binomial_upper_bound(self.collision_episodes, self.episodes)

    @property
    def mean_du_norm(self) -> float:
        return self.du_norm_sum / max(self.steps, 1)

    def line(self, label: str) -> str:
        return (f"{label:10s} collisions {self.collision_episodes:4d} / {self.episodes:4d} episodes  "
                f"95% UCB {self.upper_bound:.4f}  min clearance {self.min_clearance:+.3f} m  "
                f"mean |du| {self.mean_du_norm:.4f}  interventions {self.interventions / max(self.steps, 1):.3f}  "
                f"fallbacks {self.fallbacks / max(self.steps, 1):.4f}  beeline goals "
                f"{self.beeline_successes}/{self.beeline_episodes}")


def run_episode(env: gymnasium.Env, operator_name: str, seed: int, seconds: float = EPISODE_SECONDS) -> dict[str, Any]:
    """One seeded episode; returns collision (bool), min clearance (m), steps, du norms, fallbacks, success."""
    obs, info = env.reset(seed=seed)
    base = env.unwrapped
    op = make_operator(operator_name, base.room, base.command_limits, seed=seed)
    op.reset(room=base.room, seed=seed)
    n = int(round(seconds / base.control_dt))
    out = {"collision": False, "min_clearance": float(info["clearance"]), "steps": 0, "du_norm": 0.0,
           "interventions": 0, "fallbacks": 0, "success": False}
    for _ in range(n):
        action, _ = op.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        out["steps"] += 1
        out["min_clearance"] = min(out["min_clearance"], float(info["clearance"]))
        out["collision"] |= bool(info["collision"])
        shield = info.get("shield")
        if shield is not None:
            out["du_norm"] += shield["delta_u_norm"]
            out["interventions"] += int(shield["intervened"])
            out["fallbacks"] += int(shield["fallback"])
        if info.get("is_success"):
            out["success"] = True
        if terminated or truncated:
            break
    return out


def make_env(scenario: str, shield: dict[str, Any] | None) -> gymnasium.Env:
    """The env of a scenario (no time limit beyond the battery's own), shielded with ``shield`` kwargs."""
    env = gymnasium.make("ACARoom-v0", scenario=scenario, max_episode_steps=10**6)
    return ACAShield(env, **shield) if shield is not None else env


def run_battery(shield: dict[str, Any] | None, episodes_per_pair: int, seed: int = 0,
                operators: list[str] | None = None, scenarios: tuple[str, ...] = SCENARIOS,
                seconds: float = EPISODE_SECONDS) -> BatteryResult:
    """Every operator x scenario pair, ``episodes_per_pair`` seeded episodes each (seeds seed, seed + 1, ...)."""
    operators = operators or operator_names(reckless_only=True)
    result = BatteryResult()
    for scenario in scenarios:
        env = make_env(scenario, shield)
        for name in operators:
            pair = [0, 0, np.inf]
            for i in range(episodes_per_pair):
                ep = run_episode(env, name, seed + i, seconds)
                result.episodes += 1
                result.collision_episodes += int(ep["collision"])
                result.steps += ep["steps"]
                result.interventions += ep["interventions"]
                result.fallbacks += ep["fallbacks"]
                result.du_norm_sum += ep["du_norm"]
                result.min_clearance = min(result.min_clearance, ep["min_clearance"])
                if name == "reckless-beeline":
                    result.beeline_episodes += 1
                    result.beeline_successes += int(ep["success"])
                pair[0] += int(ep["collision"])
                pair[1] += 1
                pair[2] = min(pair[2], ep["min_clearance"])
            result.per_pair[(scenario, name)] = pair
        env.close()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=21, help="episodes per operator-scenario pair "
                        "(default 21: 8 operators x 6 scenarios x 21 = 1,008)")
    parser.add_argument("--variants", nargs="+", default=["default"], choices=sorted(VARIANTS))
    parser.add_argument("--margins", nargs="*", type=float, default=[], help="also run default at these margins")
    parser.add_argument("--unshielded", action="store_true", help="also run without the shield")
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--clearances", action="store_true", help="print the pairs with the least clearance")
    args = parser.parse_args()
    runs: list[tuple[str, dict[str, Any] | None]] = [(v, VARIANTS[v]) for v in args.variants]
    runs += [(f"margin={m:g}", {"margin": m}) for m in args.margins]
    if args.unshielded:
        runs.append(("none", None))
    for label, shield in runs:
        t0 = time.perf_counter()
        result = run_battery(shield, args.episodes, seed=args.seed)
        print(result.line(label), f" ({time.perf_counter() - t0:.0f} s)", flush=True)
        bad = {k: v for k, v in result.per_pair.items() if v[0] and shield is not None}
        if bad:
            print("   collisions by pair:", {f"{s}/{o}": v[0] for (s, o), v in bad.items()}, flush=True)
        if args.clearances and shield is not None:
            tight = sorted(result.per_pair.items(), key=lambda kv: kv[1][2])[:6]
            print("   least clearance by pair:", {f"{s}/{o}": round(v[2], 3) for (s, o), v in tight}, flush=True)


if __name__ == "__main__":
    main()
