"""Decision time of the sensed shield, an older ``shields/perception.py`` against the working tree's, in one run.

    python benchmarks/sensed_decision.py --old HEAD~1 --rounds 3 --episodes 3

Each round runs one child process per variant, alternately (old, new, old, new, ...), so both see the same load.
A child flies the seeded beeline flights of ``benchmarks/perception.py --part decision`` (lidar, 5 s each) with
the oracle and the sensed shield and prints the median and p95 of :meth:`ACAFilter.decide` and of the map
update per step.  The old variant loads ``git show REV:shields/perception.py`` as ``aca_gym.shields.perception``
before the rest of the shield imports it; each variant compiles into its own numba cache directory (numba does
not notice a changed callee in another module's cache), so the first round also compiles and is left out.
The summary is the median over the remaining rounds of each child's median and p95.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

_HERE = os.path.dirname(os.path.abspath(__file__))
_REPO = os.path.dirname(_HERE)


def _load_old(source: str) -> None:
    """Import ``aca_gym.shields`` with its perception module taken from the file ``source``."""
    import importlib.util

    import aca_gym

    spec = importlib.util.find_spec("aca_gym.shields")
    package = importlib.util.module_from_spec(spec)
    sys.modules["aca_gym.shields"] = package
    aca_gym.shields = package
    old = importlib.util.spec_from_file_location("aca_gym.shields.perception", source)
    module = importlib.util.module_from_spec(old)
    sys.modules["aca_gym.shields.perception"] = module
    old.loader.exec_module(module)
    spec.loader.exec_module(package)


def child(episodes: int, seconds: float, map_fill: float) -> dict:
    """Median and p95 (ms) of the decision time (oracle, sensed) and of the sensed map update per step."""
    import gymnasium
    from perception import goal_action  # this folder's benchmarks/perception.py (after _load_old)

    from aca_gym.shields.wrapper import ACAShield

    out = {}
    for perception in ("oracle", "sensed"):
        times, updates = [], []
        for seed in range(episodes):
            env = ACAShield(gymnasium.make("ACARoom-v0", sensor="lidar"), perception=perception, map_fill=map_fill)
            env.reset(seed=seed)
            filt = env.filter
            for _ in range(int(seconds * 50)):
                state, action = env.unwrapped.state, goal_action(env)
                t0 = time.perf_counter()
                filt.decide(state, action.astype(np.float64) * env.command_limits)
                times.append(time.perf_counter() - t0)
                frames = env.sensed_map.frames if env.sensed_map is not None else 0
                _, _, term, trunc, info = env.step(action)
                if perception == "sensed" and env.sensed_map.frames > frames:  # a fresh frame was integrated
                    updates.append(info["shield"]["map_update_s"])
                if term or trunc:
                    break
            env.close()
        ms = np.array(times) * 1e3
        out[perception] = [float(np.median(ms)), float(np.percentile(ms, 95)), len(ms)]
        if updates:
            ups = np.array(updates) * 1e3
            out["map_update"] = [float(np.median(ups)), float(np.percentile(ups, 95)), len(ups)]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", default="HEAD", help="git revision of shields/perception.py to compare against")
    parser.add_argument("--rounds", type=int, default=3, help="measured rounds (one more compiles)")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--map-fill", type=float, default=0.0, help="the sensed shield's map_fill (m; default 0)")
    parser.add_argument("--child", choices=("old", "new"), help=argparse.SUPPRESS)
    parser.add_argument("--source", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        if args.child == "old":
            _load_old(args.source)
        print(json.dumps(child(args.episodes, args.seconds, args.map_fill)))
        return
    work = tempfile.mkdtemp(prefix="sensed_decision_")
    source = os.path.join(work, "perception.py")
    with open(source, "w") as f:
        f.write(
            subprocess.run(
                ["git", "-C", _REPO, "show", f"{args.old}:shields/perception.py"],
                check=True,
                capture_output=True,
                text=True,
            ).stdout
        )
    results = {"old": [], "new": []}
    for r in range(args.rounds + 1):
        for variant in ("old", "new"):
            env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(work, f"cache_{variant}"), MPLBACKEND="Agg")
            cmd = [
                sys.executable,
                __file__,
                "--child",
                variant,
                "--source",
                source,
                "--episodes",
                str(args.episodes),
                "--seconds",
                str(args.seconds),
                "--map-fill",
                str(args.map_fill),
            ]
            line = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout.splitlines()[-1]
            if r > 0:
                results[variant].append(json.loads(line))
                print(f"round {r} {variant}: {line}", flush=True)
    for variant, rows in results.items():
        parts = []
        for key in ("sensed", "oracle", "map_update"):
            med = np.median([row[key][0] for row in rows])
            p95 = np.median([row[key][1] for row in rows])
            parts.append(f"{key} median {med:.3f} ms p95 {p95:.3f} ms")
        print(f"{variant:>3} ({args.old if variant == 'old' else 'working tree'}): " + "; ".join(parts))


if __name__ == "__main__":
    main()
