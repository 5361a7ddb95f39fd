"""Speed and safety of the sensed shield's perception (issue 9).

    python benchmarks/perception.py --part map                 # numba voxel map vs OctoMap, per lidar frame
    python benchmarks/perception.py --part decision            # decision time, sensed vs oracle
    python benchmarks/perception.py --part decision --decision-workload reckless --episodes 2
    python benchmarks/perception.py --part breakdown           # where the sensed decision's time goes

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
from aca_gym.agents.progress import add_progress_argument, step_bar
from aca_gym.shields.perception import SensedMap
from aca_gym.shields.wrapper import ACAShield


def goal_action(env, pitch_gain: float = 2.0) -> np.ndarray:
    """The beeline pilot of these benchmarks: normalised (vz, roll, pitch) toward ``env``'s goal, clipped."""
    to_goal = env.unwrapped.goal - env.unwrapped.state[:3]
    return np.clip([to_goal[2], -to_goal[1], pitch_gain * to_goal[0]], -1.0, 1.0).astype(np.float32)


def record_frames(seed: int = 0, steps: int = 500) -> tuple[np.ndarray, list[dict]]:
    """The start and every fresh lidar frame of a shielded flight toward the goal (default scenario)."""
    env = ACAShield(gymnasium.make("ACARoom-v0", sensor="lidar"))
    _, info = env.reset(seed=seed)
    start = np.array(info["sensor"]["origin"])
    frames = [dict(info["sensor"])]
    for _ in range(steps):
        action = goal_action(env, pitch_gain=1.0)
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


def bench_decision(episodes: int, seconds: float, operators: list[str] | None = None, progress: bool = False) -> None:
    """Decision time of the filter (oracle and sensed, the same seeds): the beeline flights by default, or the
    scripted ``operators`` (``--decision-workload reckless``: the battery's reckless operators, one timed
    ``decide`` per control step inside the shield's own ``step``)."""
    from aca_gym.agents.operators import make_operator

    bar = step_bar(progress, 2 * len(operators or [None]) * episodes, "decision")
    for perception in ("oracle", "sensed"):
        times = []
        for name in operators or [None]:
            for seed in range(episodes):
                env = ACAShield(gymnasium.make("ACARoom-v0", sensor="lidar"), perception=perception)
                obs, _ = env.reset(seed=seed)
                filt = env.filter
                operator = None
                if name is not None:
                    base = env.unwrapped
                    operator = make_operator(name, base.room, base.command_limits, seed=seed)
                    operator.reset(base.room, seed=seed)
                    real = filt.decide

                    def timed(state, command, real=real, times=times):
                        t0 = time.perf_counter()
                        out = real(state, command)
                        times.append(time.perf_counter() - t0)
                        return out

                    filt.decide = timed
                for _ in range(int(seconds * 50)):
                    if operator is None:
                        state, action = env.unwrapped.state, goal_action(env)
                        t0 = time.perf_counter()
                        filt.decide(state, action.astype(np.float64) * env.command_limits)
                        times.append(time.perf_counter() - t0)
                    else:
                        action, _ = operator.predict(obs)
                    obs, _, term, trunc, _ = env.step(action)
                    if term or trunc:
                        break
                env.close()
                bar(1, postfix=perception)
        label = "beeline" if operators is None else f"{len(operators)} operators"
        print(f"decision time {perception:>6} ({label} x {episodes} seeds): {summary(times)}")
    bar(0, close=True)


class _Timed:
    """A callable that runs ``fn`` and adds its wall time (s) and one call to ``book[name]`` of the current
    decision (``book`` is reset by the caller before each decision)."""

    def __init__(self, fn, book: dict, name: str, after=None):
        self.fn, self.book, self.name, self.after = fn, book, name, after

    def __call__(self, *args):
        t0 = time.perf_counter()
        out = self.fn(*args)
        dt = time.perf_counter() - t0
        entry = self.book.setdefault(self.name, [0, 0.0])
        entry[0] += 1
        entry[1] += dt
        if self.after is not None:
            self.after(args, out)
        return out


def _fly_decisions(episodes: int, seconds: float, on_decision, scenario: str = "default") -> list[np.ndarray]:
    """The sensed beeline flights of :func:`bench_decision`; ``on_decision(env, state, command)`` makes the
    decision (timed as the caller likes); the flown positions per episode (to check that passes agree)."""
    flown = []
    for seed in range(episodes):
        env = ACAShield(gymnasium.make("ACARoom-v0", scenario=scenario, sensor="lidar"), perception="sensed")
        env.reset(seed=seed)
        positions = []
        for _ in range(int(seconds * 50)):
            state, action = env.unwrapped.state, goal_action(env)
            on_decision(env, state, action.astype(np.float64) * env.command_limits)
            _, _, term, trunc, _ = env.step(action)
            positions.append(np.array(env.unwrapped.state[:3]))
            if term or trunc:
                break
        env.close()
        flown.append(np.asarray(positions))
    return flown


def bench_breakdown(episodes: int, seconds: float, scenario: str = "default") -> None:
    """Where the sensed decision time goes, in two passes over the same seeded flights (``--part breakdown``).

    Pass A (compiled code, as flown): each ``decide`` split into the Python-level calls of the filter: the
    detection first hit on the map, the compiled iteration (``iterate``, its own map hits inside), the
    tolerance first hit, the fallback's compiled rating (``rate``: candidate rollouts and their map hits,
    and the verification one cycle later), the fallback's clearance ranking (``MapGeometry.clearance``, only
    when no candidate is free) and the rest (prediction, candidates, Python).  Pass B (same flights, same
    decisions): ``iterate``, ``rate`` and its helpers run as Python (``py_func``) so that every map first hit
    inside them is counted and timed (the compiled query, called from Python: about 1 us of call overhead
    each, measured and subtracted), each one twice: as flown (cold: distances searched and cached) and
    again at once (warm: all distances cached), so cold - warm is the on-demand distance search and warm the
    sampling and trilinear lookups.  Pass B's decisions are joined to pass A's by index (the flights agree
    bit for bit; checked).
    """
    import aca_gym.shields.fallback as fb
    import aca_gym.shields.filter as flt
    import aca_gym.shields.iteration as it
    from aca_gym.shields.perception import map_first_hit

    book: dict = {}
    totals, rows, kinds, fresh = [], [], [], []
    last_refresh = [None]

    def patch_geometry(env) -> None:
        filt = env.filter
        geom = filt.facets
        if getattr(geom, "_bench_patched", False):
            return
        real_hit = geom.first_hit

        def hit(path, inflate, tol=1e-3):
            name = "detect first_hit" if inflate == filt.detection_inflate else "tolerance first_hit"
            return _Timed(real_hit, book, name)(path, inflate, tol)

        geom.first_hit = hit
        geom.clearance = _Timed(geom.clearance, book, "fallback clearance")
        geom._bench_patched = True

    def decide_a(env, state, command) -> None:
        patch_geometry(env)
        book.clear()
        refreshes = env.sensed_map.map.refreshes
        fresh.append(refreshes != last_refresh[0])  # O recomputed since the last decision: distances cold
        last_refresh[0] = refreshes
        t0 = time.perf_counter()
        d = env.filter.decide(state, command)
        totals.append(time.perf_counter() - t0)
        rows.append({k: v[1] for k, v in book.items()})
        kinds.append("fallback" if d.fallback else ("intervened" if d.intervened else "pass"))

    real_iterate, real_rate = flt.iterate, flt.rate
    flt.iterate = _Timed(real_iterate, book, "iterate")
    flt.rate = _Timed(real_rate, book, "rate")
    _fly_decisions(1, 1.0, lambda env, s, c: env.filter.decide(s, c))  # compile everything first
    totals.clear(), rows.clear(), kinds.clear(), fresh.clear()
    flown_a = _fly_decisions(episodes, seconds, decide_a, scenario)
    flt.iterate, flt.rate = real_iterate, real_rate

    # Pass B: Python-mode iterate / rate with every map first hit counted and split cold / warm.
    inner: list[dict] = []
    where = ["iterate"]

    def counted_hit(path, grid, inflate, tol, normals, offsets, counter):
        t0 = time.perf_counter()
        out = map_first_hit(path, grid, inflate, tol, normals, offsets, counter)
        cold = time.perf_counter() - t0
        after = counter[0]
        saved = (normals.copy(), offsets.copy())
        t0 = time.perf_counter()
        map_first_hit(path, grid, inflate, tol, normals, offsets, counter)
        warm = time.perf_counter() - t0
        counter[0] = after  # the repeat's hit record is dropped: the ring holds what the flight wrote
        normals[:], offsets[:] = saved
        entry = inner[-1].setdefault(where[0], [0, 0.0, 0.0])
        entry[0] += 1
        entry[1] += cold
        entry[2] += warm
        return out

    def in_rate(fn, label):
        def run(*args):
            where[0] = label
            try:
                return fn(*args)
            finally:
                where[0] = "rate: candidates"

        return run

    saved = (it.map_first_hit, fb.map_first_hit, fb._is_free, fb._brake_exists, flt.iterate, flt.rate)
    it.map_first_hit = fb.map_first_hit = counted_hit
    fb._is_free = fb._is_free.py_func
    fb._brake_exists = in_rate(fb._brake_exists.py_func, "rate: verification")

    def iterate_py(*args):
        where[0] = "iterate"
        return it.iterate.py_func(*args)

    def rate_py(*args):
        where[0] = "rate: candidates"
        return fb.rate.py_func(*args)

    flt.iterate, flt.rate = iterate_py, rate_py

    def decide_b(env, state, command) -> None:
        inner.append({})
        env.filter.decide(state, command)

    try:
        flown_b = _fly_decisions(episodes, seconds, decide_b, scenario)
    finally:
        it.map_first_hit, fb.map_first_hit, fb._is_free, fb._brake_exists, flt.iterate, flt.rate = saved
    same = len(flown_a) == len(flown_b) and all(np.array_equal(a, b) for a, b in zip(flown_a, flown_b, strict=True))
    # The call overhead of the compiled query from Python: a path that stays in the start bubble (no hit).
    overhead = _call_overhead()

    total = np.array(totals)
    p95 = np.percentile(total, 95)
    tail = total >= p95
    print(f"{scenario}, {episodes} beeline flights x {seconds:g} s, lidar; this tree's shield")
    print(f"decision time sensed: {summary(list(total))}; flights agree in both passes: {same}")
    counts = {k: kinds.count(k) for k in ("pass", "intervened", "fallback")}
    tail_kinds = {k: sum(1 for i in np.nonzero(tail)[0] if kinds[i] == k) for k in counts}
    print(f"decisions: {counts}; at or above the p95 ({p95 * 1e3:.3f} ms): {tail_kinds}")
    after = np.array(fresh)
    print(
        f"decisions right after O was recomputed (a fresh frame flipped voxels; cached distances dropped): "
        f"{after.sum()} of {len(after)}, {int(after[tail].sum())} of the {int(tail.sum())} in the p95 tail; "
        f"median {np.median(total[after]) * 1e3:.3f} ms after, {np.median(total[~after]) * 1e3:.3f} ms otherwise"
    )
    print(f"map first_hit call overhead from Python (subtracted in pass B): {overhead * 1e6:.2f} us")
    phases = ["detect first_hit", "iterate", "tolerance first_hit", "rate", "fallback clearance"]
    for label, mask in (("all decisions", np.ones_like(tail)), ("p95 tail", tail)):
        idx = np.nonzero(mask)[0]
        whole = total[idx].sum()
        print(f"-- {label}: {len(idx)} decisions, {whole * 1e3:.1f} ms in all, mean {whole / len(idx) * 1e3:.3f} ms")
        parts = {name: sum(rows[i].get(name, 0.0) for i in idx) for name in phases}
        parts["rest (prediction, candidates, Python)"] = whole - sum(parts.values())
        for name, value in parts.items():
            print(f"   {name:40s} {value * 1e3:9.2f} ms  {100 * value / whole:5.1f} %")
        if not same:
            continue
        for region in ("iterate", "rate: candidates", "rate: verification"):
            n = sum(inner[i].get(region, [0])[0] for i in idx)
            cold = sum(inner[i].get(region, [0, 0.0])[1] for i in idx) - n * overhead
            warm = sum(inner[i].get(region, [0, 0.0, 0.0])[2] for i in idx) - n * overhead
            print(
                f"   inside {region:20s} {n:6d} map first hits: {cold * 1e3:8.2f} ms as flown "
                f"({100 * cold / whole:5.1f} % of the decision time), of which distance search "
                f"{(cold - warm) * 1e3:7.2f} ms, samples + lookups {warm * 1e3:7.2f} ms"
            )


def _call_overhead() -> float:
    """Seconds per call of the compiled map first hit from Python on a 2-point path in known free space."""
    from aca_gym.shields.perception import SensedMap

    m = SensedMap(start_bubble=1.0, extent=(4.0, 4.0, 4.0))
    empty = {"fresh": False, "origin": np.zeros(3), "directions": np.zeros((0, 3)), "ranges": np.zeros(0)}
    m.reset(np.zeros(3), {**empty, "max_range": 5.0})
    path = np.zeros((2, 3))
    m.geometry.first_hit(path, 0.1)
    n = 20000
    t0 = time.perf_counter()
    for _ in range(n):
        m.geometry.first_hit(path, 0.1)
    return (time.perf_counter() - t0) / n


def bench_battery(
    scenarios: list[str],
    operators: list[str],
    seeds: int,
    seconds: float,
    perceptions: tuple[str, ...],
    progress: bool = False,
) -> None:
    from aca_gym.agents.battery import fly_operator
    from aca_gym.agents.compare import frozen

    rows = {
        p: {"episodes": 0, "collisions": 0, "beeline": 0, "goals": 0, "frozen": 0, "du": [], "wall": 0.0}
        for p in perceptions
    }
    bar = step_bar(progress, len(scenarios) * len(perceptions) * len(operators) * seeds, "battery")
    for scenario in scenarios:
        for perception in perceptions:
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
                    bar(1, postfix=f"{scenario} {perception}")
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
    bar(0, close=True)
    for perception, row in rows.items():
        print(
            f"{perception:>6}: {row['episodes']} episodes  collisions {row['collisions']}  beeline goals "
            f"{row['goals']}/{row['beeline']}  frozen {row['frozen']}/{row['beeline']}  mean |du| "
            f"{np.mean(row['du']):.4f}  wall {row['wall']:.1f} s "
            f"({row['wall'] / max(row['episodes'], 1):.2f} s/episode)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("map", "decision", "breakdown", "battery"), default="map")
    parser.add_argument(
        "--scenarios", default="default,cluttered,stress_slabs,stress_pockets", help="breakdown: the first only"
    )
    parser.add_argument("--operators", default="", help="comma-separated; default: the battery's OPERATORS")
    parser.add_argument(
        "--decision-workload",
        choices=("beeline", "reckless"),
        default="beeline",
        help="decision: seeded beeline flights of 5 s, or the battery's reckless operators (20 s each)",
    )
    parser.add_argument(
        "--perceptions", default="oracle,sensed", help="battery: which shields fly each episode (oracle,sensed)"
    )
    parser.add_argument("--resolution", type=float, default=0.05)
    parser.add_argument("--episodes", type=int, default=3, help="decision: episodes per perception")
    parser.add_argument("--seeds", type=int, default=1, help="battery: seeds per scenario and operator")
    parser.add_argument("--seconds", type=float, default=None, help="episode length (s); decision 5, battery 20")
    add_progress_argument(parser)
    args = parser.parse_args()
    progress = not args.no_progress
    from aca_gym.agents.battery import OPERATORS

    operators = args.operators.split(",") if args.operators else list(OPERATORS)
    if args.part == "map":
        bench_map(args.resolution)
    elif args.part == "decision":
        if args.decision_workload == "reckless":
            bench_decision(args.episodes, args.seconds or 20.0, operators, progress=progress)
        else:
            bench_decision(args.episodes, args.seconds or 5.0, progress=progress)
    elif args.part == "breakdown":
        bench_breakdown(args.episodes, args.seconds or 5.0, args.scenarios.split(",")[0])
    else:
        perceptions = tuple(p.strip() for p in args.perceptions.split(","))
        if not perceptions or any(p not in ("oracle", "sensed") for p in perceptions):
            parser.error(f"--perceptions: a comma-separated subset of oracle,sensed, got {args.perceptions!r}")
        bench_battery(args.scenarios.split(","), operators, args.seeds, args.seconds or 20.0, perceptions, progress)


if __name__ == "__main__":
    main()
