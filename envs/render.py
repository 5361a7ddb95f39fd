"""Rendering: RGB frames of the room with PyBullet's TinyRenderer (CPU, works headless), and whether the
PyBullet GUI (``render_mode="human"``) can open on this machine.

The camera looks into the room from above its y = 0 side (that wall and the ceiling are drawn fully
transparent), so that walls, floor, obstacles, the vehicle and the goal marker are all in view.

On Linux the GUI is an X11 window: PyBullet loads ``libX11.so.6`` and calls ``XOpenDisplay``, and when that
fails it exits the whole process from C.  :func:`gui_problem` makes the same call first, so that a missing
or unreachable display is a Python error instead.
"""

from __future__ import annotations

import ctypes
import functools
import os
import sys

import numpy as np

from ._pybullet import pybullet as p

__all__ = ["Camera", "add_goal_marker", "gui_problem", "available_render_modes"]


@functools.lru_cache(maxsize=8)
def _x_display_problem(display: str) -> str | None:
    """Why the X display ``display`` cannot be opened (None: it can); cached per display name."""
    try:
        x11 = ctypes.CDLL("libX11.so.6")
    except OSError:
        return "libX11.so.6, the X client library the PyBullet GUI loads, is not installed"
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = x11.XOpenDisplay(display.encode())
    if not handle:
        return f"cannot connect to the X server of DISPLAY={display!r}"
    x11.XCloseDisplay(handle)
    return None


def gui_problem() -> str | None:
    """Why the PyBullet GUI cannot open in this process (None: it can).

    On Linux the GUI needs ``DISPLAY`` naming an X server that accepts a connection; elsewhere PyBullet
    opens a native window and no check is made.
    """
    if not sys.platform.startswith("linux"):
        return None
    display = os.environ.get("DISPLAY")
    if not display:
        return "DISPLAY is not set"
    return _x_display_problem(display)


def available_render_modes() -> list[str]:
    """The render modes that work here: ``"rgb_array"`` always, ``"human"`` where the GUI can open."""
    return ["human", "rgb_array"] if gui_problem() is None else ["rgb_array"]


def add_goal_marker(client: int, radius: float) -> int:
    """A green sphere with no collision shape (rays and contacts ignore it); returns its body id."""
    vis = p.createVisualShape(p.GEOM_SPHERE, radius=radius, rgbaColor=[0.1, 0.8, 0.2, 1.0], physicsClientId=client)
    return p.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=-1,
        baseVisualShapeIndex=vis,
        basePosition=[0.0, 0.0, -10.0],
        physicsClientId=client,
    )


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
        self.projection = p.computeProjectionMatrixFOV(
            fov=55.0, aspect=self.width / self.height, nearVal=0.1, farVal=10.0 * max(size), physicsClientId=client
        )

    def frame(self) -> np.ndarray:
        """The current view as an RGB array ``(height, width, 3)`` of uint8."""
        _, _, rgba, _, _ = p.getCameraImage(
            self.width,
            self.height,
            self.view,
            self.projection,
            renderer=p.ER_TINY_RENDERER,
            physicsClientId=self.client,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[:, :, :3].copy()
