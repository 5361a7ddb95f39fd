"""Soak: many shielded steps in one process; collisions, resident-memory growth and PyBullet bodies.

A reckless operator (every input at a random full-stick value, -1 or +1 per axis, held for a random
0.2-1.6 s) flies behind the default ACA shield through a cycle of scenarios (``cluttered``, whose rooms are
redrawn on each reset, and every ``stress_*`` one by default), each on its own env, for ``--steps``
control steps in total, resetting on every episode end.  It reports

- ``collisions``: shielded collision steps (the claim: 0);
- ``rss_growth_mb``: VmRSS of this process (``/proc/self/status``) at the end minus after a warm-up, in MB;
- ``bodies``: the PyBullet body count of every env after each reset, as min/max per scenario; a redrawn
  room has a different number of boxes on each draw, so the leak check is the count minus the room's
  obstacles (vehicle, walls, markers), which must be the same after every reset.

    python benchmarks/soak.py                       # 1,000,000 steps (hours on a laptop)
    python benchmarks/soak.py --steps 100000 --json /tmp/soak.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from aca_gym.atomic import write_json_atomic
from aca_gym.envs.room_env import ACARoomEnv
from aca_gym.shields import ACAShield

DEFAULT_SCENARIOS = (
    "cluttered",
    "stress_corridor",
    "stress_low_ceiling",
    "stress_overhang",
    "stress_pockets",
    "stress_slabs",
    "stress_slits",
    "stress_tables",
)
CONTROL_DT = 0.02  # s, one env step at 50 Hz


def rss_mb() -> float:
    """Resident set size of this process (VmRSS of /proc/self/status), in MB (2**20 bytes)."""
    with open("/proc/self/status", encoding="ascii") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS line in /proc/self/status (this benchmark needs Linux)")


def body_count(env: ACAShield) -> tuple[int, int]:
    """Bodies in the PyBullet world of ``env`` (room boxes, vehicle, markers), and those that are not one
    of the current room's obstacles (the count that must stay constant across resets)."""
    total = p.getNumBodies(physicsClientId=env.unwrapped._client)
    return total, total - len(env.unwrapped.room.obstacles)


class RecklessOperator:
    """Full-stick commands (each axis -1 or +1), each held for a uniformly drawn 0.2-1.6 s."""

    def __init__(self, rng: np.random.Generator, hold_s: tuple[float, float] = (0.2, 1.6)) -> None:
        self.rng = rng
        self.hold_steps = (max(1, round(hold_s[0] / CONTROL_DT)), max(1, round(hold_s[1] / CONTROL_DT)))
        self.left = 0
        self.action = np.zeros(3, dtype=np.float32)

    def __call__(self) -> np.ndarray:
        if self.left <= 0:
            self.action = self.rng.choice([-1.0, 1.0], size=3).astype(np.float32)
            self.left = int(self.rng.integers(self.hold_steps[0], self.hold_steps[1] + 1))
        self.left -= 1
        return self.action


@dataclass
class SoakResult:
    steps: int = 0
    episodes: int = 0
    collisions: int = 0
    interventions: int = 0
    min_clearance: float = float("inf")
    rss_start_mb: float = 0.0
    rss_end_mb: float = 0.0
    bodies: dict[str, list[int]] = field(default_factory=dict)  # scenario -> body counts after each reset
    other_bodies: dict[str, list[int]] = field(default_factory=dict)  # the same minus the room's obstacles
    wall_s: float = 0.0

    @property
    def rss_growth_mb(self) -> float:
        return self.rss_end_mb - self.rss_start_mb

    def summary(self) -> dict:
        """The JSON-ready numbers (body counts as min/max per scenario, with and without the obstacles)."""
        bodies = {
            name: {
                "resets": len(c),
                "min": min(c),
                "max": max(c),
                "non_obstacle_min": min(self.other_bodies[name]),
                "non_obstacle_max": max(self.other_bodies[name]),
            }
            for name, c in self.bodies.items()
            if c
        }
        return {
            "steps": self.steps,
            "episodes": self.episodes,
            "collisions": self.collisions,
            "interventions": self.interventions,
            "min_clearance_m": self.min_clearance,
            "rss_start_mb": round(self.rss_start_mb, 2),
            "rss_end_mb": round(self.rss_end_mb, 2),
            "rss_growth_mb": round(self.rss_growth_mb, 2),
            "bodies": bodies,
            "wall_s": round(self.wall_s, 1),
            "steps_per_s": round(self.steps / self.wall_s, 1) if self.wall_s else None,
        }


def soak(
    steps: int,
    scenarios: tuple[str, ...] = DEFAULT_SCENARIOS,
    seed: int = 0,
    warmup_steps: int = 2000,
    episode_steps: int = 500,
    vehicle: str | None = None,
    report_every: int = 0,
) -> SoakResult:
    """Fly ``steps`` shielded control steps, cycling through ``scenarios`` one episode at a time.

    Parameters
    ----------
    steps
        Measured control steps (50 Hz), after ``warmup_steps`` unmeasured ones (which fill caches, numba
        dispatch and PyBullet's pools before the first RSS reading).
    scenarios
        Bundled scenario names; one env (and one PyBullet client) each, kept open for the whole soak.
    seed
        Seeds the operator and the resets (episode ``i`` resets with ``seed + i``).
    episode_steps
        An episode is cut after this many steps (10 s at 50 Hz) so that many resets happen.
    vehicle
        The env's ``vehicle=`` (None: the scenario's).
    report_every
        Print a progress line to stderr every this many steps (0: none).
    """
    if steps < 1 or warmup_steps < 0 or episode_steps < 1:
        raise ValueError(
            f"steps >= 1, warmup_steps >= 0, episode_steps >= 1; got {steps}, {warmup_steps}, {episode_steps}"
        )
    kwargs = {} if vehicle is None else {"vehicle": vehicle}
    envs = [ACAShield(ACARoomEnv(name, **kwargs)) for name in scenarios]
    rng = np.random.default_rng(seed)
    operator = RecklessOperator(rng)
    result = SoakResult(bodies={name: [] for name in scenarios}, other_bodies={name: [] for name in scenarios})
    episode = 0
    try:
        for phase, count in (("warmup", warmup_steps), ("measure", steps)):
            if phase == "measure":
                result.rss_start_mb = rss_mb()
                start = time.perf_counter()
            done = 0
            while done < count:
                index = episode % len(envs)
                env = envs[index]
                env.reset(seed=seed + episode)
                episode += 1
                if phase == "measure":
                    total, other = body_count(env)
                    result.bodies[scenarios[index]].append(total)
                    result.other_bodies[scenarios[index]].append(other)
                    result.episodes += 1
                for _ in range(min(episode_steps, count - done)):
                    _, _, terminated, truncated, info = env.step(operator())
                    done += 1
                    if phase == "measure":
                        result.steps += 1
                        result.collisions += bool(info["collision"])
                        result.interventions += bool(info["shield"]["intervened"])
                        result.min_clearance = min(result.min_clearance, float(info["clearance"]))
                        if report_every and result.steps % report_every == 0:
                            sys.stderr.write(
                                f"{result.steps} steps, {result.collisions} collisions, "
                                f"rss {rss_mb() - result.rss_start_mb:+.1f} MB\n"
                            )
                    if terminated or truncated:
                        break
        result.wall_s = time.perf_counter() - start
        result.rss_end_mb = rss_mb()
    finally:
        for env in envs:
            env.close()
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000, help="measured shielded steps (default 1,000,000)")
    parser.add_argument("--scenarios", default=",".join(DEFAULT_SCENARIOS), help="comma-separated scenario names")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--warmup", type=int, default=2000, help="unmeasured steps before the first RSS reading")
    parser.add_argument("--vehicle", default=None, help="vehicle name (default: each scenario's)")
    parser.add_argument("--json", default=None, metavar="PATH", help="write the summary here (atomically)")
    args = parser.parse_args(argv)
    scenarios = tuple(s for s in args.scenarios.split(",") if s)
    result = soak(
        args.steps,
        scenarios,
        seed=args.seed,
        warmup_steps=args.warmup,
        vehicle=args.vehicle,
        report_every=max(1, args.steps // 10),
    )
    summary = {"scenarios": list(scenarios), "seed": args.seed, "vehicle": args.vehicle, **result.summary()}
    print(json.dumps(summary, indent=2))
    if args.json:
        write_json_atomic(args.json, summary)
    return 1 if result.collisions else 0


if __name__ == "__main__":
    sys.exit(main())
