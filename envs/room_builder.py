"""Builds a :class:`aca_gym.room.RoomConfig` as static PyBullet bodies and keeps them in step with it.

Walls, floor and ceiling are six static boxes just outside ``[0, L]^3`` (so their inner faces are the
room's boundary); each obstacle is a static box with its yaw.  :meth:`RoomBuilder.build` only touches
what changed: the shell when the room's size changes, the obstacle bodies when the obstacles change (the
cluttered scenario: removed and created afresh), and nothing when the room is the same (the common reset).

Speed: static bodies are plain rigid bodies (maximal coordinates) in a collision group that pairs only
with the vehicle, so that static boxes touching each other (an obstacle on the floor) never form contact
pairs; together these made stepping about 4x and ray casting about 3x faster than static multibodies in
the default group (measured while building this, 2-core machine).
"""

from __future__ import annotations

import math

from aca_gym.room import ObstacleConfig, RoomConfig

from ._pybullet import pybullet as p

__all__ = ["RoomBuilder", "WALL_THICKNESS", "MAX_CACHED_SHAPES"]

#: Thickness (m) of the wall, floor and ceiling boxes.
WALL_THICKNESS = 0.5
#: Collision groups.  A pair (A, B) is tested when ``A.group & B.mask`` and ``B.group & A.mask``; a ray
#: is in Bullet's default group 1 with the mask it is given.  The room's bodies (group 4) pair with the
#: vehicle (group 2) and rays (group 1) but not with each other, so that touching static boxes (an
#: obstacle on the floor) form no contact pairs; rays cast with mask ROOM_GROUP never see the vehicle.
RAY_GROUP = 1
VEHICLE_GROUP = 2
ROOM_GROUP = 4
_WALL_RGBA = (0.82, 0.82, 0.78, 1.0)
_FLOOR_RGBA = (0.55, 0.55, 0.52, 1.0)
_OBSTACLE_RGBA = (0.9, 0.5, 0.15, 1.0)
#: Box shapes one client may accumulate before its owner resets the client (:attr:`RoomBuilder.over_budget`).
#: PyBullet frees no shape of a removed body (about 4.7 kB each, collision and visual, measured), so rooms
#: redrawn with new box sizes on every reset (the stress scenarios) would grow memory without bound.
MAX_CACHED_SHAPES = 256


def _yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


class RoomBuilder:
    """Owns the room's static bodies in one PyBullet client.

    Parameters
    ----------
    client : int
        PyBullet physics client id.
    show_all : bool
        Draw every box, the near wall and the ceiling included (a depth camera's scene must see them
        all); by default those two are transparent so that the render camera sees into the room.
    """

    def __init__(self, client: int, show_all: bool = False) -> None:
        self.client = client
        self.show_all = bool(show_all)
        self.room: RoomConfig | None = None
        self.shell_ids: list[int] = []
        self.obstacle_ids: list[int] = []
        # PyBullet keeps a collision shape alive after its body is removed (removeCollisionShape then
        # fails), so shapes are cached by half extents and reused (the cluttered scenario rounds its sizes
        # to a grid); where sizes never repeat, the owner resets the client once :attr:`over_budget`.
        self._box_shapes: dict[tuple[float, ...], tuple[int, int]] = {}

    @property
    def over_budget(self) -> bool:
        """Whether this client holds more than :data:`MAX_CACHED_SHAPES` box shapes.  The owner then calls
        ``resetSimulation`` (which frees every shape and body), rebuilds what else lived in the client, and
        builds the room with a fresh builder."""
        return len(self._box_shapes) > MAX_CACHED_SHAPES

    def build(self, room: RoomConfig) -> bool:
        """Make the world match ``room``; return True if any body was created or removed."""
        if room == self.room:
            return False
        changed_size = self.room is None or room.size != self.room.size
        changed_obstacles = self.room is None or room.obstacles != self.room.obstacles
        if changed_size:
            self._remove(self.shell_ids)
            self.shell_ids = self._build_shell(room.size)
        if changed_obstacles:
            self._remove(self.obstacle_ids)
            self.obstacle_ids = [self._box_body(ob) for ob in room.obstacles]
        self.room = room
        return True

    def body_ids(self) -> list[int]:
        """Every static body of the room (shell first)."""
        return self.shell_ids + self.obstacle_ids

    # ------------------------------------------------------------------ internals
    def _shapes(self, half_extents: tuple[float, ...], rgba, visual: bool) -> tuple[int, int]:
        key = (*half_extents, *rgba, visual)
        shapes = self._box_shapes.get(key)
        if shapes is None:
            cid = self.client
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=list(half_extents), physicsClientId=cid)
            # A body without a visual shape would be drawn from its collision shape: hidden boxes get a
            # fully transparent one instead (TinyRenderer skips alpha 0).
            colour = list(rgba) if visual else [1.0, 1.0, 1.0, 0.0]
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=list(half_extents), rgbaColor=colour, physicsClientId=cid)
            shapes = self._box_shapes[key] = (col, vis)
        return shapes

    def _static_box(self, center, half_extents, orientation, rgba, visual: bool = True) -> int:
        cid = self.client
        col, vis = self._shapes(tuple(float(h) for h in half_extents), tuple(rgba), visual)
        body = p.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=col,
            baseVisualShapeIndex=vis,
            basePosition=list(center),
            baseOrientation=list(orientation),
            useMaximalCoordinates=True,
            physicsClientId=cid,
        )
        p.setCollisionFilterGroupMask(body, -1, ROOM_GROUP, VEHICLE_GROUP | RAY_GROUP, physicsClientId=cid)
        return body

    def _build_shell(self, size: tuple[float, ...]) -> list[int]:
        lx, ly, lz = size
        t = WALL_THICKNESS
        h = t / 2.0
        # (centre, half extents, colour, visible): boxes overlap at the edges so that no gap remains.
        boxes = [
            ((-h, ly / 2, lz / 2), (h, ly / 2 + t, lz / 2 + t), _WALL_RGBA, True),
            ((lx + h, ly / 2, lz / 2), (h, ly / 2 + t, lz / 2 + t), _WALL_RGBA, True),
            # The near wall (y = 0) and the ceiling are invisible, so that the camera sees into the room.
            ((lx / 2, -h, lz / 2), (lx / 2 + t, h, lz / 2 + t), _WALL_RGBA, False),
            ((lx / 2, ly + h, lz / 2), (lx / 2 + t, h, lz / 2 + t), _WALL_RGBA, True),
            ((lx / 2, ly / 2, -h), (lx / 2 + t, ly / 2 + t, h), _FLOOR_RGBA, True),
            ((lx / 2, ly / 2, lz + h), (lx / 2 + t, ly / 2 + t, h), _WALL_RGBA, False),
        ]
        return [
            self._static_box(center, half, (0.0, 0.0, 0.0, 1.0), rgba, visual=visible or self.show_all)
            for center, half, rgba, visible in boxes
        ]

    def _box_body(self, ob: ObstacleConfig) -> int:
        return self._static_box(ob.center, ob.half_extents, _yaw_quaternion(ob.yaw), _OBSTACLE_RGBA)

    def _remove(self, bodies: list[int]) -> None:
        for body in bodies:
            p.removeBody(body, physicsClientId=self.client)
        bodies.clear()
