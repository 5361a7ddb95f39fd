"""Range sensing: a fixed set of rays from the vehicle's centre, against the room's boxes.

The 26 directions are the normalised offsets to the neighbours of a cube cell (6 faces, 12 edges,
8 corners), in the world frame (they do not turn with the vehicle).  Rays only see the room (walls, floor,
ceiling, obstacles), never the vehicle's own sphere.  Two casters give the readings:

* :class:`ExactRaySensor` (the env's default): exact ray-box intersection (slab method) against the room's
  geometry (:attr:`aca_gym.envs.collision.RoomGeometry.packed`), numba-compiled: the distance to the first
  surface of the boxes the collision check uses, sharp edges and corners included.  A ray from a centre
  inside an obstacle or outside the room reads 0.
* :class:`RaySensor`: PyBullet ``rayTestBatch`` against the room's bodies.  On faces it agrees with the
  exact caster to a few 1e-16 m; Bullet's boxes have a collision margin of 0.04 m that rounds their edges
  and corners, so a ray passing within about 4 cm of a box edge can miss it (or hit the rounded edge
  later), reading up to metres more than the exact geometry (docs/env.md, "Rays").
"""

from __future__ import annotations

import itertools

import numba
import numpy as np

from ._pybullet import pybullet as p

__all__ = [
    "cube_ray_directions",
    "RaySensor",
    "ray_batch_fractions",
    "ExactRaySensor",
    "exact_ranges",
    "exact_observation",
]


#: Rays per ``rayTestBatch`` call: PyBullet returns an empty list for ``MAX_RAY_INTERSECTION_BATCH_SIZE`` rays.
_RAY_BATCH = p.MAX_RAY_INTERSECTION_BATCH_SIZE - 1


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
        ray_batch_fractions(self.client, self._from, self._to, self.collision_mask, out)
        out *= self.ray_range


def ray_batch_fractions(
    client: int, starts: np.ndarray, ends: np.ndarray, collision_mask: int, out: np.ndarray
) -> None:
    """PyBullet ``rayTestBatch`` from ``starts`` to ``ends`` (N, 3; m, world frame), in batches of fewer than
    ``MAX_RAY_INTERSECTION_BATCH_SIZE`` rays (a batch of exactly that many returns nothing); writes each
    ray's hit fraction (1: no hit) into ``out`` (N,).

    Parameters
    ----------
    client : int
        PyBullet physics client id.
    starts, ends : numpy.ndarray, shape (N, 3)
        Ray start and end points (m).
    collision_mask : int
        Collision groups the rays may hit.
    out : numpy.ndarray, shape (N,)
        Receives the fractions in ``[0, 1]`` of each ray's length at its first hit.
    """
    batch = _RAY_BATCH
    for first in range(0, starts.shape[0], batch):
        chunk = slice(first, first + batch)
        hits = p.rayTestBatch(starts[chunk], ends[chunk], collisionFilterMask=collision_mask, physicsClientId=client)
        if len(hits) != len(out[chunk]):
            raise RuntimeError(f"rayTestBatch returned {len(hits)} results for {len(out[chunk])} rays")
        for i, hit in enumerate(hits, start=first):
            out[i] = hit[2]


@numba.njit(cache=True)
def exact_ranges(px, py, pz, directions, ray_range, room, out):
    """Distances (m) along ``directions`` (N, 3, unit, world frame) from ``(px, py, pz)`` (m) to the first
    surface of the room ``room`` (:attr:`aca_gym.envs.collision.RoomGeometry.packed`), capped at
    ``ray_range`` (m), written into ``out`` (N,); 0 from a point inside an obstacle or outside the room."""
    lx, ly, lz = room[0, 0], room[0, 1], room[0, 2]
    inside = 0.0 <= px <= lx and 0.0 <= py <= ly and 0.0 <= pz <= lz
    for k in range(directions.shape[0]):
        if not inside:
            out[k] = 0.0
            continue
        dx, dy, dz = directions[k, 0], directions[k, 1], directions[k, 2]
        t = ray_range
        # Walls, floor and ceiling: the inner faces of the shell, x = 0, x = Lx, ...
        if dx > 0.0:
            t = min(t, (lx - px) / dx)
        elif dx < 0.0:
            t = min(t, -px / dx)
        if dy > 0.0:
            t = min(t, (ly - py) / dy)
        elif dy < 0.0:
            t = min(t, -py / dy)
        if dz > 0.0:
            t = min(t, (lz - pz) / dz)
        elif dz < 0.0:
            t = min(t, -pz / dz)
        for i in range(1, room.shape[0]):
            # The ray in the box's frame (yaw about z), then the slabs |x| <= hx, |y| <= hy, |z| <= hz.
            c, s = room[i, 6], room[i, 7]
            rx, ry = px - room[i, 0], py - room[i, 1]
            t = _slab_entry(
                c * rx + s * ry, -s * rx + c * ry, pz - room[i, 2], c * dx + s * dy, -s * dx + c * dy, dz, room[i], t
            )
        out[k] = t


@numba.njit(cache=True, inline="always")
def _slab_entry(ox, oy, oz, dx, dy, dz, box, t):
    """``min(t, entry distance)`` of the ray ``o + s d`` (box frame) into the box with half extents
    ``box[3:6]``; ``t`` if it misses within ``[0, t]``; 0 if ``o`` lies inside the box."""
    near, far = 0.0, t
    for o, d, h in ((ox, dx, box[3]), (oy, dy, box[4]), (oz, dz, box[5])):
        if d == 0.0:
            if abs(o) > h:
                return t
        else:
            lo, hi = (-h - o) / d, (h - o) / d
            if lo > hi:
                lo, hi = hi, lo
            near, far = max(near, lo), min(far, hi)
            if near > far:
                return t
    return near


class ExactRaySensor:
    """Exact ranges along ``directions`` (world frame) against a room's boxes, capped at ``ray_range``.

    Parameters
    ----------
    directions : numpy.ndarray, shape (N, 3)
        Unit ray directions (world frame).
    ray_range : float
        Length (m) of every ray; a ray that hits nothing reads ``ray_range``.
    room : numpy.ndarray, shape (1 + M, 8)
        The room (:attr:`aca_gym.envs.collision.RoomGeometry.packed`); :attr:`room` may be replaced when
        the room changes.
    """

    def __init__(self, directions: np.ndarray, ray_range: float, room: np.ndarray) -> None:
        self.directions = np.ascontiguousarray(directions, dtype=np.float64)
        self.ray_range = float(ray_range)
        self.room = room

    def read(self, position: tuple[float, float, float], out: np.ndarray) -> None:
        """Write the N ranges (m) seen from ``position`` (m) into ``out`` (N,)."""
        exact_ranges(position[0], position[1], position[2], self.directions, self.ray_range, self.room, out)

    def observation(self, state: np.ndarray, goal: np.ndarray, position: tuple[float, float, float]) -> np.ndarray:
        """A new float32 observation ``[state (12,), goal - state[:3], ranges from position]`` (one
        compiled call: :func:`exact_observation`)."""
        out = np.empty(15 + self.directions.shape[0], dtype=np.float32)
        exact_observation(state, goal, *position, self.directions, self.ray_range, self.room, out)
        return out


@numba.njit(cache=True)
def exact_observation(state, goal, px, py, pz, directions, ray_range, room, out):
    """Fill the float32 observation ``out`` (15 + N,): ``state`` (12,), ``goal - state[:3]`` (m) and the
    :func:`exact_ranges` seen from ``(px, py, pz)`` (m); each entry is computed in float64 and rounded
    once to float32."""
    for i in range(12):
        out[i] = state[i]
    for i in range(3):
        out[12 + i] = goal[i] - state[i]
    ranges = np.empty(directions.shape[0])
    exact_ranges(px, py, pz, directions, ray_range, room, ranges)
    for k in range(ranges.shape[0]):
        out[15 + k] = ranges[k]
