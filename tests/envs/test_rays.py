"""Range rays: the exact caster against the room's geometry, against PyBullet's rays, and the switch."""

import pickle

import numpy as np
import pytest

from aca_gym.envs.collision import RoomGeometry
from aca_gym.envs.room_env import ACARoomEnv
from aca_gym.envs.sensors import exact_ranges

ROOMS = ["default", "cluttered", "paper_edge", "stress_slits", "stress_tables"]


def _free_points(env, rng, n):
    geometry = RoomGeometry(env.room)
    points = rng.uniform(0.02, np.array(env.room.size) - 0.02, (4 * n, 3))
    return [q for q in points if geometry.signed_distance(*q) > 0.0][:n], geometry


@pytest.mark.parametrize("scenario", ROOMS)
def test_exact_reading_is_the_first_surface_along_the_ray(scenario):
    env = ACARoomEnv(scenario)
    rng = np.random.default_rng(7)
    out = np.empty(len(env.ray_directions))
    for seed in range(3):
        env.reset(seed=seed)
        points, geometry = _free_points(env, rng, 40)
        for q in points:
            exact_ranges(*q, env.ray_directions, env.ray_range, geometry.packed, out)
            for t, d in zip(out, env.ray_directions, strict=True):
                assert 0.0 < t <= env.ray_range
                if t < env.ray_range:  # the end point lies on a surface ...
                    assert abs(geometry.signed_distance(*(q + t * d))) <= 1e-9
                # ... and every point before it is free
                for s in np.linspace(0.0, t, 41)[:-1]:
                    assert geometry.signed_distance(*(q + s * d)) > -1e-12
    env.close()


@pytest.mark.parametrize("scenario", ROOMS)
def test_exact_and_pybullet_rays_agree_but_for_bullets_tolerance(scenario):
    """On faces the readings agree to 1e-9 m; Bullet's ray test ends within 1 mm of a surface, so its
    readings differ (rarely) by up to 1 mm, or by more where its ray grazes a box edge within that."""
    env = ACARoomEnv(scenario, ray_caster="pybullet")
    rng = np.random.default_rng(8)
    n = len(env.ray_directions)
    bullet, exact = np.empty(n), np.empty(n)
    agree = total = 0
    for seed in range(3):
        env.reset(seed=seed)
        points, geometry = _free_points(env, rng, 60)
        for q in points:
            env._sensor.read(tuple(q), bullet)
            exact_ranges(*q, env.ray_directions, env.ray_range, geometry.packed, exact)
            close = np.abs(bullet - exact) <= 1e-9
            agree += int(close.sum())
            total += n
            for t, d in zip(bullet[~close], env.ray_directions[~close], strict=True):
                if t < env.ray_range:
                    assert abs(geometry.signed_distance(*(q + t * d))) <= 1e-3
    assert agree >= 0.99 * total
    env.close()


def test_a_centre_inside_an_obstacle_or_outside_the_room_reads_zero():
    env = ACARoomEnv("default")
    env.reset(seed=0)
    geometry = RoomGeometry(env.room)
    out = np.empty(len(env.ray_directions))
    for q in ([*env.room.obstacles[0].center], [-0.1, 2.0, 1.0], [3.0, 2.0, 3.2]):
        out[:] = 1.0
        exact_ranges(*q, env.ray_directions, env.ray_range, geometry.packed, out)
        np.testing.assert_array_equal(out, 0.0)
    env.close()


def test_empty_room_axis_rays_read_the_wall_distances():
    env = ACARoomEnv("paper_boundary")
    env.reset(seed=0, options={"position": [1.0, 2.0, 1.25]})
    obs = env.step(np.zeros(3, np.float32))[0]
    position = env.state[:3]
    lx, ly, lz = env.room.size
    walls = {(-1, 0, 0): position[0], (1, 0, 0): lx - position[0], (0, -1, 0): position[1]}
    walls.update({(0, 1, 0): ly - position[1], (0, 0, -1): position[2], (0, 0, 1): lz - position[2]})
    for direction, distance in walls.items():
        k = int(np.flatnonzero(np.all(env.ray_directions == direction, axis=1))[0])
        assert obs[15 + k] == np.float32(min(distance, env.ray_range))
    env.close()


def test_the_caster_is_selectable_and_changes_nothing_but_rays():
    envs = [ACARoomEnv("cluttered", ray_caster=c) for c in ("exact", "pybullet")]
    rng = np.random.default_rng(2)
    starts = [env.reset(seed=4) for env in envs]
    np.testing.assert_array_equal(starts[0][1]["state"], starts[1][1]["state"])
    for _ in range(100):
        action = rng.uniform(-1, 1, 3).astype(np.float32)
        (o1, r1, t1, _, i1), (o2, r2, t2, _, i2) = (env.step(action) for env in envs)
        np.testing.assert_array_equal(o1[:15], o2[:15])
        np.testing.assert_allclose(o1[15:], o2[15:], atol=1e-3)  # no graze in this flight
        assert (r1, t1, i1["clearance"]) == (r2, t2, i2["clearance"])
        if t1:
            break
    copy = pickle.loads(pickle.dumps(envs[1]))
    assert copy.ray_caster == "pybullet"
    for env in (*envs, copy):
        env.close()


@pytest.mark.parametrize("bad", ["bullet", "", None, 1])
def test_unknown_caster_is_rejected(bad):
    with pytest.raises(ValueError, match="ray_caster"):
        ACARoomEnv("default", ray_caster=bad)


def test_compiled_observation_equals_the_float64_buffer_rounded_once():
    env = ACARoomEnv("cluttered")
    env.reset(seed=5)
    rng = np.random.default_rng(5)
    for _ in range(50):
        obs = env.step(rng.uniform(-1, 1, 3).astype(np.float32))[0]
        buf = np.empty(15 + len(env.ray_directions))
        buf[:12] = env.state
        buf[12:15] = env.goal - env.state[:3]
        env._sensor.read(tuple(env.state[:3]), buf[15:])
        np.testing.assert_array_equal(obs, buf.astype(np.float32))
        assert obs.dtype == np.float32 and obs.flags.owndata
    env.close()
