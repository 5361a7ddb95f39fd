"""Exact clearance and collision detection, cross-checked against the reference geometry and PyBullet."""

import numpy as np
import pybullet as p
import pytest

from aca_gym.envs.collision import RoomGeometry
from aca_gym.envs.room_env import ACARoomEnv
from aca_gym.geometry import facet_normals
from aca_gym.room import RoomConfig

YAWED_ROOM = {
    "size": [6.0, 5.0, 3.0],
    "obstacles": [
        {"center": [3.0, 2.5, 1.0], "half_extents": [0.5, 0.3, 1.0], "yaw": 0.6},
        {"center": [1.5, 1.0, 2.5], "half_extents": [0.4, 0.4, 0.5], "yaw": -1.2},
    ],
}


def test_fast_signed_distance_equals_reference_on_random_points():
    room = RoomConfig.from_dict(YAWED_ROOM)
    geometry = RoomGeometry(room)
    rng = np.random.default_rng(0)
    # Points inside the room, inside obstacles and outside the room.
    points = np.concatenate(
        [rng.uniform([-1, -1, -1], [7, 6, 4], (2000, 3)), rng.normal([3.0, 2.5, 1.0], 0.4, (500, 3))]
    )
    fast = np.array([geometry.signed_distance(*q) for q in points])
    reference = np.array([room.signed_distance(q) for q in points])
    np.testing.assert_allclose(fast, reference, atol=1e-12)
    assert (fast < 0).sum() > 100 and (fast > 0).sum() > 100


def _pybullet_clearance(env: ACARoomEnv) -> float:
    """Least signed distance (m) between the vehicle's sphere and any room body, by PyBullet."""
    best = np.inf
    for body in env._builder.body_ids():
        for c in p.getClosestPoints(env.quadrotor.body_id, body, distance=10.0, physicsClientId=env._client):
            best = min(best, c[8])
    return best


@pytest.mark.parametrize("scenario", ["default", "cluttered"])
def test_clearance_matches_pybullet_closest_points(scenario):
    env = ACARoomEnv(scenario, room=YAWED_ROOM if scenario == "default" else None)
    rng = np.random.default_rng(1)
    checked = 0
    for seed in range(20):
        _, info = env.reset(seed=seed)
        for _ in range(10):
            _, _, terminated, _, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
            exact = env.room.clearance(info["state"][:3], env.robot_radius)
            # PyBullet's GJK distances are accurate to a few 1e-4 m (measured: at most 3.1e-4 m here).
            assert _pybullet_clearance(env) == pytest.approx(exact, abs=5e-4)
            checked += 1
            if terminated:
                break
    assert checked > 100
    env.close()


def test_clearance_matches_pybullet_near_contact():
    """Positions 0-5 mm from each obstacle face and the walls: both agree to 1e-4 m."""
    env = ACARoomEnv("default", room=YAWED_ROOM)
    room, r = env.room, env.robot_radius
    normals = facet_normals(room.facets(0.0))
    centroids = room.facets(0.0).mean(axis=1)
    rng = np.random.default_rng(2)
    checked = 0
    for c, n in zip(centroids, normals, strict=True):
        gap = rng.uniform(0.0005, 0.005)
        point = c + (r + gap) * n
        if room.clearance(point, r) <= 0.0 or abs(room.clearance(point, r) - gap) > 1e-9:
            continue  # too close to another surface for this facet to be the nearest
        env.reset(seed=0, options={"position": point})
        assert _pybullet_clearance(env) == pytest.approx(gap, abs=1e-4)
        checked += 1
    assert checked >= 20
    env.close()


def test_collision_flagged_with_pybullet_contact_when_flying_into_a_wall(boundary_env):
    env = boundary_env
    env.reset(seed=0, options={"position": [4.5, 2.5, 1.5]})
    for _ in range(200):
        _, reward, terminated, _, info = env.step(np.array([0.0, 0.0, 1.0], np.float32))
        if info["collision"]:
            break
    else:
        pytest.fail("never reached the wall")
    assert terminated and info["cost"] == 1.0 and info["clearance"] <= 0.0
    assert reward < -env.scenario.collision_penalty / 2
    contacts = p.getContactPoints(env.quadrotor.body_id, physicsClientId=env._client)
    closest = _pybullet_clearance(env)
    assert len(contacts) > 0 or closest <= 1e-4
    # One step earlier the sphere was clear of the wall x = 6 by the exact geometry.
    assert info["state"][0] + env.robot_radius >= 6.0 - 1e-4


def test_clearance_is_checked_after_every_substep(default_env):
    """info['clearance'] is the minimum over the positions after each of the 5 substeps."""
    env = default_env
    calls = []
    real = env._substep

    def recording(px, py, pz, *rest):
        calls.append((px, py, pz))
        return real(px, py, pz, *rest)

    env.reset(seed=3)
    env._substep = recording  # the kernel that returns the clearance of each state (and the next wrench)
    rng = np.random.default_rng(3)
    for _ in range(30):
        calls.clear()
        start = tuple(env._true_state[:3])
        _, _, terminated, _, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        # One call at the cycle's start state (its wrench drives the first substep), one after each substep.
        assert len(calls) == 1 + env.vehicle.substeps == 6
        assert calls[0] == start
        after = calls[1:]
        np.testing.assert_array_equal(after[-1], info["state"][:3])
        reference = min(env.room.clearance(np.array(c), env.robot_radius) for c in after)
        assert info["clearance"] == pytest.approx(reference, abs=1e-12)
        if terminated:
            break


def test_graze_between_control_steps_is_a_collision():
    """A fast pass over the floor that dips into it only between two control steps still counts."""
    env = ACARoomEnv("paper_boundary", terminate_on_collision=False)
    r = env.robot_radius
    hits = 0
    for dz in np.linspace(0.005, 0.05, 10):
        env.reset(seed=0, options={"position": [3.0, 2.5, r + dz], "velocity": [0.0, 0.0, -1.0]})
        _, _, _, _, info = env.step(np.array([1.0, 0.0, 0.0], np.float32))
        end_clearance = env.room.clearance(info["state"][:3], r)
        if info["collision"]:
            hits += 1
            assert info["clearance"] <= min(0.0, end_clearance)
    assert hits > 0
    env.close()


def test_obstacle_facets_normals_point_into_free_space(default_env):
    env = default_env
    env.reset(seed=0)
    for inflate in (0.0, env.robot_radius):
        facets = env.obstacle_facets(inflate)
        assert facets.shape == (12 * (1 + len(env.room.obstacles)), 3, 3)
        assert not facets.flags.writeable
        normals = facet_normals(facets)
        centroids = facets.mean(axis=1)
        size = np.array(env.room.size)
        for c, n in zip(centroids, normals, strict=True):
            outside = c + 1e-3 * n
            inside = c - 1e-3 * n
            if np.all(outside > 0) and np.all(outside < size):
                # The step along the normal leaves the solid (the sign of the grown geometry).
                assert env.room.signed_distance(outside) > env.room.signed_distance(inside) - 1e-12
    np.testing.assert_allclose(env.obstacle_facets(0.0), env.room.facets(0.0))
    with pytest.raises(ValueError, match="inflate"):
        env.obstacle_facets(-0.1)


def test_every_pybullet_contact_is_flagged_over_10_seeded_cluttered_episodes():
    """10 episodes x 150 steps of random flight that keeps going after contacts (terminate off): each
    step that ends with PyBullet reporting a penetrating contact is flagged as a collision, and each step
    flagged as a collision has an exact clearance <= 0."""
    env = ACARoomEnv("cluttered", terminate_on_collision=False)
    rng = np.random.default_rng(5)
    contacts_seen = 0
    for seed in range(10):
        env.reset(seed=seed)
        action = rng.uniform(-1, 1, 3).astype(np.float32)
        for t in range(150):
            if t % 25 == 0:
                action = rng.uniform(-1, 1, 3).astype(np.float32)
            _, _, _, _, info = env.step(action)
            touching = [c for c in p.getContactPoints(env.quadrotor.body_id, physicsClientId=env._client) if c[8] < 0.0]
            if touching:
                contacts_seen += 1
                assert info["collision"] and info["cost"] == 1.0
            if info["collision"]:
                assert info["clearance"] <= 0.0
    assert contacts_seen > 20  # the battery did press into surfaces
    env.close()
