"""Speed and safety of the sensed shield's perception (issue 9).

    python benchmarks/perception.py --part map                 # numba voxel map vs OctoMap, per lidar frame
    python benchmarks/perception.py --part decision            # decision time, sensed vs oracle

``map``: the lidar frames (64 x 8) of one seeded shielded flight in the default scenario are recorded, then fed
to :class:`aca_gym.shields.perception.SensedMap` (update = ray integration + closing + distance field) and
to ``octomap.OcTree.insertPointCloud`` (``octomap-python``, if installed); the query is the first hit of one
predicted path (63 points, 1.25 s): the compiled map query vs one ``OcTree.search`` per half-voxel sample.
``decision``: the filter's decision time on the same seeded beeline flights (lidar), oracle vs sensed.
``battery``: the reckless operators of the safety battery x scenarios x seeds, each episode flown with the
oracle and with the sensed shield (lidar at its default noise and dropout) on the same seed: collisions,
reckless-beeline goals and frozen episodes (agents.compare's rule), mean |du|, wall time::

    python benchmarks/perception.py --part battery --scenarios default,cluttered,stress_slabs --seeds 2
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import numpy as np

import aca_gym  # noqa: F401  (registers ACARoom-v0)
from aca_gym.shields.perception import SensedMap
from aca_gym.shields.wrapper import ACAShield


def record_frames(seed: int = 0, steps: int = 500) -> tuple[np.ndarray, list[dict]]:
    """The start and every fresh lidar frame of a shielded flight toward the goal (default scenario)."""
    env = ACAShield(gymnasium.make("ACARoom-v0", sensor="lidar"))
    _, info = env.reset(seed=seed)
    start = np.array(info["sensor"]["origin"])
    frames = [dict(info["sensor"])]
    for _ in range(steps):
        state = env.unwrapped.state
        to_goal = env.unwrapped.goal - state[:3]
        action = np.clip([to_goal[2], -to_goal[1], to_goal[0]], -1.0, 1.0).astype(np.float32)
        _, _, terminated, truncated, info = env.step(action)
        if info["sensor"]["fresh"]:
            frames.append({k: np.array(v) if isinstance(v, np.ndarray) else v for k, v in info["sensor"].items()})
        if terminated or truncated:
            break
    env.close()
    return start, frames


def summary(values: list[float]) -> str:
    ms = np.array(values) * 1e3
    return f"median {np.median(ms):8.3f} ms  p95 {np.percentile(ms, 95):8.3f} ms  (n={len(ms)})"


def bench_map(resolution: float) -> None:
    start, frames = record_frames()
    m = SensedMap(resolution=resolution)
    m.reset(start, frames[0])  # compiles
    times = []
    m.reset(start, frames[0])
    for frame in frames[1:]:
        t0 = time.perf_counter()
        m.update(frame)
        times.append(time.perf_counter() - t0)
    print(f"numba map ({resolution:g} m) update per frame: {summary(times)}")
    origin = frames[-1]["origin"]
    path = np.linspace(origin, origin + np.array([1.5, 0.3, 0.0]), 63)
    m.geometry.first_hit(path, 0.35)
    t0 = time.perf_counter()
    n = 2000
    for _ in range(n):
        m.geometry.first_hit(path, 0.35)
    print(f"numba map first_hit of a 63-point path: {(time.perf_counter() - t0) / n * 1e6:.1f} us")
    try:
        import octomap
    except ImportError:
        print("octomap-python not installed: pip install octomap-python to compare")
        return
    tree = octomap.OcTree(resolution)
    otimes = []
    for frame in frames:
        r = np.nan_to_num(frame["ranges"], nan=-1.0)
        keep = r > 0
        cloud = frame["origin"] + np.minimum(r[keep], frame["max_range"])[:, None] * frame["directions"][keep]
        t0 = time.perf_counter()
        tree.insertPointCloud(cloud, np.asarray(frame["origin"], dtype=np.float64), maxrange=frame["max_range"] - 1e-6)
        otimes.append(time.perf_counter() - t0)
    print(f"OctoMap ({resolution:g} m) insertPointCloud per frame: {summary(otimes[1:])}")
    samples = np.concatenate([np.linspace(path[k], path[k + 1], 4, endpoint=False) for k in range(len(path) - 1)])
    t0 = time.perf_counter()
    n = 50
    for _ in range(n):
        for p in samples:
            node = tree.search(p)
            try:
                tree.isNodeOccupied(node)
            except octomap.NullPointerException:
                pass  # unknown
    per = (time.perf_counter() - t0) / n
    print(
        f"OctoMap: one search per half-voxel sample of that path ({len(samples)} samples, occupancy only, "
        f"no distance): {per * 1e6:.1f} us"
    )


def bench_decision(episodes: int, seconds: float) -> None:
    for perception in ("oracle", "sensed"):
        times = []
        for seed in range(episodes):
            env = ACAShield(gymnasium.make("ACARoom-v0", sensor="lidar"), perception=perception)
            env.reset(seed=seed)
            filt = env.filter
            for _ in range(int(seconds * 50)):
                state = env.unwrapped.state
                to_goal = env.unwrapped.goal - state[:3]
                action = np.clip([to_goal[2], -to_goal[1], 2.0 * to_goal[0]], -1.0, 1.0).astype(np.float32)
                t0 = time.perf_counter()
                filt.decide(state, action.astype(np.float64) * env.command_limits)
                times.append(time.perf_counter() - t0)
                _, _, term, trunc, _ = env.step(action)
                if term or trunc:
                    break
            env.close()
        print(f"decision time {perception:>6}: {summary(times)}")


def bench_battery(scenarios: list[str], operators: list[str], seeds: int, seconds: float) -> None:
    from aca_gym.agents.battery import fly_operator
    from aca_gym.agents.compare import frozen

    rows = {
        p: {"episodes": 0, "collisions": 0, "beeline": 0, "goals": 0, "frozen": 0, "du": [], "wall": 0.0}
        for p in ("oracle", "sensed")
    }
    for scenario in scenarios:
        for perception in ("oracle", "sensed"):
            env = ACAShield(
                gymnasium.make("ACARoom-v0", scenario=scenario, sensor="lidar", max_episode_steps=10**6),
                perception=perception,
            )
            row = rows[perception]
            for operator in operators:
                for seed in range(seeds):
                    t0 = time.perf_counter()
                    rec = fly_operator(env, operator, seed, seconds)
                    row["wall"] += time.perf_counter() - t0
                    row["episodes"] += 1
                    row["collisions"] += int(rec.collision)
                    row["du"].append(float(np.mean(rec.delta_u_norms)) if rec.steps else 0.0)
                    if rec.collision:
                        print(f"  COLLISION {perception} {scenario} {operator} seed {seed}")
                    if operator == "reckless-beeline":
                        row["beeline"] += 1
                        row["goals"] += int(rec.success)
                        goal = np.asarray(env.unwrapped.goal)
                        distances = np.linalg.norm(rec.positions - goal, axis=1)
                        row["frozen"] += int(frozen(distances, env.unwrapped.control_dt, rec.success))
            env.close()
    for perception, row in rows.items():
        print(
            f"{perception:>6}: {row['episodes']} episodes  collisions {row['collisions']}  beeline goals "
            f"{row['goals']}/{row['beeline']}  frozen {row['frozen']}/{row['beeline']}  mean |du| "
            f"{np.mean(row['du']):.4f}  wall {row['wall']:.1f} s "
            f"({row['wall'] / max(row['episodes'], 1):.2f} s/episode)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("map", "decision", "battery"), default="map")
    parser.add_argument("--scenarios", default="default,cluttered,stress_slabs,stress_pockets")
    parser.add_argument("--operators", default="", help="comma-separated; default: the battery's OPERATORS")
    parser.add_argument("--resolution", type=float, default=0.05)
    parser.add_argument("--episodes", type=int, default=3, help="decision: episodes per perception")
    parser.add_argument("--seeds", type=int, default=1, help="battery: seeds per scenario and operator")
    parser.add_argument("--seconds", type=float, default=None, help="episode length (s); decision 5, battery 20")
    args = parser.parse_args()
    if args.part == "map":
        bench_map(args.resolution)
    elif args.part == "decision":
        bench_decision(args.episodes, args.seconds or 5.0)
    else:
        from aca_gym.agents.battery import OPERATORS

        operators = args.operators.split(",") if args.operators else list(OPERATORS)
        bench_battery(args.scenarios.split(","), operators, args.seeds, args.seconds or 20.0)


if __name__ == "__main__":
    main()
