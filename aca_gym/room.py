"""The room: its size and its solid box obstacles, as a validated config with exact geometry.

The ``room`` argument of ``gymnasium.make("ACARoom-v0", room=...)`` has this form (docs/env.md,
"Constructor arguments")::

    {"size": [Lx, Ly, Lz],
     "obstacles": [{"center": [x, y, z], "half_extents": [hx, hy, hz], "yaw": 0.0}, ...]}

All lengths in m, yaw in rad about +z.  The room spans ``[0, Lx] x [0, Ly] x [0, Lz]``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from aca_gym.config import Config, param
from aca_gym.geometry import (
    box_corners,
    box_facets,
    point_box_signed_distance,
    point_room_signed_distance,
    room_facets,
)

__all__ = ["ObstacleConfig", "RoomConfig", "ROOM_FACETS"]

_EPS = 1e-9

#: Triangles of the room's six faces (two each), the first facets of :meth:`RoomConfig.facets`.
ROOM_FACETS = 12


@dataclass(frozen=True)
class ObstacleConfig(Config):
    """A solid box obstacle."""

    center: tuple[float, ...] = param(unit="m", length=3, doc="box centre (x, y, z)")
    half_extents: tuple[float, ...] = param(
        unit="m", low=0.0, low_open=True, length=3, doc="half side lengths (hx, hy, hz)"
    )
    yaw: float = param(0.0, unit="rad", low=-np.pi, high=np.pi, doc="rotation about +z")

    def corners(self) -> np.ndarray:
        """The 8 corners (8, 3) of the box (m)."""
        return box_corners(np.array(self.center), np.array(self.half_extents), self.yaw)


@dataclass(frozen=True)
class RoomConfig(Config):
    """A box-shaped room with walls, floor, ceiling and solid box obstacles."""

    size: tuple[float, ...] = param(
        (6.0, 5.0, 3.0), unit="m", low=0.5, high=100.0, length=3, doc="room extent (Lx, Ly, Lz)"
    )
    obstacles: tuple[ObstacleConfig, ...] = param(default_factory=tuple, doc="solid boxes in the room")

    def _validate(self) -> None:
        size = np.array(self.size)
        for i, ob in enumerate(self.obstacles):
            corners = ob.corners()
            if np.any(corners < -_EPS) or np.any(corners > size + _EPS):
                raise ValueError(
                    f"RoomConfig.obstacles[{i}] (center {list(ob.center)}, half_extents "
                    f"{list(ob.half_extents)}, yaw {ob.yaw}) reaches outside the room: every corner must "
                    f"lie in [0, {size[0]:g}] x [0, {size[1]:g}] x [0, {size[2]:g}] m"
                )

    @classmethod
    def coerce(cls, room: RoomConfig | Mapping[str, Any]) -> RoomConfig:
        """Accept a RoomConfig or the documented dict form."""
        if isinstance(room, RoomConfig):
            return room
        return cls.from_dict(room, where="room")

    # ------------------------------------------------------------------ arrays
    @property
    def enclosure_facets(self) -> int:
        """How many leading facets of :meth:`facets` bound the room (its walls, floor and ceiling): 12.  The
        shield treats them as the planes of a convex enclosure, whatever the obstacles beside them share."""
        return ROOM_FACETS

    @property
    def obstacle_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Centres (N, 3) m, half extents (N, 3) m and yaws (N,) rad of the obstacles."""
        n = len(self.obstacles)
        centers = np.array([o.center for o in self.obstacles], dtype=np.float64).reshape(n, 3)
        halves = np.array([o.half_extents for o in self.obstacles], dtype=np.float64).reshape(n, 3)
        yaws = np.array([o.yaw for o in self.obstacles], dtype=np.float64).reshape(n)
        return centers, halves, yaws

    def facets(self, inflate: float = 0.0) -> np.ndarray:
        """Every surface as triangles (F, 3, 3), normals into free space, grown by ``inflate`` (m).

        The first 12 facets are the room's walls, floor and ceiling; then 12 per obstacle, in order.
        """
        parts = [room_facets(np.array(self.size), inflate)]
        for ob in self.obstacles:
            parts.append(box_facets(np.array(ob.center), np.array(ob.half_extents), ob.yaw, inflate))
        return np.concatenate(parts, axis=0)

    def signed_distance(self, point: np.ndarray) -> float:
        """Exact distance (m) from a point to the nearest surface; negative inside an obstacle or outside."""
        d = point_room_signed_distance(point, np.array(self.size))
        if self.obstacles:
            centers, halves, yaws = self.obstacle_arrays
            d = min(d, float(point_box_signed_distance(point, centers, halves, yaws).min()))
        return d

    def clearance(self, point: np.ndarray, radius: float) -> float:
        """Distance (m) from a sphere of ``radius`` (m) at ``point`` to the nearest surface; <= 0 is contact."""
        return self.signed_distance(point) - radius
