"""The physics-rate kernel of the step pipeline: one compiled call per physics substep.

After every PyBullet step the env needs the exact clearance of the new position
(:func:`aca_gym.envs.collision.signed_distance`) and the wrench of the onboard controller for the next
substep (:func:`aca_gym.envs.vehicle.controller_wrench`, or :func:`aca_gym.envs.vehicle.disturbed_wrench`
under physical faults).  :func:`nominal_substep` and :func:`disturbed_substep` return both from one call,
with the vehicle's parameters packed into one array (:func:`pack_vehicle`) and the room into another
(:attr:`aca_gym.envs.collision.RoomGeometry.packed`), so that each substep crosses from Python into
compiled code once with few arguments.  They evaluate the same expressions in the same order as the
separate functions, so their results are equal bit for bit (tested).
"""

from __future__ import annotations

import numba
import numpy as np

from .collision import signed_distance
from .vehicle import disturbed_resultant, nominal_resultant

__all__ = ["pack_vehicle", "nominal_substep", "disturbed_substep"]

_PARAMS = 13


def pack_vehicle(params: np.ndarray, mixer: np.ndarray, allocation: np.ndarray) -> np.ndarray:
    """``params`` (13,), ``mixer`` (4, 4) and ``allocation`` (4, 4) as one contiguous array (45,)."""
    return np.ascontiguousarray(np.concatenate([params, np.ravel(mixer), np.ravel(allocation)]), dtype=np.float64)


@numba.njit(cache=True, inline="always")
def _unpack_vehicle(vehicle):
    return vehicle[:_PARAMS], vehicle[_PARAMS : _PARAMS + 16].reshape((4, 4)), vehicle[_PARAMS + 16 :].reshape((4, 4))


@numba.njit(cache=True, inline="always")
def _room_distance(px, py, pz, room):
    return signed_distance(px, py, pz, room[0, :3], room[1:, 0:3], room[1:, 3:6], room[1:, 6], room[1:, 7])


@numba.njit(cache=True)
def nominal_substep(px, py, pz, qx, qy, qz, qw, vx, vy, vz, ox, oy, oz, u1, u2, u3, vehicle, room):
    """Clearance and the controller's wrench at one state.

    Parameters
    ----------
    px, py, pz : float
        Position (m).
    qx, qy, qz, qw : float
        Attitude quaternion (PyBullet order).
    vx, vy, vz : float
        World-frame velocity (m/s).
    ox, oy, oz : float
        World-frame angular velocity (rad/s).
    u1, u2, u3 : float
        Physical command: vertical velocity (m/s), roll (rad), pitch (rad).
    vehicle : numpy.ndarray, shape (45,)
        :func:`pack_vehicle` of the controller parameters, mixer and allocation.
    room : numpy.ndarray, shape (1 + N, 8)
        :attr:`aca_gym.envs.collision.RoomGeometry.packed`.

    Returns
    -------
    tuple
        ``(d, (Fx, Fy, Fz), (tau_x, tau_y, tau_z))``: the signed distance (m) from the centre to the
        nearest surface and the world-frame force (N) and torque (N m) of rotors and drag.
    """
    d = _room_distance(px, py, pz, room)
    params, mixer, allocation = _unpack_vehicle(vehicle)
    fx, fy, fz, tx, ty, tz = nominal_resultant(
        qx, qy, qz, qw, vx, vy, vz, ox, oy, oz, u1, u2, u3, params, mixer, allocation
    )
    return d, (fx, fy, fz), (tx, ty, tz)


@numba.njit(cache=True)
def disturbed_substep(px, py, pz, qx, qy, qz, qw, vx, vy, vz, ox, oy, oz, u1, u2, u3, vehicle, room, faults):
    """:func:`nominal_substep` with :func:`aca_gym.envs.vehicle.disturbed_wrench`'s ``faults`` (8,)."""
    d = _room_distance(px, py, pz, room)
    params, mixer, allocation = _unpack_vehicle(vehicle)
    fx, fy, fz, tx, ty, tz = disturbed_resultant(
        qx, qy, qz, qw, vx, vy, vz, ox, oy, oz, u1, u2, u3, params, mixer, allocation, faults
    )
    return d, (fx, fy, fz), (tx, ty, tz)
