"""Safety battery: every reckless operator in every scenario, seeded 20 s episodes, with and without the shield.

    python benchmarks/safety_battery.py                    # >= 1,000 shielded episodes (default settings)
    python benchmarks/safety_battery.py --episodes 2 --variants default paper deepest3 tau6
    python benchmarks/safety_battery.py --margins 0 0.02 0.05 0.1
    python benchmarks/safety_battery.py --backend ray --address ray://head:10001   # on a Ray cluster

Prints, per shield variant: collision episodes, episodes, the 95% upper confidence bound on the
per-episode collision probability (``aca_gym.metrics.binomial_upper_bound``), the least clearance (m),
mean du norm, fallback and intervention rates, goals reached by ``reckless-beeline``; and the same battery
without the shield (collisions in most runs: the battery is hard).

The battery itself is :mod:`aca_gym.agents.battery` (``tests/shields/test_safety_battery.py`` runs it at a
smaller count); this script only parses the options and prints.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from aca_gym.agents.backends import add_backend_arguments, backend_from_args
from aca_gym.agents.battery import OPERATORS, SCENARIOS, VARIANTS, run_battery
from aca_gym.agents.progress import add_progress_argument, step_bar


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--episodes",
        type=int,
        default=21,
        help="episodes per operator-scenario pair (default 21: 8 operators x 6 scenarios x 21 = 1,008)",
    )
    parser.add_argument("--variants", nargs="+", default=["default"], choices=sorted(VARIANTS))
    parser.add_argument("--margins", nargs="*", type=float, default=[], help="also run default at these margins")
    parser.add_argument("--unshielded", action="store_true", help="also run without the shield")
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--clearances", action="store_true", help="print the pairs with the least clearance")
    add_backend_arguments(parser)
    add_progress_argument(parser)
    args = parser.parse_args()
    try:
        backend, address, jobs = backend_from_args(args)
    except ValueError as exc:
        parser.error(str(exc))
    runs: list[tuple[str, dict[str, Any] | None]] = [(v, VARIANTS[v]) for v in args.variants]
    runs += [(f"margin={m:g}", {"margin": m}) for m in args.margins]
    if args.unshielded:
        runs.append(("none", None))
    for label, shield in runs:
        t0 = time.perf_counter()
        bar = step_bar(not args.no_progress, len(SCENARIOS) * len(OPERATORS) * args.episodes, label)
        collided = [0]

        def arrived(rec: Any, bar=bar, collided=collided) -> None:
            collided[0] += int(rec.collision)
            bar(1, postfix=f"{collided[0]} collided")

        try:
            result = run_battery(
                shield, args.episodes, seed=args.seed, backend=backend, address=address, jobs=jobs, on_episode=arrived
            )
        finally:
            bar(0, close=True)
        print(result.line(label), f" ({time.perf_counter() - t0:.0f} s)", flush=True)
        bad = {k: v for k, v in result.per_pair.items() if v[0] and shield is not None}
        if bad:
            print("   collisions by pair:", {f"{s}/{o}": v[0] for (s, o), v in bad.items()}, flush=True)
        if args.clearances and shield is not None:
            tight = sorted(result.per_pair.items(), key=lambda kv: kv[1][2])[:6]
            print("   least clearance by pair:", {f"{s}/{o}": round(v[2], 3) for (s, o), v in tight}, flush=True)


if __name__ == "__main__":
    main()
