"""Physics of the quadrotor and its onboard controller (docs/api.md section 1, docs/env.md)."""

import math

import numpy as np
import pybullet as p
import pytest
from envtest_helpers import fly

from aca_gym.envs.room_env import ACARoomEnv
from aca_gym.envs.vehicle import Quadrotor, controller_thrusts, controller_wrench, rotor_layout
from aca_gym.vehicle import GRAVITY, VehicleConfig

CENTRE = [3.0, 2.5, 1.5]


@pytest.mark.parametrize("vehicle", ["ardrone2", "crazyflie"])
def test_hover_holds_position_within_5cm_for_5s(vehicle):
    env = ACARoomEnv("paper_boundary", vehicle=vehicle)
    for seed in range(3):
        env.reset(seed=seed)
        start = env.state[:3]
        states = fly(env, [0.0, 0.0, 0.0], 250)  # 5 s at 50 Hz
        drift = np.linalg.norm(states[:, :3] - start, axis=1).max()
        assert drift < 0.05, f"{vehicle} seed {seed} drifted {drift:.3f} m"
    # A vertical push of 0.1 m/s is absorbed by the vertical velocity loop (about 0.1 / k_p1 m of travel).
    env.reset(seed=0, options={"position": CENTRE, "velocity": [0.0, 0.0, 0.1]})
    states = fly(env, [0.0, 0.0, 0.0], 250)
    assert np.abs(states[:, 2] - CENTRE[2]).max() < 0.05
    assert abs(states[-1, 5]) < 1e-3
    env.close()


@pytest.mark.parametrize("vehicle", ["ardrone2", "crazyflie"])
def test_commanded_tilt_is_reached_and_held(vehicle):
    env = ACARoomEnv(room={"size": [60.0, 60.0, 4.0]}, vehicle=vehicle)
    tilt = env.command_limits[2]
    env.reset(seed=0, options={"position": [5.0, 30.0, 2.0]})
    states = fly(env, [0.0, 0.0, 0.75], 100)  # pitch 0.75 * tilt_max for 2 s
    pitch = states[:, 7]
    settled = pitch[25:]  # after 0.5 s
    np.testing.assert_allclose(settled, 0.75 * tilt, atol=0.01 * tilt + 2e-3)
    # Roll and yaw stay level while pitching.
    assert np.abs(states[:, 6]).max() < 1e-3 and np.abs(states[:, 8]).max() < 1e-3
    env.close()


def test_commanded_vertical_speed_is_reached(boundary_env):
    env = boundary_env
    for command in (1.0, -0.5):
        env.reset(seed=0, options={"position": [3.0, 2.5, 1.5 - command]})
        states = fly(env, [command, 0.0, 0.0], 100)  # 2 s = 6 time constants of the 3 1/s loop
        vz = states[:, 5]
        np.testing.assert_allclose(vz[-10:], command * env.command_limits[0], atol=0.02)
        assert np.abs(states[:, 3:5]).max() < 1e-6  # no horizontal motion


def test_sign_conventions_pitch_toward_plus_x_roll_toward_minus_y(boundary_env):
    env = boundary_env
    env.reset(seed=0, options={"position": CENTRE})
    pitched = fly(env, [0.0, 0.0, 0.5], 20)[-1]
    assert pitched[3] > 0.3 and abs(pitched[4]) < 1e-6  # +x velocity
    assert pitched[7] > 0.0  # rotation about +y
    env.reset(seed=0, options={"position": CENTRE})
    rolled = fly(env, [0.0, 0.5, 0.0], 20)[-1]
    assert rolled[4] < -0.3 and abs(rolled[3]) < 1e-6  # -y velocity
    assert rolled[6] > 0.0  # rotation about +x
    env.reset(seed=0, options={"position": CENTRE})
    climbed = fly(env, [0.5, 0.0, 0.0], 20)[-1]
    assert climbed[5] > 0.3


def test_top_speed_at_full_tilt_matches_drag():
    env = ACARoomEnv(room={"size": [60.0, 10.0, 4.0]})
    cfg = env.vehicle
    env.reset(seed=0, options={"position": [3.0, 5.0, 2.0]})
    states = fly(env, [0.0, 0.0, 1.0], 300)  # 6 s: many drag time constants (1 / 0.8 s)
    expected = GRAVITY * math.tan(cfg.tilt_max) / cfg.drag_coefficient
    assert 5.0 < expected < 5.5
    assert states[-1, 3] == pytest.approx(expected, rel=0.02)
    assert abs(states[-1, 2] - 2.0) < 0.05  # altitude held while tilted
    env.close()


def test_rotor_thrusts_respect_per_rotor_limits():
    cfg = VehicleConfig.load("ardrone2")
    client = p.connect(p.DIRECT)
    quad = Quadrotor(cfg, client)
    rng = np.random.default_rng(0)
    saturated = 0
    for _ in range(500):
        axis = rng.normal(size=3)
        angle = rng.uniform(0.0, 1.0)
        q = np.append(np.sin(angle / 2) * axis / np.linalg.norm(axis), np.cos(angle / 2))
        f = np.array(
            quad.thrusts(
                tuple(q),
                tuple(rng.normal(size=3)),
                tuple(rng.normal(scale=5, size=3)),
                tuple(rng.uniform(-1, 1, 3) * [cfg.vz_max, cfg.tilt_max, cfg.tilt_max]),
            )
        )
        assert np.all(f >= cfg.min_rotor_thrust - 1e-12) and np.all(f <= cfg.max_rotor_thrust + 1e-12)
        saturated += int(np.any(np.isclose(f, cfg.max_rotor_thrust)) or np.any(np.isclose(f, cfg.min_rotor_thrust)))
    assert saturated > 0  # the random states do drive some rotors into their limits
    p.disconnect(client)


def test_level_hover_thrust_splits_equally():
    cfg = VehicleConfig.load("ardrone2")
    client = p.connect(p.DIRECT)
    quad = Quadrotor(cfg, client)
    f = quad.thrusts((0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    np.testing.assert_allclose(f, cfg.mass * GRAVITY / 4.0, rtol=1e-12)
    p.disconnect(client)


def test_resultant_wrench_equals_thrusts_applied_at_rotor_positions():
    """One force + one torque per substep moves the body exactly as four rotor forces + drag do."""
    cfg = VehicleConfig.load("ardrone2")
    client = p.connect(p.DIRECT)
    p.setGravity(0, 0, -GRAVITY, physicsClientId=client)
    p.setPhysicsEngineParameter(fixedTimeStep=1.0 / cfg.physics_hz, physicsClientId=client)
    quad = Quadrotor(cfg, client)
    body = quad.body_id
    q0 = tuple(p.getQuaternionFromEuler([0.2, -0.15, 0.05]))
    v0, w0, command = (0.5, -0.3, 0.2), (0.4, -0.7, 0.3), (0.3, -0.2, 0.35)
    _, yaw_signs = rotor_layout(cfg)

    def start():
        p.resetBasePositionAndOrientation(body, CENTRE, q0, physicsClientId=client)
        p.resetBaseVelocity(body, v0, w0, physicsClientId=client)

    start()
    f = quad.thrusts(q0, v0, w0, command)
    R = np.array(p.getMatrixFromQuaternion(q0)).reshape(3, 3)
    for fi, pos in zip(f, quad.rotor_positions, strict=True):
        p.applyExternalForce(body, -1, [0, 0, fi], pos.tolist(), p.LINK_FRAME, physicsClientId=client)
    yaw_torque = R @ [0, 0, cfg.yaw_torque_coefficient * float(np.dot(yaw_signs, f))]
    p.applyExternalTorque(body, -1, yaw_torque.tolist(), p.WORLD_FRAME, physicsClientId=client)
    drag = -cfg.drag_coefficient * cfg.mass * np.array(v0)
    p.applyExternalForce(body, -1, drag.tolist(), CENTRE, p.WORLD_FRAME, physicsClientId=client)
    p.stepSimulation(physicsClientId=client)
    per_rotor = p.getBaseVelocity(body, physicsClientId=client)

    start()
    wrench = controller_wrench(*q0, *v0, *w0, *command, quad.params, quad.mixer, quad.allocation)
    p.applyExternalForce(body, -1, wrench[:3], CENTRE, p.WORLD_FRAME, physicsClientId=client)
    p.applyExternalTorque(body, -1, wrench[3:], p.WORLD_FRAME, physicsClientId=client)
    p.stepSimulation(physicsClientId=client)
    resultant = p.getBaseVelocity(body, physicsClientId=client)
    np.testing.assert_allclose(np.ravel(resultant), np.ravel(per_rotor), atol=1e-9)
    assert np.linalg.norm(np.subtract(resultant[1], w0)) > 1e-3  # the torques did act
    p.disconnect(client)


def test_controller_thrust_function_matches_wrench_collective():
    cfg = VehicleConfig.load("crazyflie")
    client = p.connect(p.DIRECT)
    quad = Quadrotor(cfg, client)
    q = tuple(p.getQuaternionFromEuler([0.1, 0.05, 0.0]))
    f = controller_thrusts(*q, 0.0, 0.0, 0.0, 0.0, 0.2, 0.1, -0.1, quad.params, quad.mixer)
    w = controller_wrench(*q, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2, 0.1, -0.1, quad.params, quad.mixer, quad.allocation)
    R = np.array(p.getMatrixFromQuaternion(q)).reshape(3, 3)
    np.testing.assert_allclose(np.array(w[:3]), R[:, 2] * sum(f), rtol=1e-12)
    p.disconnect(client)
