"""Range sensing: a fixed set of rays from the vehicle's centre, cast with PyBullet ``rayTestBatch``.

The 26 directions are the normalised offsets to the neighbours of a cube cell (6 faces, 12 edges,
8 corners), in the world frame (they do not turn with the vehicle).  Rays only see the room's bodies
(collision group 1): the vehicle's own sphere is in another group and is never hit.
"""

from __future__ import annotations

import itertools

import numpy as np

from ._pybullet import pybullet as p

__all__ = ["cube_ray_directions", "RaySensor"]


def cube_ray_directions() -> np.ndarray:
    """The 26 unit vectors (26, 3) toward the neighbours of a cube cell: faces, then edges, then corners."""
    offsets = [np.array(o, dtype=np.float64) for o in itertools.product((-1, 0, 1), repeat=3) if any(o)]
    offsets.sort(key=lambda o: (int(np.abs(o).sum()), tuple(o)))
    dirs = np.array(offsets)
    return dirs / np.linalg.norm(dirs, axis=1, keepdims=True)


class RaySensor:
    """Casts ``directions`` (world frame) from a point and returns the hit distances, capped at ``ray_range``.

    Parameters
    ----------
    client : int
        PyBullet physics client id.
    directions : numpy.ndarray, shape (N, 3)
        Unit ray directions (world frame).
    ray_range : float
        Length (m) of every ray; a ray that hits nothing reads ``ray_range``.
    collision_mask : int
        Collision groups the rays may hit.
    """

    def __init__(self, client: int, directions: np.ndarray, ray_range: float, collision_mask: int) -> None:
        self.client = client
        self.directions = np.ascontiguousarray(directions, dtype=np.float64)
        self.ray_range = float(ray_range)
        self.collision_mask = int(collision_mask)
        self._offsets = self.directions * self.ray_range
        self._from = np.empty_like(self._offsets)
        self._to = np.empty_like(self._offsets)

    def read(self, position: tuple[float, float, float], out: np.ndarray) -> None:
        """Write the N ranges (m) seen from ``position`` (m) into ``out`` (N,)."""
        self._from[:] = position
        np.add(self._offsets, self._from, out=self._to)
        hits = p.rayTestBatch(
            self._from, self._to, collisionFilterMask=self.collision_mask, physicsClientId=self.client
        )
        r = self.ray_range
        for i, hit in enumerate(hits):
            out[i] = hit[2] * r
