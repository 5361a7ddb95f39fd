"""The fused physics-rate kernel equals the separate controller and clearance functions bit for bit."""

import numpy as np
import pytest

from aca_gym.envs.collision import RoomGeometry, signed_distance
from aca_gym.envs.room_env import ACARoomEnv
from aca_gym.envs.substep import disturbed_substep, nominal_substep, pack_vehicle
from aca_gym.envs.vehicle import controller_wrench, disturbed_wrench


def _random_states(rng, n, size):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    pos = rng.uniform(-0.5, np.asarray(size) + 0.5, (n, 3))
    return pos, q, rng.normal(0, 2, (n, 3)), rng.normal(0, 5, (n, 3)), rng.uniform(-1, 1, (n, 3))


@pytest.mark.parametrize("scenario", ["default", "cluttered", "paper_boundary"])
def test_nominal_and_disturbed_kernels_equal_the_separate_functions(scenario):
    env = ACARoomEnv(scenario)
    env.reset(seed=3)
    quad, geo = env.quadrotor, RoomGeometry(env.room)
    vehicle = pack_vehicle(quad.params, quad.mixer, quad.allocation)
    faults = np.array([1.1, 0.7, 0.95, 1.0, 0.5, 0.2, -0.3, 0.1])
    rng = np.random.default_rng(0)
    arrays = (geo.size, geo.centers, geo.halves, geo.cos_yaw, geo.sin_yaw)
    for p, q, v, w, u in zip(*_random_states(rng, 300, env.room.size), strict=True):
        u = u * env.command_limits
        d, force, torque = nominal_substep(*p, *q, *v, *w, *u, vehicle, geo.packed)
        assert d == signed_distance(*p, *arrays)
        assert (*force, *torque) == controller_wrench(*q, *v, *w, *u, quad.params, quad.mixer, quad.allocation)
        d, force, torque = disturbed_substep(*p, *q, *v, *w, *u, vehicle, geo.packed, faults)
        assert d == signed_distance(*p, *arrays)
        expected = disturbed_wrench(*q, *v, *w, *u, quad.params, quad.mixer, quad.allocation, faults)
        assert (*force, *torque) == expected
    env.close()


def test_packed_room_holds_the_geometry():
    env = ACARoomEnv("default")
    geo = RoomGeometry(env.room)
    assert geo.packed.shape == (1 + len(env.room.obstacles), 8)
    np.testing.assert_array_equal(geo.packed[0, :3], env.room.size)
    np.testing.assert_array_equal(geo.packed[1:, 6], geo.cos_yaw)
    env.close()
