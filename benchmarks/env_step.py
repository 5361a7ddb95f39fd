"""Speed of ACARoom-v0: env steps per second, real-time factor, and reset time.

Steps: random actions at 50 Hz control (5 physics substeps of 250 Hz each, exact clearance after every
substep, 26 rays per step), auto-reset on termination; the number is the median over ``--repeats`` runs
of ``--steps`` steps.  Real-time factor = simulated seconds / wall-clock seconds.  Reset: the median time of
``--resets`` calls to ``reset(seed=i)`` (after a warm-up), for an empty room (paper_boundary), a room with
fixed obstacles (default) and redrawn random obstacles (cluttered).

    python benchmarks/env_step.py              # the full run (about 30 s)
    python benchmarks/env_step.py --quick      # a short run while developing
    python benchmarks/env_step.py --against /tmp/base   # old vs new code, alternated in this process
    python benchmarks/env_step.py --sensor none,lidar,depth --scenarios default   # with on-board sensors

``--against DIR`` loads the ``envs/`` package of another checkout (e.g. ``git worktree add --detach
/tmp/base HEAD~1``) next to this one and alternates runs of the two (old, new, old, new, ...) with the
same seeds, so that both see the same load; it prints the medians of both and their ratios, wall-clock and
per CPU second of this process.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from aca_gym.envs.room_env import ACARoomEnv


def load_env_class(checkout: str | Path, alias: str = "aca_gym_envs_other") -> type:
    """``ACARoomEnv`` of the ``envs/`` package in another checkout, imported as the package ``alias``."""
    init = Path(checkout) / "envs" / "__init__.py"
    if not init.is_file():
        raise ValueError(f"--against {checkout}: no envs/__init__.py there (give a checkout of this repository)")
    spec = importlib.util.spec_from_file_location(alias, init, submodule_search_locations=[str(init.parent)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[alias] = module
    spec.loader.exec_module(module)
    return module.ACARoomEnv


def steps_per_second(
    scenario: str, steps: int, seed: int = 0, env_class: type = ACARoomEnv, sensor: str | None = None
) -> tuple[float, float]:
    """Steps per wall-clock second and per CPU second of this process (the latter is less sensitive to
    other processes sharing the machine); ``sensor``: the env's ``sensor=`` (None: none)."""
    env = env_class(scenario, sensor=sensor) if sensor is not None else env_class(scenario)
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


def frame_milliseconds(scenario: str, sensor: str, frames: int, seed: int = 0) -> float:
    """Median wall-clock time (ms) of one sensor frame (cast, noise, dropout, the info dict), taken from the
    vehicle's pose after a reset."""
    env = ACARoomEnv(scenario, sensor=sensor)
    env.reset(seed=seed)
    pos, orn = env._kinematics[0], env._kinematics[1]
    onboard = env._onboard
    for _ in range(20):  # warm-up
        onboard._capture(pos, orn)
    times = np.empty(frames)
    for i in range(frames):
        start = time.perf_counter()
        onboard._capture(pos, orn)
        times[i] = time.perf_counter() - start
    env.close()
    return 1e3 * float(np.median(times))


def parse_sensors(text: str) -> tuple[str | None, ...]:
    """``--sensor`` values: comma-separated sensor names or YAML paths; ``none`` is the env without one."""
    return tuple(None if item == "none" else item for item in text.split(",") if item)


def run_sensors(scenarios: tuple[str, ...], sensors: tuple[str | None, ...], steps: int, repeats: int) -> int:
    """Steps/s per scenario with each sensor (and the per-frame cost), printed as a table."""
    print(f"ACARoom-v0 with on-board sensors ({repeats} x {steps} random-action steps, medians)")
    print(f"  {'scenario':16s} {'sensor':8s} {'steps/s':>8s} {'ratio':>6s} {'steps/CPU s':>11s} {'ms/frame':>9s}")
    for scenario in scenarios:
        base = None
        for sensor in sensors:
            runs = np.array([steps_per_second(scenario, steps, seed=r, sensor=sensor) for r in range(repeats)])
            rate, cpu = float(np.median(runs[:, 0])), float(np.median(runs[:, 1]))
            base = rate if sensor is None else base
            ratio = f"{rate / base:6.2f}" if base else "      "
            frame = f"{frame_milliseconds(scenario, sensor, 200):9.3f}" if sensor is not None else " " * 9
            print(f"  {scenario:16s} {sensor or 'none':8s} {rate:8.0f} {ratio} {cpu:11.0f} {frame}")
    print(f"  (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    return 0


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


def compare(checkout: str, scenarios: tuple[str, ...], steps: int, repeats: int) -> dict[str, object]:
    """Old (``checkout``) vs this code, alternated ``repeats`` times per scenario with the same seeds."""
    old_class = load_env_class(checkout)
    results: dict[str, object] = {"against": str(checkout), "load_average": os.getloadavg()[0]}
    for scenario in scenarios:
        old, new = [], []
        for r in range(repeats):
            old.append(steps_per_second(scenario, steps, seed=r, env_class=old_class))
            new.append(steps_per_second(scenario, steps, seed=r))
        old_rates, new_rates = np.array(old), np.array(new)
        for label, rates in (("old", old_rates), ("new", new_rates)):
            results[f"{scenario}_{label}_steps_per_s"] = float(np.median(rates[:, 0]))
            results[f"{scenario}_{label}_steps_per_cpu_s"] = float(np.median(rates[:, 1]))
        # Ratio of each alternated pair (same seed, neighbouring in time), then the median.
        results[f"{scenario}_ratio_wall"] = float(np.median(new_rates[:, 0] / old_rates[:, 0]))
        results[f"{scenario}_ratio_cpu"] = float(np.median(new_rates[:, 1] / old_rates[:, 1]))
    results["load_average_end"] = os.getloadavg()[0]
    return results


def print_comparison(results: dict[str, object], scenarios: tuple[str, ...], steps: int, repeats: int) -> None:
    print(
        f"old ({results['against']}) vs new, alternated {repeats} x {steps} steps per scenario, medians; load "
        f"average {results['load_average']:.1f} -> {results['load_average_end']:.1f} on {os.cpu_count()} cores"
    )
    head = ("old /s", "new /s", "ratio", "old /CPU s", "new /CPU s")
    print(f"  {'scenario':16s} {head[0]:>8s} {head[1]:>8s} {head[2]:>6s}   {head[3]:>10s} {head[4]:>10s} ratio")
    for sc in scenarios:
        print(
            f"  {sc:16s} {results[f'{sc}_old_steps_per_s']:8.0f} {results[f'{sc}_new_steps_per_s']:8.0f} "
            f"{results[f'{sc}_ratio_wall']:6.3f}   {results[f'{sc}_old_steps_per_cpu_s']:10.0f} "
            f"{results[f'{sc}_new_steps_per_cpu_s']:10.0f} {results[f'{sc}_ratio_cpu']:.3f}"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="steps per repeat")
    parser.add_argument("--repeats", type=int, default=5, help="runs per scenario; the median is reported")
    parser.add_argument("--resets", type=int, default=1000, help="resets timed per scenario")
    parser.add_argument("--quick", action="store_true", help="1000 steps x 3 repeats, 200 resets")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    parser.add_argument("--against", metavar="DIR", help="another checkout: alternate its env and this one")
    parser.add_argument("--scenarios", default="default,paper_boundary,cluttered", help="comma-separated")
    parser.add_argument(
        "--sensor",
        metavar="LIST",
        help="comma-separated on-board sensors (lidar, depth, a YAML path; none: without) to time instead",
    )
    args = parser.parse_args(argv)
    if args.quick:
        args.steps, args.repeats, args.resets = 1000, 3, 200
    scenarios = tuple(s for s in args.scenarios.split(",") if s)
    if args.sensor:
        return run_sensors(scenarios, parse_sensors(args.sensor), args.steps, args.repeats)
    if args.against:
        results = compare(args.against, scenarios, args.steps, args.repeats)
        if args.json:
            print(json.dumps(results, indent=2))
        else:
            print_comparison(results, scenarios, args.steps, args.repeats)
        return 0
    control_dt = 0.02
    results: dict[str, object] = {
        "machine": platform.processor() or platform.machine(),
        "load_average": os.getloadavg()[0],
        "steps_per_repeat": args.steps,
        "repeats": args.repeats,
    }
    for scenario in scenarios:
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
    for scenario in scenarios:
        lo, hi = results[f"{scenario}_steps_per_s_min_max"]
        print(
            f"  {scenario:16s} {results[f'{scenario}_steps_per_s']:8.0f} steps/s  "
            f"(min {lo:.0f}, max {hi:.0f})  real-time factor {results[f'{scenario}_real_time_factor']:6.1f}  "
            f"[{results[f'{scenario}_steps_per_cpu_s']:.0f} steps per CPU s]"
        )
    for label in ("empty", "fixed_obstacles", "random_obstacles"):
        print(f"  reset, {label:17s} {results[f'reset_ms_{label}']:6.3f} ms (median of {args.resets})")
    print(
        f"  targets: default >= 15,000 steps/s (issue 11), reset <= 2 ms  (load average {os.getloadavg()[0]:.1f} on "
        f"{os.cpu_count()} cores: other processes slow the wall-clock numbers)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
