"""Speed of ACARoom-v0: env steps per second, real-time factor, and reset time.

Steps: random actions at 50 Hz control (5 physics substeps of 250 Hz each, exact clearance after every
substep, 26 rays per step), auto-reset on termination; the number is the median over ``--repeats`` runs
of ``--steps`` steps.  Real-time factor = simulated seconds / wall-clock seconds.  Reset: the median time of
``--resets`` calls to ``reset(seed=i)`` (after a warm-up), for an empty room (paper_boundary), a room with
fixed obstacles (default) and redrawn random obstacles (cluttered).

    python benchmarks/env_step.py              # the full run (about 30 s)
    python benchmarks/env_step.py --quick      # a short run while developing
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from aca_gym.envs.room_env import ACARoomEnv


def steps_per_second(scenario: str, steps: int, seed: int = 0) -> tuple[float, float]:
    """Steps per wall-clock second and per CPU second of this process (the latter is less sensitive to
    other processes sharing the machine)."""
    env = ACARoomEnv(scenario)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (steps, 3)).astype(np.float32)
    env.reset(seed=seed)
    for a in actions[:200]:  # warm-up (numba dispatch, caches)
        if env.step(a)[2]:
            env.reset()
    start, cpu_start = time.perf_counter(), time.process_time()
    for a in actions:
        if env.step(a)[2]:
            env.reset()
    elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    env.close()
    return steps / elapsed, steps / cpu


def reset_seconds(scenario: str, resets: int) -> float:
    env = ACARoomEnv(scenario)
    for i in range(min(200, resets)):  # warm-up: caches of shapes and parked bodies fill
        env.reset(seed=10_000 + i)
    times = np.empty(resets)
    for i in range(resets):
        start = time.perf_counter()
        env.reset(seed=i)
        times[i] = time.perf_counter() - start
    env.close()
    return float(np.median(times))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="steps per repeat")
    parser.add_argument("--repeats", type=int, default=5, help="runs per scenario; the median is reported")
    parser.add_argument("--resets", type=int, default=1000, help="resets timed per scenario")
    parser.add_argument("--quick", action="store_true", help="1000 steps x 3 repeats, 200 resets")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    args = parser.parse_args(argv)
    if args.quick:
        args.steps, args.repeats, args.resets = 1000, 3, 200
    control_dt = 0.02
    results: dict[str, object] = {
        "machine": platform.processor() or platform.machine(),
        "load_average": os.getloadavg()[0],
        "steps_per_repeat": args.steps,
        "repeats": args.repeats,
    }
    for scenario in ("default", "paper_boundary", "cluttered"):
        runs = np.array([steps_per_second(scenario, args.steps, seed=r) for r in range(args.repeats)])
        rates = runs[:, 0]
        rate = float(np.median(rates))
        results[f"{scenario}_steps_per_s"] = rate
        results[f"{scenario}_steps_per_cpu_s"] = float(np.median(runs[:, 1]))
        results[f"{scenario}_real_time_factor"] = rate * control_dt
        results[f"{scenario}_steps_per_s_min_max"] = [float(rates.min()), float(rates.max())]
    for scenario, label in (
        ("paper_boundary", "empty"),
        ("default", "fixed_obstacles"),
        ("cluttered", "random_obstacles"),
    ):
        results[f"reset_ms_{label}"] = 1e3 * reset_seconds(scenario, args.resets)
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    print(f"ACARoom-v0 speed ({args.repeats} x {args.steps} random-action steps per scenario, medians)")
    for scenario in ("default", "paper_boundary", "cluttered"):
        lo, hi = results[f"{scenario}_steps_per_s_min_max"]
        print(
            f"  {scenario:16s} {results[f'{scenario}_steps_per_s']:8.0f} steps/s  "
            f"(min {lo:.0f}, max {hi:.0f})  real-time factor {results[f'{scenario}_real_time_factor']:6.1f}  "
            f"[{results[f'{scenario}_steps_per_cpu_s']:.0f} steps per CPU s]"
        )
    for label in ("empty", "fixed_obstacles", "random_obstacles"):
        print(f"  reset, {label:17s} {results[f'reset_ms_{label}']:6.3f} ms (median of {args.resets})")
    print(
        f"  targets: >= 5000 steps/s, reset <= 2 ms   (load average now {os.getloadavg()[0]:.1f} on "
        f"{os.cpu_count()} cores: other processes slow the wall-clock numbers)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
