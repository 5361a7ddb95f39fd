"""Exact sphere-to-room clearance, fast enough to run after every physics substep.

:meth:`aca_gym.room.RoomConfig.clearance` is the reference (numpy, exact); :class:`RoomGeometry` packs the
same geometry into contiguous arrays once per room and evaluates the same formula in a numba-compiled
loop without allocating (the tests check that both agree to 1e-12 m).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from aca_gym.geometry import point_box_signed_distance
from aca_gym.room import RoomConfig

__all__ = ["RoomGeometry", "signed_distance"]


@numba.njit(cache=True, nogil=True)
def signed_distance(
    px: float,
    py: float,
    pz: float,
    size: np.ndarray,
    centers: np.ndarray,
    halves: np.ndarray,
    cos_yaw: np.ndarray,
    sin_yaw: np.ndarray,
) -> float:
    """Exact signed distance (m) from point ``(px, py, pz)`` to the nearest surface of the room.

    Positive in free space, negative inside an obstacle or outside the room.

    Parameters
    ----------
    px, py, pz : float
        The point (m).
    size : numpy.ndarray, shape (3,)
        Room extent (m).
    centers, halves : numpy.ndarray, shape (N, 3)
        Obstacle centres and half extents (m).
    cos_yaw, sin_yaw : numpy.ndarray, shape (N,)
        Cosine and sine of each obstacle's yaw.
    """
    lx, ly, lz = size[0], size[1], size[2]
    d = min(px, lx - px, py, ly - py, pz, lz - pz)
    if d < 0.0:
        qx = max(-px, px - lx, 0.0)
        qy = max(-py, py - ly, 0.0)
        qz = max(-pz, pz - lz, 0.0)
        d = -math.sqrt(qx * qx + qy * qy + qz * qz)
    for i in range(centers.shape[0]):
        dx = px - centers[i, 0]
        dy = py - centers[i, 1]
        c, s = cos_yaw[i], sin_yaw[i]
        qx = abs(c * dx + s * dy) - halves[i, 0]
        qy = abs(-s * dx + c * dy) - halves[i, 1]
        qz = abs(pz - centers[i, 2]) - halves[i, 2]
        ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
        box = math.sqrt(ox * ox + oy * oy + oz * oz) + min(max(qx, qy, qz), 0.0)
        if box < d:
            d = box
    return d


_WALL_NAMES = ("the wall x = 0", "the wall x = Lx", "the wall y = 0", "the wall y = Ly", "the floor", "the ceiling")


class RoomGeometry:
    """A room's geometry as contiguous arrays, for exact clearance queries at the physics rate.

    Parameters
    ----------
    room : RoomConfig
        The room (size and solid box obstacles).
    """

    def __init__(self, room: RoomConfig) -> None:
        self.room = room
        centers, halves, yaws = room.obstacle_arrays
        self.size = np.ascontiguousarray(room.size, dtype=np.float64)
        self.centers = np.ascontiguousarray(centers)
        self.halves = np.ascontiguousarray(halves)
        self.cos_yaw = np.ascontiguousarray(np.cos(yaws))
        self.sin_yaw = np.ascontiguousarray(np.sin(yaws))
        #: The same numbers as one array (1 + N, 8) for compiled kernels: row 0 is ``(Lx, Ly, Lz, 0, ...)``,
        #: row 1 + i is obstacle i's ``(cx, cy, cz, hx, hy, hz, cos(yaw), sin(yaw))``.
        packed = np.zeros((1 + self.centers.shape[0], 8))
        packed[0, :3] = self.size
        packed[1:, 0:3], packed[1:, 3:6] = self.centers, self.halves
        packed[1:, 6], packed[1:, 7] = self.cos_yaw, self.sin_yaw
        self.packed = packed

    def signed_distance(self, px: float, py: float, pz: float) -> float:
        """Exact distance (m) from a point to the nearest surface (negative inside a solid)."""
        return signed_distance(px, py, pz, self.size, self.centers, self.halves, self.cos_yaw, self.sin_yaw)

    def nearest_surface(self, point: np.ndarray) -> str:
        """Name of the surface nearest to ``point`` (m), for error messages."""
        p = np.asarray(point, dtype=np.float64)
        wall = np.array([p[0], self.size[0] - p[0], p[1], self.size[1] - p[1], p[2], self.size[2] - p[2]])
        best, name = float(wall.min()), _WALL_NAMES[int(wall.argmin())]
        if self.centers.shape[0]:
            centers, halves, yaws = self.room.obstacle_arrays
            boxes = point_box_signed_distance(p, centers, halves, yaws)
            if boxes.min() < best:
                name = f"room.obstacles[{int(boxes.argmin())}]"
        return name
