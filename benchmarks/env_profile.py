"""Where the time of an ``ACARoom-v0`` step goes: physics, PyBullet state I/O, controller, clearance, rays,
observation, info and the rest.

Method: the env's own callables are wrapped by timers (exclusive time: a part called inside another is
not counted twice) -- PyBullet's ``stepSimulation`` (physics), ``applyExternalForce/Torque`` and
``getBasePositionAndOrientation/getBaseVelocity`` (state I/O), ``rayTestBatch`` (the PyBullet ray call) and
the env's ray sensor, its compiled substep kernel (controller + clearance: one call since the fused
kernel; before it ``controller_wrench`` and ``signed_distance`` separately), ``_write_state``,
``_observation`` and ``_info``.  The cost of a timer around a call (calibrated on an empty function) is
subtracted from each part; "rest" (action check, reward, Python glue of ``step``) is the uninstrumented
step time minus the parts.  Uninstrumented and instrumented runs alternate, random actions in the
``default`` scenario, auto-reset on termination.

    python benchmarks/env_profile.py                      # this checkout
    python benchmarks/env_profile.py --against /tmp/base  # and another one's env (e.g. a git worktree)
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from env_step import load_env_class  # noqa: E402

from aca_gym.envs._pybullet import pybullet as p  # noqa: E402
from aca_gym.envs.room_env import ACARoomEnv  # noqa: E402

#: (label, what is wrapped) in the order of the table.
PARTS = (
    ("physics (stepSimulation)", "stepSimulation"),
    ("PyBullet state I/O (2 force calls, 2 reads)", "io"),
    ("controller + clearance (compiled)", "kernel"),
    ("rays: rayTestBatch", "rayTestBatch"),
    ("rays: the rest of the sensor", "sensor"),
    ("state write (rotation vector, body rates)", "_write_state"),
    ("observation (without rays)", "_observation"),
    ("info dict", "_info"),
)
_IO = ("applyExternalForce", "applyExternalTorque", "getBasePositionAndOrientation", "getBaseVelocity")


class Timers:
    """Exclusive time per part: wrapped callables push and pop a stack of running parts."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._stack: list[list[float]] = []  # [child seconds] of each running part

    def wrap(self, part: str, fn):
        clock, stack, seconds, calls = time.perf_counter, self._stack, self.seconds, self.calls

        def timed(*args, **kwargs):
            stack.append([0.0])
            start = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                elapsed = clock() - start
                child = stack.pop()[0]
                seconds[part] += elapsed - child
                calls[part] += 1
                if stack:
                    stack[-1][0] += elapsed

        return timed


def _timer_cost(repeats: int = 200_000) -> float:
    """Seconds a timer adds inside its own measured interval (an empty function, timed minus plain)."""

    def empty():
        return None

    timers = Timers()
    wrapped = timers.wrap("x", empty)
    for _ in range(1000):
        wrapped()
    timers.seconds.clear()
    timers.calls.clear()
    for _ in range(repeats):
        wrapped()
    start = time.perf_counter()
    for _ in range(repeats):
        empty()
    plain = (time.perf_counter() - start) / repeats
    return max(0.0, timers.seconds["x"] / timers.calls["x"] - plain)


def _instrument(env, timers: Timers, module) -> list[tuple[object, str, object]]:
    """Wrap the parts; return (owner, name, original) to undo it."""
    undo = []

    def patch(owner, name, part):
        original = getattr(owner, name)
        undo.append((owner, name, original))
        setattr(owner, name, timers.wrap(part, original))

    patch(p, "stepSimulation", "stepSimulation")
    for name in _IO:
        patch(p, name, "io")
    patch(p, "rayTestBatch", "rayTestBatch")
    patch(env._sensor, "read", "sensor")
    for name in ("_substep", "_wrench"):  # the fused kernel, or the controller before it
        if name in env.__dict__:
            patch(env, name, "kernel")
    if hasattr(module, "signed_distance"):  # before the fused kernel the clearance was a module function
        patch(module, "signed_distance", "kernel")
    for name in ("_write_state", "_observation", "_info"):
        patch(env, name, name)
    return undo


def _run(env, actions: np.ndarray) -> tuple[float, float]:
    start, cpu = time.perf_counter(), time.process_time()
    for a in actions:
        if env.step(a)[2]:
            env.reset()
    return time.perf_counter() - start, time.process_time() - cpu


def profile(env_class: type, steps: int, repeats: int, timer_cost: float) -> dict[str, float]:
    """Microseconds per step of each part, the uninstrumented step (wall and CPU), medians of repeats."""
    module = sys.modules[env_class.__module__]
    env = env_class("default")
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (steps, 3)).astype(np.float32)
    env.reset(seed=0)
    _run(env, actions[:300])  # warm-up
    plain_wall, plain_cpu, parts = [], [], defaultdict(list)
    for r in range(repeats):
        env.reset(seed=r)
        wall, cpu = _run(env, actions)
        plain_wall.append(wall / steps)
        plain_cpu.append(cpu / steps)
        timers = Timers()
        undo = _instrument(env, timers, module)
        env.reset(seed=r)
        try:
            _run(env, actions)
        finally:
            for owner, name, original in reversed(undo):
                setattr(owner, name, original)
        for _, key in PARTS:
            parts[key].append((timers.seconds[key] - timers.calls[key] * timer_cost) / steps)
    env.close()
    result = {key: 1e6 * float(np.median(v)) for key, v in parts.items()}
    result["step_wall"] = 1e6 * float(np.median(plain_wall))
    result["step_cpu"] = 1e6 * float(np.median(plain_cpu))
    result["rest"] = result["step_wall"] - sum(result[key] for _, key in PARTS)
    return result


def print_table(columns: dict[str, dict[str, float]]) -> None:
    names = list(columns)
    print(f"| part | {' | '.join(f'{n}: us/step (share)' for n in names)} |")
    print(f"|---|{'---|' * len(names)}")
    for label, key in (*PARTS, ("rest (action check, reward, step glue)", "rest")):
        cells = [f"{c[key]:.1f} ({100 * c[key] / c['step_wall']:.0f} %)" for c in columns.values()]
        print(f"| {label} | {' | '.join(cells)} |")
    cs = list(columns.values())
    print("| **step, wall** | " + " | ".join(f"**{c['step_wall']:.1f}**" for c in cs) + " |")
    print("| step, CPU | " + " | ".join(f"{c['step_cpu']:.1f}" for c in cs) + " |")
    rates = [f"{1e6 / c['step_wall']:,.0f}; {1e6 / c['step_cpu']:,.0f}" for c in cs]
    print("| steps/s (wall; per CPU s) | " + " | ".join(rates) + " |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="steps per run")
    parser.add_argument("--repeats", type=int, default=5, help="runs (plain and instrumented) per env")
    parser.add_argument("--against", metavar="DIR", help="another checkout whose env is profiled alternately")
    args = parser.parse_args(argv)
    cost = _timer_cost()
    classes = {"this": ACARoomEnv}
    if args.against:
        classes = {"old": load_env_class(args.against), "new": ACARoomEnv}
    load = os.getloadavg()[0]
    runs: dict[str, list[dict[str, float]]] = {n: [] for n in classes}
    for _ in range(args.repeats):  # alternate the envs, one repeat each at a time
        for name, cls in classes.items():
            runs[name].append(profile(cls, args.steps, 1, cost))
    columns = {n: {k: float(np.median([r[k] for r in rs])) for k in rs[0]} for n, rs in runs.items()}
    print(
        f"default scenario, random actions, {args.repeats} x {args.steps} steps per env (alternated), medians; "
        f"timer cost {1e9 * cost:.0f} ns subtracted per call; load average {load:.1f} -> "
        f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    )
    print_table(columns)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
