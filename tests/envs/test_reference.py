"""The env reproduces episodes and cluttered rooms recorded earlier (tests/envs/data/reference.npz) bit for bit."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from aca_gym.envs.collision import RoomGeometry
from aca_gym.envs.room_env import ACARoomEnv

_DATA = Path(__file__).with_name("data")
# make_reference.py lives next to the data; it is imported by path (tests/envs is not a package).
_spec = importlib.util.spec_from_file_location("make_reference", _DATA / "make_reference.py")
make_reference = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_reference)


@pytest.fixture(scope="module")
def reference():
    with np.load(_DATA / "reference.npz") as data:
        return dict(data)


#: The episodes were recorded with PyBullet's rays; with them the env reproduces every number.
_RECORDED_RAYS = {"ray_caster": "pybullet"}
#: Bullet's ray test ends within this distance (m) of a box surface (docs/env.md, "Rays").
_BULLET_RAY_TOLERANCE = 1e-3


@pytest.mark.parametrize(
    "extra",
    [{}, {"disturbances": {}}, {"disturbances": {"wind": [0, 0, 0], "gust": 0.0}}],
    ids=["no-argument", "empty-disturbances", "disturbances-all-zero"],
)
@pytest.mark.parametrize("name, scenario, vehicle, seed, steps", make_reference.EPISODES)
def test_recorded_episode_is_reproduced_bit_for_bit(reference, name, scenario, vehicle, seed, steps, extra):
    got = make_reference.record_episode(scenario, vehicle, seed, steps, **extra, **_RECORDED_RAYS)
    for key, value in got.items():
        np.testing.assert_array_equal(value, reference[f"{name}_{key}"], err_msg=f"{name}: {key}")


@pytest.mark.parametrize("name, scenario, vehicle, seed, steps", make_reference.EPISODES)
def test_exact_rays_change_only_the_readings_bullet_gets_wrong(reference, name, scenario, vehicle, seed, steps):
    """With the default exact rays, states, rewards, clearances, ends and observation entries 0:15 are the
    recorded ones bit for bit; a ray reading differs only where PyBullet's recorded hit point lies off the
    exact geometry (within Bullet's tolerance, a graze past a box edge) and the exact one lies on it."""
    got = make_reference.record_episode(scenario, vehicle, seed, steps)
    for key in ("state", "scalars"):
        np.testing.assert_array_equal(got[key], reference[f"{name}_{key}"], err_msg=f"{name}: {key}")
    obs, recorded = got["obs"], reference[f"{name}_obs"]
    np.testing.assert_array_equal(obs[:, :15], recorded[:, :15])
    env = ACARoomEnv(scenario, vehicle=vehicle)
    env.reset(seed=seed)
    geometry = RoomGeometry(env.room)  # a fixed room (the redrawn cluttered room is checked on its first one)
    rows, rays = np.nonzero(obs[:, 15:] != recorded[:, 15:])
    assert len(rows) <= 0.01 * obs[:, 15:].size
    for i, k in zip(rows, rays, strict=True):
        position, direction = got["state"][i, :3], env.ray_directions[k]
        if scenario == "cluttered" and i > _first_reset_index(got["scalars"]):
            continue
        bullet = geometry.signed_distance(*(position + float(recorded[i, 15 + k]) * direction))
        exact = geometry.signed_distance(*(position + float(obs[i, 15 + k]) * direction))
        assert 0.0 < abs(bullet) <= _BULLET_RAY_TOLERANCE, (i, k, bullet)
        assert abs(exact) <= 1e-6 or obs[i, 15 + k] == np.float32(env.ray_range), (i, k, exact)
    env.close()


def _first_reset_index(scalars: np.ndarray) -> int:
    """Index of the last observation of the first episode (observations count the reset ones)."""
    ends = np.flatnonzero(scalars[:, 2])
    return len(scalars) if len(ends) == 0 else int(ends[0]) + 1


def test_cluttered_rooms_starts_and_goals_are_the_recorded_ones(reference):
    got = make_reference.record_rooms()
    np.testing.assert_array_equal(got["rooms"], reference["rooms"])
    np.testing.assert_array_equal(got["spawns"], reference["spawns"])
