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


def _facets(n_boxes: int, rng: np.random.Generator) -> np.ndarray:
    """A 40 x 40 x 6 m room with ``n_boxes`` small boxes kept out of the 6 x 5 m test corridor."""
    size = np.array([40.0, 40.0, 6.0])
    parts = [room_facets(size, RADIUS)]
    placed = 0
    while placed < n_boxes:
        c = rng.uniform([1, 1, 0.5], size - [1, 1, 0.5])
        if 8.0 < c[0] < 14.0 and 8.0 < c[1] < 13.0:
            continue
        parts.append(box_facets(c, rng.uniform(0.1, 0.4, 3), float(rng.uniform(-1, 1)), RADIUS))
        placed += 1
    return np.concatenate(parts)


def _filter(facets: np.ndarray) -> ACAFilter:
    f = ACAFilter(load_model_config("ardrone2"), ShieldConfig(), LIMITS, RADIUS)
    f.set_facets(facets)
    return f


def decision_times(reps: int) -> dict[str, float]:
    """Median decision times (us) in the 6 x 5 x 3 m room: free, head-on wall, corner."""
    f = _filter(room_facets(np.array([6.0, 5.0, 3.0]), RADIUS))
    cases = {
        "no predicted collision": (_state([3, 2.5, 1.5], [0.5, 0.2, 0]), np.array([0.0, 0.1, 0.1])),
        "intervention: head-on wall at 3 m/s": (_state([4.0, 2.5, 1.5], [3.0, 0, 0]), np.array([0.0, 0.0, 0.4])),
        "intervention: pressing into a wall at rest": (_state([5.6, 2.5, 1.5], [0.0, 0, 0]), np.array([0.0, 0.0, 0.4])),
        "intervention: floor-wall-wall corner": (_state([5.0, 4.0, 0.8], [1.5, 1.2, -0.5]), np.array([-1.0, -0.4, 0.4])),
    }
    out = {}
    for name, (x, u) in cases.items():
        d = f.decide(x, u)
        assert d.intervened == name.startswith("intervention"), name
        out[name] = _median_us(lambda: f.decide(x, u), reps)
        out[name + " [constraints]"] = d.constraints
    return out


def facet_scaling(reps: int) -> dict[int, tuple[float, float]]:
    """Median decision time (us) vs facet count: (free path, intervention at the corridor's wall)."""
    rng = np.random.default_rng(0)
    out = {}
    for n_facets in (12, 100, 1000, 10000):
        n_boxes = max(0, (n_facets - 12) // 12)
        facets = _facets(n_boxes, rng) if n_boxes else room_facets(np.array([40.0, 40.0, 6.0]), RADIUS)
        # Add a wall slab in the corridor at x = 13 m to intervene against.
        wall = box_facets(np.array([13.5, 10.5, 3.0]), np.array([0.3, 2.0, 3.0]), 0.0, RADIUS)
        f = _filter(np.concatenate([facets, wall]))
        free = (_state([9.0, 10.5, 3.0], [0.5, 0, 0]), np.array([0.0, 0.0, 0.0]))
        hit = (_state([11.0, 10.5, 3.0], [2.5, 0, 0]), np.array([0.0, 0.0, 0.4]))
        assert not f.decide(*free).intervened and f.decide(*hit).intervened
        out[len(f.facets)] = (_median_us(lambda: f.decide(*free), reps), _median_us(lambda: f.decide(*hit), reps))
    return out


def env_rate(steps: int) -> tuple[float, float]:
    """Steps/s of ACARoom-v0 (paper_boundary) under a random operator, unshielded and shielded."""
    rates = []
    for shielded in (False, True):
        env = gymnasium.make("ACARoom-v0", scenario="paper_boundary", max_episode_steps=10**6)
        if shielded:
            env = ACAShield(env)
        rng = np.random.default_rng(0)
        actions = rng.uniform(-1, 1, (steps, 3)).astype(np.float32)
        env.reset(seed=0)
        for a in actions[:50]:  # warm-up
            env.step(a)
        env.reset(seed=1)
        t0 = time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        rates.append(steps / (time.perf_counter() - t0))
        env.close()
    return rates[0], rates[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    reps = 300 if args.quick else 2000
    _filter(room_facets(np.array([6.0, 5.0, 3.0]), RADIUS)).decide(_state([5.6, 2.5, 1.5], [1, 0, 0]),
                                                                 np.array([0.0, 0.0, 0.4]))  # JIT warm-up
    print("decision time (median, us):")
    for name, value in decision_times(reps).items():
        print(f"  {name:48s} {value:8.1f}" if not name.endswith("]") else f"  {name:48s} {value:8d}")
    print("decision time vs facets (median, us): facets, free path, intervention")
    for n, (free, hit) in facet_scaling(max(reps // 4, 100)).items():
        print(f"  {n:6d} {free:8.1f} {hit:8.1f}")
    plain, shielded = env_rate(1000 if args.quick else 5000)
    print(f"env steps/s (random operator, paper_boundary): unshielded {plain:.0f}, shielded {shielded:.0f}, "
          f"ratio {shielded / plain:.2f}")


if __name__ == "__main__":
    main()
