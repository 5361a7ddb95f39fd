"""The window of ``aca-gym fly``: a PyBullet GUI in a process of its own that only shows the flight.

The flight is flown in the env's DIRECT client, in the calling process (exactly the env a battery uses);
the window never takes part in the physics.  :class:`Viewer` starts :func:`run_viewer` in a child process
(``spawn``), which opens a GUI client, builds the room into it with the env's own
:class:`~aca_gym.envs.room_builder.RoomBuilder`, the vehicle with :class:`~aca_gym.envs.vehicle.Quadrotor`
(never stepped: it is posed) and the goal marker, and then loops as fast as the render allows: take the
newest scene state, pose the vehicle and the goal, read the keyboard, redraw one HUD item (a text row, the
predicted path or the arrows; an item already drawn as it should be is skipped).  Every debug-draw call
of a GUI client waits for its render thread (tens of ms with software OpenGL), so doing this in the
flying process would hold the physics back; in the child it only slows the HUD.  The HUD's text rows are
placed in the world just in front of the camera, for the view they are seen in; so the chase camera moves
only between passes over the items (text rows first), and only when the vehicle is more than
:data:`CAMERA_DEADBAND` away from where it looks.

Channels (``multiprocessing`` queues, never blocking the flying process): scene states go to the child,
at most :data:`STATE_BACKLOG` queued (a state that does not fit is dropped: the next one replaces it
anyway); keyboard events come back whenever they change.  :func:`merge_key_events` turns the event dicts
received since the last poll into one ``getKeyboardEvents``-like dict.
"""

from __future__ import annotations

import os
import queue
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "VIEWER_NICENESS",
    "CAMERA_DEADBAND",
    "STATE_BACKLOG",
    "merge_key_events",
    "KeyEvents",
    "Viewer",
    "run_viewer",
    "arrow_points",
    "path_points",
]

#: The window process runs at this niceness above the flying process's, so on a busy machine it is the window
#: that slows down, not the physics.
VIEWER_NICENESS = 10
#: The chase camera follows the vehicle in steps: it moves when its target is this far off (m, per axis).
CAMERA_DEADBAND = 0.15
#: Scene states queued for the window at most; more are dropped (the window is behind).
STATE_BACKLOG = 2
_KEY_IS_DOWN, _KEY_WAS_TRIGGERED, _KEY_WAS_RELEASED = 1, 2, 4
_TEXT_SIZE = 1.2
_LEVEL = (0.0, 0.0, 0.0, 1.0)


def merge_key_events(batches: Sequence[Mapping[int, int]]) -> dict[int, int]:
    """One keyboard poll from the event dicts received since the last one (oldest first).

    Each dict is a ``getKeyboardEvents()`` reading (key code -> flags: is down 1, triggered 2, released
    4), which holds every key down at that moment.  Triggered and released flags of every reading are kept
    (a tap between two polls is not lost); "is down" is the newest reading's.  A key released without having
    been down in the reading before was pressed and released between two readings (the window reports only
    a key's last state): it counts as triggered too.
    """
    merged: dict[int, int] = {}
    down: dict[int, int] = {}
    for batch in batches:
        for key, flags in batch.items():
            flags = int(flags)
            if flags & _KEY_WAS_RELEASED and not flags & _KEY_WAS_TRIGGERED and not down.get(key):
                flags |= _KEY_WAS_TRIGGERED
            merged[key] = merged.get(key, 0) | flags
        down = {key: int(flags) & _KEY_IS_DOWN for key, flags in batch.items()}
    for key in merged:
        merged[key] = (merged[key] & ~_KEY_IS_DOWN) | down.get(key, 0)
    return {key: flags for key, flags in merged.items() if flags}


class KeyEvents:
    """``getKeyboardEvents`` of the window, read in the flying process: drains what the child sent.

    Between readings the keys held stay held (the child sends only changes).
    """

    def __init__(self, viewer: Viewer) -> None:
        self.viewer = viewer
        self.held: dict[int, int] = {}

    def __call__(self) -> dict[int, int]:
        batches = self.viewer.key_batches()
        if not batches:
            return dict(self.held)
        events = merge_key_events([self.held, *batches])
        self.held = {k: _KEY_IS_DOWN for k, f in batches[-1].items() if f & _KEY_IS_DOWN}
        return events


def arrow_points(position: Sequence[float], action: Sequence[float], length: float = 0.5) -> np.ndarray:
    """Two points (m): the vehicle and the direction its command pushes it (pitch +x, roll -y, vz +z)."""
    p0 = np.asarray(position, dtype=np.float64)
    direction = np.array([action[2], -action[1], action[0]], dtype=np.float64)
    return np.stack([p0, p0 + length * direction])


def path_points(path: Any, segments: int = 4) -> np.ndarray:
    """At most ``segments + 1`` points of a predicted path (N + 1, 3), first and last kept."""
    arr = np.asarray(path, dtype=np.float64).reshape(-1, 3)
    if len(arr) <= segments + 1:
        return arr
    idx = np.unique(np.linspace(0, len(arr) - 1, segments + 1).round().astype(int))
    return arr[idx]


class Viewer:
    """The window process, seen from the flying process.

    Parameters
    ----------
    scene : mapping
        ``room`` (RoomConfig dict), ``vehicle`` (VehicleConfig dict), ``goal_radius`` (m) and ``rows``
        (how many HUD text rows there can be).
    """

    def __init__(self, scene: Mapping[str, Any]) -> None:
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")
        self._states = ctx.Queue(maxsize=STATE_BACKLOG)
        self._keys = ctx.Queue()
        self._stop = ctx.Event()
        self.closed = False
        self._early_keys: list[dict[int, int]] = []
        self._process = ctx.Process(
            target=run_viewer, args=(dict(scene), self._states, self._keys, self._stop), daemon=True
        )
        self._process.start()

    def wait_ready(self, timeout: float = 120.0, cancelled: Callable[[], bool] | None = None) -> None:
        """Wait until the window has drawn the first state given to :meth:`show` in full.

        Keyboard readings the window sends meanwhile are kept: :meth:`key_batches` returns them first, so
        a key pressed (or held) before the flight starts counts for its first step.

        Parameters
        ----------
        timeout : float
            Seconds to wait at most.
        cancelled : callable, optional
            Polled every 0.2 s; returning True stops the wait (SIGTERM during start-up).

        Raises
        ------
        ValueError
            The window process died or did not come up within ``timeout`` (s).
        """
        deadline = time.monotonic() + timeout
        while True:
            if cancelled is not None and cancelled():
                return
            try:
                message = self._keys.get(timeout=0.2)
            except queue.Empty:
                if not self._process.is_alive():
                    raise ValueError(
                        f"the PyBullet window process ended before it came up (exit code {self._process.exitcode})"
                    ) from None
                if time.monotonic() > deadline:
                    raise ValueError(f"the PyBullet window did not come up within {timeout:g} s") from None
                continue
            if message == "ready":
                return
            if isinstance(message, dict):
                self._early_keys.append(message)

    def show(self, state: Mapping[str, Any]) -> None:
        """Hand the window the newest scene state (dropped if the window is :data:`STATE_BACKLOG` behind)."""
        try:
            self._states.put_nowait(dict(state))
        except queue.Full:
            pass

    def key_batches(self) -> list[dict[int, int]]:
        """The keyboard readings the window sent since the last call (oldest first); notes a closed window."""
        batches, self._early_keys = self._early_keys, []
        while True:
            try:
                message = self._keys.get_nowait()
            except queue.Empty:
                break
            if message == "closed":
                self.closed = True
            elif isinstance(message, dict):
                batches.append(message)
        if not self._process.is_alive():
            self.closed = True
        return batches

    def close(self) -> None:
        """Close the window and end its process."""
        self._stop.set()
        self._process.join(timeout=10.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(timeout=5.0)
        for channel in (self._states, self._keys):
            channel.cancel_join_thread()
            channel.close()


class _Camera:
    """The GUI camera: chase (behind the vehicle, toward +x) or a fixed overview from the y = 0 side."""

    CHASE_YAW, CHASE_PITCH, CHASE_DISTANCE = -90.0, -20.0, 1.6

    def __init__(self, p: Any, client: int, size: Sequence[float]) -> None:
        self.p, self.client, self.size = p, client, tuple(float(s) for s in size)
        self.chase = True
        lx, ly, lz = self.size
        self.overview = (1.1 * max(lx, ly), 0.0, -45.0, [lx / 2.0, ly / 2.0, 0.3 * lz])
        self.view = self.overview
        self.aimed = False

    def aim(self, position: Sequence[float]) -> tuple[float, float, float, list[float]]:
        """The (distance, yaw, pitch, target) to show now."""
        from aca_gym.agents.fly import camera_basis, chase_distance

        if not self.chase:
            return self.overview
        target = [float(x) for x in position]
        forward, _, _ = camera_basis(self.CHASE_YAW, self.CHASE_PITCH)
        d = chase_distance(target, forward, self.size, self.CHASE_DISTANCE)
        return d, self.CHASE_YAW, self.CHASE_PITCH, target

    def moved(self, position: Sequence[float], chase: bool) -> bool:
        """Whether the camera must move for the vehicle at ``position`` (m): never aimed, the view switched,
        or the chase view's target or distance is off by more than :data:`CAMERA_DEADBAND`."""
        if chase != self.chase or not self.aimed:
            return True
        if not chase:
            return False
        d, _, _, target = self.aim(position)
        off = max(abs(a - b) for a, b in zip(target, self.view[3], strict=True))
        return off > CAMERA_DEADBAND or abs(d - self.view[0]) > CAMERA_DEADBAND

    def apply(self, position: Sequence[float]) -> None:
        """Aim the GUI camera at the vehicle's ``position`` (m)."""
        self.aimed = True
        self.view = self.aim(position)
        d, yaw, pitch, target = self.view
        self.p.resetDebugVisualizerCamera(d, yaw, pitch, target, physicsClientId=self.client)

    def text_position(self, row: int) -> Any:
        """Where HUD text row ``row`` goes (m) in the current view (:func:`aca_gym.agents.fly.hud_text_position`)."""
        from aca_gym.agents.fly import hud_text_position

        return hud_text_position(self.view, row)


class _Hud:
    """Debug text and lines in the GUI (lines replaced in place, ``replaceItemUniqueId``; text added anew)."""

    def __init__(self, p: Any, client: int) -> None:
        self.p, self.client = p, client
        self.text_ids: dict[int, int] = {}
        self.line_ids: dict[str, list[int]] = {}
        self.drawn: dict[tuple[str, Any], tuple] = {}

    def text(self, row: int, text: str, colour: Sequence[float], position: Sequence[float]) -> None:
        """Text row ``row`` at ``position`` (m); no call when the row is already drawn so (each call costs a
        frame).  The new text is added before the old one is removed: a text replaced in place
        (``replaceItemUniqueId``) is missing from the window for a frame, and the HUD's rows would blink."""
        drawn = (text, tuple(colour), tuple(float(x) for x in position))
        if self.drawn.get(("text", row)) == drawn:
            return
        self.drawn[("text", row)] = drawn
        old = self.text_ids.get(row)
        self.text_ids[row] = self.p.addUserDebugText(
            text, list(position), textColorRGB=list(colour), textSize=_TEXT_SIZE, physicsClientId=self.client
        )
        if old is not None:
            self.p.removeUserDebugItem(old, physicsClientId=self.client)

    def polyline(self, key: str, points: np.ndarray, colour: Sequence[float], width: float = 2.0) -> None:
        """Segments through ``points`` (K, 3); unused segments of an earlier, longer line collapse to a point.
        No call when the line is already drawn so."""
        drawn = (np.asarray(points, dtype=np.float64).tobytes(), tuple(colour), float(width))
        if self.drawn.get(("line", key)) == drawn:
            return
        self.drawn[("line", key)] = drawn
        ids = self.line_ids.setdefault(key, [])
        segments = max(len(points) - 1, 0)
        for i in range(max(segments, len(ids))):
            if i < segments:
                a, b = points[i], points[i + 1]
            else:
                a = b = points[-1] if len(points) else np.zeros(3)
            kwargs = {"lineColorRGB": list(colour), "lineWidth": width, "physicsClientId": self.client}
            if i < len(ids):
                kwargs["replaceItemUniqueId"] = ids[i]
                self.p.addUserDebugLine(list(map(float, a)), list(map(float, b)), **kwargs)
            else:
                ids.append(self.p.addUserDebugLine(list(map(float, a)), list(map(float, b)), **kwargs))


def _newest(states: Any) -> Any:
    state = None
    while True:
        try:
            state = states.get_nowait()
        except queue.Empty:
            return state


def _quiet_disconnect(p: Any, client: int) -> None:
    """Disconnect with the GUI's shutdown chatter (C-level prints on stdout) sent to /dev/null."""
    from aca_gym.envs._pybullet import _redirected

    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        with _redirected((1,), devnull):
            p.disconnect(physicsClientId=client)
    except p.error:
        pass
    finally:
        os.close(devnull)


def run_viewer(scene: dict[str, Any], states: Any, keys: Any, stop: Any) -> None:
    """The window process: see the module docstring.  Ends when ``stop`` is set or the window is closed."""
    from aca_gym.envs._pybullet import connect_quietly
    from aca_gym.envs._pybullet import pybullet as p
    from aca_gym.envs.render import add_goal_marker
    from aca_gym.envs.room_builder import RoomBuilder
    from aca_gym.envs.vehicle import Quadrotor
    from aca_gym.room import RoomConfig
    from aca_gym.vehicle import VehicleConfig

    try:
        os.nice(VIEWER_NICENESS)  # before the GUI's threads start, which inherit it: the flying process comes first
    except OSError:
        pass
    client = connect_quietly(p.GUI)
    for flag in ("COV_ENABLE_GUI", "COV_ENABLE_SHADOWS"):
        p.configureDebugVisualizer(getattr(p, flag), 0, physicsClientId=client)
    builder = RoomBuilder(client)
    room = scene["room"]
    builder.build(RoomConfig.coerce(room))
    body = Quadrotor(VehicleConfig.load(scene["vehicle"]), client).body_id
    goal_marker = add_goal_marker(client, float(scene["goal_radius"]))
    camera = _Camera(p, client, RoomConfig.coerce(room).size)
    hud = _Hud(p, client)
    names = [*(f"text{i}" for i in range(int(scene["rows"]))), "path", "arrows"]
    state: dict[str, Any] | None = None
    last_keys: dict[int, int] | None = None
    goal: list[float] | None = None

    def draw(name: str) -> None:
        if name == "path":
            hud.polyline("path", np.asarray(state["path"], dtype=np.float64).reshape(-1, 3), state["path_colour"])
        elif name == "arrows":
            for key, points, colour in state["arrows"]:
                hud.polyline(key, np.asarray(points, dtype=np.float64), colour, 3.0)
        else:
            row = int(name[4:])
            lines = state["lines"]
            text, colour = lines[row] if row < len(lines) else ("", (0.3, 0.3, 0.3))
            hud.text(row, text, colour, camera.text_position(row))

    try:
        ready = False
        index = 0
        while not stop.is_set() and p.isConnected(physicsClientId=client):
            newest = _newest(states)
            if newest is not None:
                state = newest
                if state["room"] != room:
                    room = state["room"]
                    builder.build(RoomConfig.coerce(room))
                if state["goal"] != goal:
                    goal = state["goal"]
                    p.resetBasePositionAndOrientation(goal_marker, goal, _LEVEL, physicsClientId=client)
                p.resetBasePositionAndOrientation(body, state["position"], state["orientation"], physicsClientId=client)
            events = p.getKeyboardEvents(physicsClientId=client)
            if events != last_keys:
                keys.put(events)
                last_keys = events
            if state is None:
                time.sleep(0.005)
                continue
            if index == 0 and camera.moved(state["position"], state["chase"]):
                # Each text row is placed for the view it is seen in, so the camera moves only between passes
                # over the HUD items (the text rows first), and only when the vehicle has moved far enough:
                # while it hovers, the rows stay still and together in the corner of the window.
                camera.chase = state["chase"]
                camera.apply(state["position"])
            draw(names[index])
            if not ready and index == len(names) - 1:
                keys.put("ready")
                ready = True
            index = (index + 1) % len(names)
    except p.error:
        pass  # the window was closed (Esc) in the middle of a call
    finally:
        keys.put("closed")
        if p.isConnected(physicsClientId=client):
            _quiet_disconnect(p, client)
