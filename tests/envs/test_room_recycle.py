"""Rooms redrawn with new box sizes on every reset: the client is reset once its shapes pass a budget.

PyBullet frees no shape of a removed body, so a stress scenario (new box sizes each reset) would grow
memory without bound; :class:`~aca_gym.envs.room_builder.RoomBuilder` reports ``over_budget`` and the env
resets its client and rebuilds the vehicle.  These tests lower the budget so that it happens every reset.
"""

import numpy as np
import pybullet as p
import pytest

from aca_gym.envs import room_builder
from aca_gym.envs.room_env import ACARoomEnv


def _episodes(env: ACARoomEnv, seeds, steps: int = 60):
    """States (and collision flags) of seeded episodes under seeded random full-stick commands."""
    out = []
    for seed in seeds:
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        states = []
        for _ in range(steps):
            action = rng.choice([-1.0, 1.0], size=3).astype(np.float32)
            _, _, terminated, _, info = env.step(action)
            states.append(np.append(info["true_state"], info["clearance"]))
            if terminated:
                break
        out.append(np.array(states))
    return out


@pytest.mark.parametrize("scenario", ["stress_slabs", "stress_tables"])
def test_episodes_after_a_client_reset_equal_those_of_an_env_that_never_reset(monkeypatch, scenario):
    seeds = range(6)
    plain = ACARoomEnv(scenario=scenario)
    reference = _episodes(plain, seeds)
    assert not plain._builder.over_budget
    plain.close()
    monkeypatch.setattr(room_builder, "MAX_CACHED_SHAPES", 0)
    recycled = ACARoomEnv(scenario=scenario)
    first_vehicle = recycled.quadrotor
    replayed = _episodes(recycled, seeds)
    assert recycled.quadrotor is not first_vehicle  # the client was reset and the vehicle rebuilt
    for a, b in zip(reference, replayed, strict=True):
        assert np.array_equal(a, b)
    recycled.close()


def test_the_shape_cache_and_the_body_count_stay_bounded_over_many_redrawn_rooms(monkeypatch):
    monkeypatch.setattr(room_builder, "MAX_CACHED_SHAPES", 16)
    env = ACARoomEnv(scenario="stress_tables")
    largest = 0
    for seed in range(40):
        env.reset(seed=seed)
        shapes = len(env._builder._box_shapes)
        largest = max(largest, shapes)
        others = p.getNumBodies(physicsClientId=env._client) - len(env.room.obstacles)
        assert others == 7  # six shell boxes and the vehicle, after every reset
    # At most the budget plus one room's new sizes (the shell's 6 and the obstacles of one draw).
    assert largest <= 16 + 6 + max(len(env.room.obstacles), 40)
    env.close()


def test_a_depth_camera_client_is_reset_too(monkeypatch):
    monkeypatch.setattr(room_builder, "MAX_CACHED_SHAPES", 0)
    env = ACARoomEnv(scenario="stress_slabs", sensor="depth")
    first = []
    for seed in range(3):
        _, info = env.reset(seed=seed)
        first.append(np.array(info["sensor"]["ranges"]))
    env.close()
    monkeypatch.setattr(room_builder, "MAX_CACHED_SHAPES", 10_000)
    env = ACARoomEnv(scenario="stress_slabs", sensor="depth")
    for seed in range(3):
        _, info = env.reset(seed=seed)
        assert np.array_equal(np.array(info["sensor"]["ranges"]), first[seed], equal_nan=True)
    env.close()
