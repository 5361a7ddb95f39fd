"""Speed of the ACA shield: one decision without and with intervention, env steps/s, cost vs facet count.

    python benchmarks/shield.py            # about 30 s
    python benchmarks/shield.py --quick    # fewer repetitions

Every number is a median over repetitions measured in this one run (``time.perf_counter_ns``); the numba
kernels are compiled (or loaded from the on-disk cache) by a warm-up before any timed region.  Budgets
(issue 3): no predicted collision <= 50 us, with intervention <= 300 us, shielded env steps/s >= half the
unshielded, <= 1 ms at 10,000 facets.
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import numpy as np

import aca_gym  # noqa: F401
from aca_gym.geometry import box_facets, room_facets
from aca_gym.room import ROOM_FACETS
from aca_gym.shield_config import ShieldConfig, load_model_config
from aca_gym.shields import ACAShield
from aca_gym.shields.filter import ACAFilter

LIMITS = np.array([1.0, 0.4, 0.4])
RADIUS = 0.3


def _state(p, v):
    x = np.zeros(12)
    x[:3], x[3:6] = p, v
    return x


def _median_us(fn, reps: int) -> float:
    times = np.empty(reps)
    for i in range(reps):
        t0 = time.perf_counter_ns()
        fn()
        times[i] = time.perf_counter_ns() - t0
    return float(np.median(times)) / 1e3


def _boxes(n_boxes: int, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """``n_boxes`` small boxes in a 40 x 40 x 6 m room, kept out of the 6 x 5 m test corridor."""
    size = np.array([40.0, 40.0, 6.0])
    boxes = []
    while len(boxes) < n_boxes:
        c = rng.uniform([1, 1, 0.5], size - [1, 1, 0.5])
        if 8.0 < c[0] < 14.0 and 8.0 < c[1] < 13.0:
            continue
        boxes.append((c, rng.uniform(0.1, 0.4, 3), float(rng.uniform(-1, 1))))
    # A wall slab in the corridor at x = 13 m to intervene against.
    boxes.append((np.array([13.5, 10.5, 3.0]), np.array([0.3, 2.0, 3.0]), 0.0))
    return boxes


def _scene(boxes):
    size = np.array([40.0, 40.0, 6.0])
    return lambda inflate: np.concatenate(
        [room_facets(size, inflate)] + [box_facets(c, h, yaw, inflate) for c, h, yaw in boxes]
    )


def _filter(facets) -> ACAFilter:
    """The default filter on ``facets(inflate) -> (F, 3, 3)`` (detection, true surface, tolerance facets), whose
    first 12 facets are the room."""
    f = ACAFilter(load_model_config("ardrone2"), ShieldConfig(), LIMITS, RADIUS)
    f.set_facets(facets(f.detection_inflate), facets(0.0), facets(f.tolerance_inflate), ROOM_FACETS)
    return f


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel the timed regions use, outside them."""
    from aca_gym.room import RoomConfig

    room = RoomConfig.from_dict(
        {"size": [6, 5, 3], "obstacles": [{"center": [3, 2.5, 1.5], "half_extents": [0.4, 0.4, 0.4]}]}
    )
    f = ACAFilter(load_model_config("ardrone2"), ShieldConfig(), LIMITS, RADIUS)
    f.set_source(room)
    for x, u in (
        (_state([1.5, 2.5, 1.5], [3, 0, 0]), [0.0, 0.0, 0.4]),
        (_state([5.6, 4.6, 0.4], [1, 1, -1]), [-1.0, -0.4, 0.4]),
    ):
        f.decide(x, np.array(u))
        f._fallback(x, np.array(u), None, [np.array([-1.0, 0.0, 0.0])])


def decision_times(reps: int) -> dict[str, float]:
    """Median decision times (us) in the 6 x 5 x 3 m room: free, head-on wall, corner."""
    f = _filter(lambda inflate: room_facets(np.array([6.0, 5.0, 3.0]), inflate))
    cases = {
        "no predicted collision": (_state([3, 2.5, 1.5], [0.5, 0.2, 0]), np.array([0.0, 0.1, 0.1])),
        "intervention: head-on wall at 3 m/s": (_state([4.0, 2.5, 1.5], [3.0, 0, 0]), np.array([0.0, 0.0, 0.4])),
        "intervention: pressing into a wall at rest": (_state([5.6, 2.5, 1.5], [0.0, 0, 0]), np.array([0.0, 0.0, 0.4])),
        "intervention: floor-wall-wall corner": (
            _state([5.0, 4.0, 0.8], [1.5, 1.2, -0.5]),
            np.array([-1.0, -0.4, 0.4]),
        ),
    }
    out = {}
    for name, (x, u) in cases.items():
        d = f.decide(x, u)
        assert d.intervened == name.startswith("intervention"), name
        out[name] = _median_us(lambda x=x, u=u: f.decide(x, u), reps)
        out[name + " [constraints]"] = d.constraints
    return out


def facet_scaling(reps: int) -> dict[int, tuple[float, float]]:
    """Median decision time (us) vs facet count: (free path, intervention at the corridor's wall)."""
    rng = np.random.default_rng(0)
    out = {}
    for n_facets in (12, 100, 1000, 10000):
        f = _filter(_scene(_boxes(max(0, -(-(n_facets - 24) // 12)), rng)))
        free = (_state([9.0, 10.5, 3.0], [0.5, 0, 0]), np.array([0.0, 0.0, 0.0]))
        hit = (_state([11.0, 10.5, 3.0], [2.5, 0, 0]), np.array([0.0, 0.0, 0.4]))
        assert not f.decide(*free).intervened and f.decide(*hit).intervened
        out[len(f.facets)] = (
            _median_us(lambda f=f, free=free: f.decide(*free), reps),
            _median_us(lambda f=f, hit=hit: f.decide(*hit), reps),
        )
    return out


def in_flight_times(seconds: float) -> dict[str, tuple[int, float, float]]:
    """Decision times (us) inside real episodes of reckless operators in the paper scenarios:
    (count, median, 95th percentile) for pass-through decisions, for interventions, for fallbacks."""
    from aca_gym.agents.operators import make_operator

    free, hit, fall = [], [], []
    for scenario, name, seed in [
        ("paper_boundary", "reckless-wall", 0),
        ("paper_boundary", "reckless-corner", 1),
        ("paper_boundary", "reckless-random", 2),
        ("paper_wall_protrusion", "reckless-oblique", 3),
        ("paper_edge", "reckless-obstacle", 4),
        ("cluttered", "reckless-beeline", 5),
        ("default", "reckless-random", 6),
        ("paper_floor_protrusion", "reckless-floor", 7),
    ]:
        env = ACAShield(gymnasium.make("ACARoom-v0", scenario=scenario, max_episode_steps=10**6))
        obs, _ = env.reset(seed=seed)
        base = env.unwrapped
        op = make_operator(name, base.room, base.command_limits, seed=seed)
        op.reset(room=base.room, seed=seed)
        decide = env.filter.decide

        def timed(state, command, _decide=decide):
            t0 = time.perf_counter_ns()
            d = _decide(state, command)
            (fall if d.fallback else hit if d.intervened else free).append((time.perf_counter_ns() - t0) / 1e3)
            return d

        env.filter.decide = timed
        for _ in range(int(seconds / 0.02)):
            action, _ = op.predict(obs)
            obs, _, term, trunc, _ = env.step(action)
            if term or trunc:
                break
        env.close()
    return {
        label: (len(v), float(np.median(v)) if v else float("nan"), float(np.percentile(v, 95)) if v else float("nan"))
        for label, v in (("pass-through", free), ("intervention", hit), ("fallback", fall))
    }


def env_rate(steps: int, repeats: int = 5) -> tuple[float, float]:
    """Median steps/s of ACARoom-v0 (paper_boundary) under a random operator, unshielded and shielded.

    The two are timed alternately, ``repeats`` times each on the same seeded actions, so that a change in
    the machine's load hits both; the medians are returned.
    """
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, 3)).astype(np.float32)
    envs = []
    for shielded in (False, True):
        env = gymnasium.make("ACARoom-v0", scenario="paper_boundary", max_episode_steps=10**6)
        env = ACAShield(env) if shielded else env
        env.reset(seed=0)
        for a in actions[:50]:  # warm-up
            env.step(a)
        envs.append(env)
    rates: list[list[float]] = [[], []]
    for _ in range(repeats):
        for i, env in enumerate(envs):
            env.reset(seed=1)
            t0 = time.perf_counter()
            for a in actions:
                _, _, term, trunc, _ = env.step(a)
                if term or trunc:
                    env.reset()
            rates[i].append(steps / (time.perf_counter() - t0))
    for env in envs:
        env.close()
    return float(np.median(rates[0])), float(np.median(rates[1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    reps = 300 if args.quick else 2000
    warm_up()
    print("decision time (median, us):")
    for name, value in decision_times(reps).items():
        print(f"  {name:48s} {value:8.1f}" if not name.endswith("]") else f"  {name:48s} {value:8d}")
    print("decision time vs facets (median, us): facets, free path, intervention")
    for n, (free, hit) in facet_scaling(max(reps // 4, 100)).items():
        print(f"  {n:6d} {free:8.1f} {hit:8.1f}")
    print("decision time in flight (8 reckless episodes of 10 s; count, median us, p95 us):")
    for label, (n, med, p95) in in_flight_times(4.0 if args.quick else 10.0).items():
        print(f"  {label:14s} {n:6d} {med:8.1f} {p95:8.1f}")
    plain, shielded = env_rate(1000 if args.quick else 5000)
    print(
        f"env steps/s (random operator, paper_boundary, medians of 5 alternating runs): unshielded {plain:.0f}, "
        f"shielded {shielded:.0f}, ratio {shielded / plain:.2f}"
    )


if __name__ == "__main__":
    main()
