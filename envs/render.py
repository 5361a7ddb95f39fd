"""Rendering: RGB frames of the room with PyBullet's TinyRenderer (CPU, works headless).

The camera looks into the room from above its y = 0 side (that wall and the ceiling are drawn fully
transparent), so that walls, floor, obstacles, the vehicle and the goal marker are all in view.
"""

from __future__ import annotations

import numpy as np
from ._pybullet import pybullet as p

__all__ = ["Camera", "add_goal_marker"]


def add_goal_marker(client: int, radius: float) -> int:
    """A green sphere with no collision shape (rays and contacts ignore it); returns its body id."""
    vis = p.createVisualShape(p.GEOM_SPHERE, radius=radius, rgbaColor=[0.1, 0.8, 0.2, 1.0], physicsClientId=client)
    return p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=vis,
                             basePosition=[0.0, 0.0, -10.0], physicsClientId=client)


class Camera:
    """A fixed camera for a room of ``size`` (m), producing ``(height, width, 3)`` uint8 frames.

    Parameters
    ----------
    client : int
        PyBullet physics client id.
    size : tuple of float
        Room extent (m).
    width, height : int
        Frame size (pixels).
    """

    def __init__(self, client: int, size: tuple[float, ...], width: int = 480, height: int = 360) -> None:
        self.client = client
        self.width, self.height = int(width), int(height)
        lx, ly, lz = size
        target = [lx / 2.0, ly / 2.0, 0.3 * lz]
        eye = [lx / 2.0, -0.55 * ly, lz + 0.9 * max(lx, ly)]
        self.view = p.computeViewMatrix(eye, target, [0.0, 0.0, 1.0], physicsClientId=client)
        self.projection = p.computeProjectionMatrixFOV(fov=55.0, aspect=self.width / self.height, nearVal=0.1,
                                                       farVal=10.0 * max(size), physicsClientId=client)

    def frame(self) -> np.ndarray:
        """The current view as an RGB array ``(height, width, 3)`` of uint8."""
        _, _, rgba, _, _ = p.getCameraImage(self.width, self.height, self.view, self.projection,
                                            renderer=p.ER_TINY_RENDERER, physicsClientId=self.client)
        return np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[:, :, :3].copy()
