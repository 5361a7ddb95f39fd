"""The quadrotor: a PyBullet rigid body (collision sphere of radius r) and its onboard controller.

The body is built here from :class:`aca_gym.vehicle.VehicleConfig` (no URDF): mass, principal inertia,
a collision sphere of radius ``r`` (frictionless and without restitution, so that a vehicle that keeps
flying after a contact, ``terminate_on_collision=False``, slides along the surface instead of being spun
up by it), and a visual hull with four rotor discs.  Every physics substep the
onboard controller (docs/env.md, "The vehicle") turns the physical command ``u = (u1 vz m/s, u2 roll rad, u3
pitch rad)`` into four rotor thrusts:

1. vertical velocity loop: ``a_z = g + vz_gain (u1 - v_z) + k_drag v_z``; collective ``T = m a_z /
   cos(tilt)`` (the cosine is floored at 0.5).  The ``k_drag v_z`` term cancels the vehicle's own vertical
   drag, so that a commanded vertical speed is reached (like the AR.Drone's onboard velocity loop);
   without it the steady climb rate would be ``vz_gain / (vz_gain + k_drag)`` of the command;
2. attitude PD on the rotation vector ``r`` and body rates ``w``: ``alpha = (k_p2 (u2 - r_x) - k_d w_x,
   k_p2 (u3 - r_y) - k_d w_y, -yaw_gain r_z - k_p3 w_z)``, body torque ``I alpha``;
3. motor mixing of ``(T, torque)`` for the X layout, each rotor thrust clipped to its limits.

The clipped thrusts act at the rotor positions (body x-y plane, at 45 deg): their resultant is the force
``sum(f_i) e_z`` through the centre plus the torque ``sum(p_i x f_i e_z)``, and each rotor adds a drag
torque ``+-yaw_torque_coefficient f_i`` about body z.  Linear aerodynamic drag ``-k_drag m v`` acts at the
centre.  Because a rigid body responds to a set of forces only through their resultant force and moment,
the env applies that resultant with one ``applyExternalForce`` and one ``applyExternalTorque`` call per
substep (the tests check it against four forces applied at the rotor positions).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from aca_gym.constants import GRAVITY
from aca_gym.vehicle import VehicleConfig

from ._pybullet import pybullet as p
from .room_builder import ROOM_GROUP, VEHICLE_GROUP

__all__ = ["Quadrotor", "controller_wrench", "disturbed_wrench", "controller_thrusts", "write_state", "LEVEL"]

#: Quaternion (x, y, z, w) of the level attitude.
LEVEL = (0.0, 0.0, 0.0, 1.0)

# Indices into the controller parameter vector.
_MASS, _G, _KP1, _KP2, _KD, _KYAW, _KP3, _IXX, _IYY, _IZZ, _KDRAG, _FMIN, _FMAX = range(13)


@numba.njit(cache=True, inline="always")
def _rotation(qx: float, qy: float, qz: float, qw: float):
    """Rotation matrix entries (row-major) of the unit quaternion ``(x, y, z, w)``."""
    return (
        1.0 - 2.0 * (qy * qy + qz * qz),
        2.0 * (qx * qy - qz * qw),
        2.0 * (qx * qz + qy * qw),
        2.0 * (qx * qy + qz * qw),
        1.0 - 2.0 * (qx * qx + qz * qz),
        2.0 * (qy * qz - qx * qw),
        2.0 * (qx * qz - qy * qw),
        2.0 * (qy * qz + qx * qw),
        1.0 - 2.0 * (qx * qx + qy * qy),
    )


@numba.njit(cache=True, inline="always")
def _rotation_vector(qx: float, qy: float, qz: float, qw: float):
    """Rotation vector (rad) of the unit quaternion ``(x, y, z, w)``, angle in [0, pi]."""
    if qw < 0.0:
        qx, qy, qz, qw = -qx, -qy, -qz, -qw
    s = math.sqrt(qx * qx + qy * qy + qz * qz)
    if s < 1e-12:
        return 2.0 * qx, 2.0 * qy, 2.0 * qz
    k = 2.0 * math.atan2(s, qw) / s
    return k * qx, k * qy, k * qz


@numba.njit(cache=True, inline="always")
def _thrusts(qx, qy, qz, qw, vz, ox, oy, oz, u1, u2, u3, params, mixer):
    """Clipped rotor thrusts (N) and the rotation matrix, for the controller law of the module docstring."""
    R = _rotation(qx, qy, qz, qw)
    rx, ry, rz = _rotation_vector(qx, qy, qz, qw)
    # Body rates w = R^T omega_world.
    wx = R[0] * ox + R[3] * oy + R[6] * oz
    wy = R[1] * ox + R[4] * oy + R[7] * oz
    wz = R[2] * ox + R[5] * oy + R[8] * oz
    cos_tilt = max(R[8], 0.5)
    collective = params[_MASS] * (params[_G] + params[_KP1] * (u1 - vz) + params[_KDRAG] * vz) / cos_tilt
    tx = params[_IXX] * (params[_KP2] * (u2 - rx) - params[_KD] * wx)
    ty = params[_IYY] * (params[_KP2] * (u3 - ry) - params[_KD] * wy)
    tz = params[_IZZ] * (-params[_KYAW] * rz - params[_KP3] * wz)
    fmin, fmax = params[_FMIN], params[_FMAX]
    f0 = min(max(mixer[0, 0] * collective + mixer[0, 1] * tx + mixer[0, 2] * ty + mixer[0, 3] * tz, fmin), fmax)
    f1 = min(max(mixer[1, 0] * collective + mixer[1, 1] * tx + mixer[1, 2] * ty + mixer[1, 3] * tz, fmin), fmax)
    f2 = min(max(mixer[2, 0] * collective + mixer[2, 1] * tx + mixer[2, 2] * ty + mixer[2, 3] * tz, fmin), fmax)
    f3 = min(max(mixer[3, 0] * collective + mixer[3, 1] * tx + mixer[3, 2] * ty + mixer[3, 3] * tz, fmin), fmax)
    return f0, f1, f2, f3, R


@numba.njit(cache=True)
def controller_thrusts(qx, qy, qz, qw, vz, ox, oy, oz, u1, u2, u3, params, mixer):
    """The four rotor thrusts (N) the onboard controller commands (see the module docstring)."""
    f0, f1, f2, f3, _ = _thrusts(qx, qy, qz, qw, vz, ox, oy, oz, u1, u2, u3, params, mixer)
    return f0, f1, f2, f3


@numba.njit(cache=True)
def controller_wrench(qx, qy, qz, qw, vx, vy, vz, ox, oy, oz, u1, u2, u3, params, mixer, allocation):
    """Resultant world-frame force (N) and torque (N m) of rotors and drag for one substep.

    Parameters
    ----------
    qx, qy, qz, qw : float
        Attitude quaternion (PyBullet order).
    vx, vy, vz : float
        World-frame velocity (m/s).
    ox, oy, oz : float
        World-frame angular velocity (rad/s).
    u1, u2, u3 : float
        Physical command: vertical velocity (m/s), roll (rad), pitch (rad).
    params : numpy.ndarray, shape (13,)
        Controller and body parameters (:meth:`Quadrotor.controller_parameters`).
    mixer, allocation : numpy.ndarray, shape (4, 4)
        ``allocation`` maps rotor thrusts to ``(T, tau_x, tau_y, tau_z)``; ``mixer`` is its inverse.

    Returns
    -------
    tuple of 6 float
        ``(Fx, Fy, Fz, tau_x, tau_y, tau_z)`` in the world frame.
    """
    return nominal_resultant(qx, qy, qz, qw, vx, vy, vz, ox, oy, oz, u1, u2, u3, params, mixer, allocation)


@numba.njit(cache=True)
def disturbed_wrench(qx, qy, qz, qw, vx, vy, vz, ox, oy, oz, u1, u2, u3, params, mixer, allocation, faults):
    """:func:`controller_wrench` of a vehicle that differs from the nominal one the controller assumes.

    ``faults`` (8,): each rotor's true thrust per commanded thrust (4, no unit), the true drag coefficient
    (N s/m, i.e. ``drag_scale * k_drag * m``), and an external world-frame force (3, N) through the centre.
    With gains 1, the nominal drag and no force it equals :func:`controller_wrench`.
    """
    return disturbed_resultant(qx, qy, qz, qw, vx, vy, vz, ox, oy, oz, u1, u2, u3, params, mixer, allocation, faults)


@numba.njit(cache=True, inline="always")
def nominal_resultant(qx, qy, qz, qw, vx, vy, vz, ox, oy, oz, u1, u2, u3, params, mixer, allocation):
    """The body of :func:`controller_wrench`, inlined into the compiled functions that call it."""
    f0, f1, f2, f3, R = _thrusts(qx, qy, qz, qw, vz, ox, oy, oz, u1, u2, u3, params, mixer)
    return _resultant(f0, f1, f2, f3, R, vx, vy, vz, allocation, params[_KDRAG] * params[_MASS])


@numba.njit(cache=True, inline="always")
def disturbed_resultant(qx, qy, qz, qw, vx, vy, vz, ox, oy, oz, u1, u2, u3, params, mixer, allocation, faults):
    """The body of :func:`disturbed_wrench`, inlined into the compiled functions that call it."""
    f0, f1, f2, f3, R = _thrusts(qx, qy, qz, qw, vz, ox, oy, oz, u1, u2, u3, params, mixer)
    fx, fy, fz, tx, ty, tz = _resultant(
        f0 * faults[0], f1 * faults[1], f2 * faults[2], f3 * faults[3], R, vx, vy, vz, allocation, faults[4]
    )
    return fx + faults[5], fy + faults[6], fz + faults[7], tx, ty, tz


@numba.njit(cache=True, inline="always")
def _resultant(f0, f1, f2, f3, R, vx, vy, vz, allocation, drag):
    """World-frame force (N) and torque (N m) of rotor thrusts ``f`` (N) at attitude ``R`` plus the linear drag
    ``-drag v`` (``drag`` in N s/m)."""
    thrust = f0 + f1 + f2 + f3
    bx = allocation[1, 0] * f0 + allocation[1, 1] * f1 + allocation[1, 2] * f2 + allocation[1, 3] * f3
    by = allocation[2, 0] * f0 + allocation[2, 1] * f1 + allocation[2, 2] * f2 + allocation[2, 3] * f3
    bz = allocation[3, 0] * f0 + allocation[3, 1] * f1 + allocation[3, 2] * f2 + allocation[3, 3] * f3
    return (
        R[2] * thrust - drag * vx,
        R[5] * thrust - drag * vy,
        R[8] * thrust - drag * vz,
        R[0] * bx + R[1] * by + R[2] * bz,
        R[3] * bx + R[4] * by + R[5] * bz,
        R[6] * bx + R[7] * by + R[8] * bz,
    )


@numba.njit(cache=True)
def write_state(out, px, py, pz, qx, qy, qz, qw, vx, vy, vz, ox, oy, oz):
    """Fill ``out`` (12,) with the state ``[p, v, rotation vector r, body rates w]`` (m, m/s, rad, rad/s)."""
    R = _rotation(qx, qy, qz, qw)
    rx, ry, rz = _rotation_vector(qx, qy, qz, qw)
    out[0], out[1], out[2] = px, py, pz
    out[3], out[4], out[5] = vx, vy, vz
    out[6], out[7], out[8] = rx, ry, rz
    out[9] = R[0] * ox + R[3] * oy + R[6] * oz
    out[10] = R[1] * ox + R[4] * oy + R[7] * oz
    out[11] = R[2] * ox + R[5] * oy + R[8] * oz


def rotor_layout(config: VehicleConfig) -> tuple[np.ndarray, np.ndarray]:
    """Rotor positions (4, 3) in the body frame (m) and their yaw-torque signs (4,).

    X layout: rotors at 45, 135, 225 and 315 deg, alternating spin.
    """
    d = config.arm_length / math.sqrt(2.0)
    positions = np.array([[d, d, 0.0], [-d, d, 0.0], [-d, -d, 0.0], [d, -d, 0.0]])
    signs = np.array([1.0, -1.0, 1.0, -1.0])
    return positions, signs


class Quadrotor:
    """The vehicle's body in a PyBullet world and its onboard controller.

    Parameters
    ----------
    config : VehicleConfig
        Body, rotors, drag, gains and limits.
    client : int
        PyBullet physics client id.
    body_mass : float, optional
        Mass (kg) of the simulated body, default ``config.mass``; the controller always assumes
        ``config.mass`` (a heavier true vehicle is ``body_mass > config.mass``).  The inertia stays
        ``config.inertia`` (extra mass at the centre).
    """

    def __init__(self, config: VehicleConfig, client: int, body_mass: float | None = None) -> None:
        self.config = config
        self.client = client
        self.body_mass = float(config.mass if body_mass is None else body_mass)
        positions, signs = rotor_layout(config)
        self.rotor_positions = positions
        # allocation @ thrusts = (T, tau_x, tau_y, tau_z) with tau = sum(p_i x f_i e_z) + drag torques.
        self.allocation = np.ascontiguousarray(
            np.vstack([np.ones(4), positions[:, 1], -positions[:, 0], signs * config.yaw_torque_coefficient])
        )
        self.mixer = np.ascontiguousarray(np.linalg.inv(self.allocation))
        self.params = np.array(
            [
                config.mass,
                GRAVITY,
                config.vz_gain,
                config.attitude_gain,
                config.rate_damping,
                config.yaw_gain,
                config.yaw_rate_damping,
                *config.inertia,
                config.drag_coefficient,
                config.min_rotor_thrust,
                config.max_rotor_thrust,
            ],
            dtype=np.float64,
        )
        self.body_id = self._build()

    def _build(self) -> int:
        cfg, cid = self.config, self.client
        collision = p.createCollisionShape(p.GEOM_SPHERE, radius=cfg.radius, physicsClientId=cid)
        arm, rotor_r = cfg.arm_length, 0.45 * cfg.arm_length
        hull = [0.35 * arm, 0.35 * arm, 0.12 * arm]
        n = 1 + len(self.rotor_positions)
        visual = p.createVisualShapeArray(
            shapeTypes=[p.GEOM_BOX] + [p.GEOM_CYLINDER] * 4,
            halfExtents=[hull] + [[0.0, 0.0, 0.0]] * 4,
            radii=[0.0] + [rotor_r] * 4,
            lengths=[0.0] + [0.04 * arm] * 4,
            visualFramePositions=[[0.0, 0.0, 0.0]] + [list(q + [0, 0, 0.12 * arm]) for q in self.rotor_positions],
            visualFrameOrientations=[list(LEVEL)] * n,
            physicsClientId=cid,
        )
        body = p.createMultiBody(
            baseMass=self.body_mass,
            baseCollisionShapeIndex=collision,
            baseVisualShapeIndex=visual,
            basePosition=[0.0, 0.0, 0.0],
            physicsClientId=cid,
        )
        p.changeVisualShape(body, -1, rgbaColor=[0.15, 0.3, 0.85, 1.0], physicsClientId=cid)
        p.changeDynamics(
            body,
            -1,
            localInertiaDiagonal=list(cfg.inertia),
            linearDamping=0.0,
            angularDamping=0.0,
            restitution=0.0,
            lateralFriction=0.0,
            activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING,
            physicsClientId=cid,
        )
        p.setCollisionFilterGroupMask(body, -1, VEHICLE_GROUP, ROOM_GROUP, physicsClientId=cid)
        return body

    def reset(self, position: np.ndarray, velocity: np.ndarray) -> None:
        """Place the body at ``position`` (m), level, with ``velocity`` (m/s) and no rotation."""
        p.resetBasePositionAndOrientation(
            self.body_id, [float(x) for x in position], LEVEL, physicsClientId=self.client
        )
        p.resetBaseVelocity(self.body_id, [float(x) for x in velocity], [0.0, 0.0, 0.0], physicsClientId=self.client)

    def thrusts(self, orientation, linear_velocity, angular_velocity, command) -> tuple[float, ...]:
        """The four rotor thrusts (N) the controller commands in this state (for tests and logging)."""
        return controller_thrusts(
            *orientation, linear_velocity[2], *angular_velocity, *command, self.params, self.mixer
        )
