"""Episodes per second of the same shielded battery on each backend (serial, process x J, ray x J), one run.

    python benchmarks/backends.py                 # 48 episodes of 10 s (8 operators x 6 scenarios), 3 rounds
    python benchmarks/backends.py --jobs 2 --rounds 5 --episodes 2

Two figures per backend, medians over the rounds (the backends alternate within a round, so load on a
shared machine hits them alike):

``cold``
    :func:`aca_gym.agents.battery.run_battery` from nothing, as one command would run it: process pool or
    local Ray started, envs built, episodes flown, everything shut down.
``warm``
    The same tasks on an :class:`~aca_gym.agents.backends.Executor` whose workers are up and hold their envs
    (what a long battery approaches: start-up paid once).

Every backend's totals are checked equal to the serial ones (the run stops if not).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from aca_gym.agents.backends import BACKENDS, Executor
from aca_gym.agents.battery import OPERATORS, SCENARIOS, BatteryTask, fly_task, run_battery


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1, help="episodes per operator-scenario pair (default 1)")
    parser.add_argument("--seconds", type=float, default=10.0, help="flight time per episode (s, default 10)")
    parser.add_argument("--jobs", type=int, default=2, help="workers of process and ray (default 2)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds; medians are printed (default 3)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if min(args.episodes, args.jobs, args.rounds) < 1 or not args.seconds > 0:
        parser.error("--episodes, --jobs, --rounds must be >= 1 and --seconds > 0")
    tasks = [
        BatteryTask(s, {}, o, args.seed + i, args.seconds)
        for s in SCENARIOS
        for o in OPERATORS
        for i in range(args.episodes)
    ]
    n = len(tasks)
    print(f"{n} shielded battery episodes of {args.seconds:g} s, {os.cpu_count()} CPUs, jobs {args.jobs}")
    cold: dict[str, list[float]] = {b: [] for b in BACKENDS}
    warm: dict[str, list[float]] = {b: [] for b in BACKENDS}
    reference = None
    for _ in range(args.rounds):
        for backend in BACKENDS:
            jobs = None if backend == "serial" else args.jobs
            t0 = time.perf_counter()
            result = run_battery({}, args.episodes, seed=args.seed, seconds=args.seconds, backend=backend, jobs=jobs)
            cold[backend].append(n / (time.perf_counter() - t0))
            reference = reference or result.__dict__
            if result.__dict__ != reference:
                raise SystemExit(f"backend {backend}: the battery totals differ from serial's")
    for backend in BACKENDS:
        with Executor(backend, jobs=None if backend == "serial" else args.jobs) as executor:
            executor.map(fly_task, tasks)  # workers up, envs built
            for _ in range(args.rounds):
                t0 = time.perf_counter()
                executor.map(fly_task, tasks)
                warm[backend].append(n / (time.perf_counter() - t0))
    base_cold, base_warm = statistics.median(cold["serial"]), statistics.median(warm["serial"])
    print(f"{'backend':14s} {'cold ep/s':>10s} {'x serial':>9s} {'warm ep/s':>10s} {'x serial':>9s}")
    for backend in BACKENDS:
        label = backend if backend == "serial" else f"{backend} x{args.jobs}"
        c, w = statistics.median(cold[backend]), statistics.median(warm[backend])
        print(f"{label:14s} {c:10.2f} {c / base_cold:9.2f} {w:10.2f} {w / base_warm:9.2f}")
    print(f"(load average {os.getloadavg()[0]:.1f} at the end)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
