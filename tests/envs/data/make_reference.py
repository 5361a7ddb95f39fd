"""Writes ``reference.npz``: episodes and cluttered rooms that later env code must reproduce bit for bit.

Run from the repository root: ``python tests/envs/data/make_reference.py``.  The file in git was written by
the env at commit f626fdb (before faults and scenario-drawn rooms); ``test_reference.py`` replays it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aca_gym.envs.room_env import ACARoomEnv

#: (name, scenario, vehicle, seed, steps): each episode flies random actions and resets on termination.
EPISODES = (
    ("default", "default", None, 5, 160),
    ("cluttered", "cluttered", None, 11, 160),
    ("crazyflie", "paper_boundary", "crazyflie", 2, 120),
)
#: Seeds whose cluttered rooms are recorded.
ROOM_SEEDS = range(30)


def record_episode(scenario: str, vehicle: str | None, seed: int, steps: int, **kwargs) -> dict[str, np.ndarray]:
    """Observations, states, rewards, clearances and ends of one seeded random-action run (``kwargs``: more
    constructor arguments)."""
    env = ACARoomEnv(scenario, vehicle=vehicle, **kwargs)
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    observations, states, scalars = [obs], [info["state"]], []
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        observations.append(obs)
        states.append(info["state"])
        scalars.append([reward, info["clearance"], float(terminated), float(info["collision"])])
        if terminated:
            obs, info = env.reset()
            observations.append(obs)
            states.append(info["state"])
    env.close()
    return {"obs": np.array(observations), "state": np.array(states), "scalars": np.array(scalars)}


def record_rooms() -> dict[str, np.ndarray]:
    """Each seed's cluttered obstacles (rows: seed, cx, cy, cz, hx, hy, hz, yaw), starts and goals."""
    env = ACARoomEnv("cluttered")
    rows, spawns = [], []
    for seed in ROOM_SEEDS:
        env.reset(seed=seed)
        for ob in env.room.obstacles:
            rows.append([seed, *ob.center, *ob.half_extents, ob.yaw])
        spawns.append([*env.state[:3], *env.goal])
    env.close()
    return {"rooms": np.array(rows), "spawns": np.array(spawns)}


def main() -> None:
    arrays: dict[str, np.ndarray] = {}
    for name, scenario, vehicle, seed, steps in EPISODES:
        for key, value in record_episode(scenario, vehicle, seed, steps).items():
            arrays[f"{name}_{key}"] = value
    arrays.update(record_rooms())
    np.savez_compressed(Path(__file__).with_name("reference.npz"), **arrays)


if __name__ == "__main__":
    main()
