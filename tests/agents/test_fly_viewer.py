"""The fly tool's window channel and scene state, without a display: key-event merging, the keyboard read
through the window process, what the window is handed after a step, and a window process that dies."""

from __future__ import annotations

import numpy as np
import pytest

from aca_gym.agents import fly as fly_module
from aca_gym.agents.fly import HudStatus, hud_lines, scene_state
from aca_gym.agents.fly_viewer import KeyEvents, Viewer, arrow_points, merge_key_events, path_points
from aca_gym.agents.teleop import (
    KEY_CODES,
    KEY_IS_DOWN,
    KEY_WAS_RELEASED,
    KEY_WAS_TRIGGERED,
    Command,
    KeyboardConfig,
    KeyboardInput,
)

UP, H = KEY_CODES["up"], KEY_CODES["h"]
PRESSED = KEY_IS_DOWN | KEY_WAS_TRIGGERED
ROOM = {"size": [2.0, 2.0, 2.0], "obstacles": []}


def test_merge_keeps_taps_and_takes_down_from_the_newest_reading() -> None:
    # Up pressed and released between two polls: the press is kept (it counts as held once), not "down".
    tap = merge_key_events([{UP: PRESSED}, {UP: KEY_WAS_RELEASED}])
    assert tap == {UP: KEY_WAS_TRIGGERED | KEY_WAS_RELEASED}
    # Held through both readings: down; h pressed in the first and gone in the second: triggered only.
    held = merge_key_events([{UP: PRESSED, H: PRESSED}, {UP: KEY_IS_DOWN}])
    assert held == {UP: PRESSED, H: KEY_WAS_TRIGGERED}
    assert merge_key_events([]) == {}
    # q pressed and released between two readings of the window, which then reports only "released": a tap.
    assert merge_key_events([{}, {H: KEY_WAS_RELEASED}]) == {H: KEY_WAS_TRIGGERED | KEY_WAS_RELEASED}
    # Released after being held: no new press.
    assert merge_key_events([{H: KEY_IS_DOWN}, {H: KEY_WAS_RELEASED}]) == {H: KEY_WAS_RELEASED}


class _FakeViewer:
    def __init__(self, feed: list[list[dict[int, int]]]) -> None:
        self.feed = feed

    def key_batches(self) -> list[dict[int, int]]:
        return self.feed.pop(0) if self.feed else []


def test_keyboard_through_the_window_holds_keys_between_readings_and_fires_requests_once() -> None:
    # The window sends readings only when they change: Up+h pressed, nothing new for two polls, Up released.
    viewer = _FakeViewer([[{UP: PRESSED, H: PRESSED}], [], [], [{}]])
    device = KeyboardInput(client=-1, config=KeyboardConfig.load(None), dt=0.02, events=KeyEvents(viewer))
    commands = [device.poll() for _ in range(5)]
    assert [float(c.action[2]) for c in commands] == [1.0, 1.0, 1.0, 0.0, 0.0]
    assert [sorted(c.requests) for c in commands] == [["shield"], [], [], [], []]
    quick = KeyboardInput(-1, KeyboardConfig.load(None), 0.02, events=KeyEvents(_FakeViewer([[{KEY_CODES["q"]: 4}]])))
    assert quick.poll().requests == {"quit"}  # a press the window's reading missed still quits


def test_scene_state_pose_path_and_colours() -> None:
    from aca_gym.envs._pybullet import pybullet as p

    quaternion = np.array([0.1, -0.2, 0.3, 0.9])
    quaternion /= np.linalg.norm(quaternion)
    axis, angle = p.getAxisAngleFromQuaternion(quaternion.tolist())
    state = np.zeros(12)
    state[:3] = [0.5, 0.6, 0.7]
    state[6:9] = np.asarray(axis) * angle
    path = np.linspace([0.5, 0.6, 0.7], [1.5, 0.6, 0.7], 11)
    status = HudStatus(shield_on=True, intervened=True, operator=[0.0, 0.0, 1.0], applied=[0.0, 0.0, 0.4])
    scene = scene_state(state, [1.0, 1.0, 1.0], ROOM, status, path, chase=True)
    assert scene["position"] == [0.5, 0.6, 0.7] and scene["goal"] == [1.0, 1.0, 1.0]
    np.testing.assert_allclose(scene["orientation"], quaternion, atol=1e-12)
    assert scene["lines"] == hud_lines(status) and scene["room"] == ROOM and scene["chase"] is True
    assert len(scene["path"]) == 5 and scene["path"][0] == path[0].tolist() and scene["path"][-1] == path[-1].tolist()
    orange = scene["path_colour"]
    arrows = {key: (points, colour) for key, points, colour in scene["arrows"]}
    assert arrows["applied"][1] == orange and arrows["operator"][1] != orange  # intervened: applied in orange
    np.testing.assert_allclose(arrows["operator"][0], arrow_points(state[:3], [0.0, 0.0, 1.0]))
    off = scene_state(state, [1.0, 1.0, 1.0], ROOM, HudStatus(shield_on=False), path, chase=False)
    assert off["path"] == [[0.5, 0.6, 0.7]] and off["chase"] is False
    red = scene_state(state, [1.0, 1.0, 1.0], ROOM, HudStatus(shield_on=True, fallback=True), path, True)
    assert red["path_colour"] != orange and red["path_colour"] != off["path_colour"]
    level = scene_state(np.zeros(12), [1.0, 1.0, 1.0], ROOM, status, None, True)
    assert level["orientation"] == [0.0, 0.0, 0.0, 1.0]


def test_arrow_and_path_points() -> None:
    arrow = arrow_points([1.0, 1.0, 1.0], [0.5, 1.0, 1.0], length=0.5)
    np.testing.assert_allclose(arrow, [[1.0, 1.0, 1.0], [1.5, 0.5, 1.25]])  # pitch +x, roll -y, vz +z
    short = np.zeros((3, 3))
    assert path_points(short).shape == (3, 3)
    assert path_points(np.arange(60.0).reshape(20, 3), segments=4).shape == (5, 3)


def test_a_window_process_that_dies_is_a_value_error_not_a_hang() -> None:
    viewer = Viewer({"vehicle": {}, "goal_radius": 0.1, "rows": 1})  # no room: the process fails at start
    try:
        with pytest.raises(ValueError, match="window process ended before it came up"):
            viewer.wait_ready(timeout=120.0)
    finally:
        viewer.close()


class _Window:
    """A window that shows nothing: records the HUD's time line of every state and is ready at once."""

    closed = False

    def __init__(self) -> None:
        self.clocks: list[str] = []

    def show(self, state: dict) -> None:
        self.clocks.append(state["lines"][5][0])

    def wait_ready(self, cancelled=None) -> None:
        self.clocks.append("ready")

    def key_batches(self) -> list:
        return []


class _Stick:
    """Full pitch every poll; ``on_poll(k)`` runs at poll k (1-based); quits at ``give_up`` polls."""

    name = "keyboard"

    def __init__(self, on_poll=None, give_up: int = 400) -> None:
        self.polls, self.on_poll, self.give_up = 0, on_poll, give_up

    def poll(self) -> Command:
        self.polls += 1
        if self.on_poll is not None:
            self.on_poll(self.polls)
        requests = frozenset({"quit"}) if self.polls >= self.give_up else frozenset()
        return Command(np.array([0.0, 0.0, 1.0], dtype=np.float32), requests)


def _session(device: _Stick, seconds: float | None) -> tuple[object, _Window]:
    from aca_gym.agents.flight import Flight, FlightSetup
    from aca_gym.shield_config import ShieldConfig

    setup = FlightSetup(room=ROOM, shield_config=ShieldConfig.load("default").to_dict(), steps=200)
    env, window = setup.make_env(True), _Window()
    try:
        result = fly_module._loop(env, window, device, Flight, 1, False, seconds, (), {}, lambda line: None, None)
    finally:
        env.close()
    return result, window


def test_seconds_end_the_session_after_a_collision() -> None:
    # Unshielded full pitch in a 2 m room hits the wall x = Lx in about a second; the session still ends at 2 s.
    device = _Stick()
    result, window = _session(device, seconds=2.0)
    assert result.record["collision"] is True and result.steps < 100
    assert device.polls == 100, "the session did not end after --seconds once the flight had ended"
    assert window.clocks[0].startswith("WAITING") and window.clocks[2] == "ready"
    assert window.clocks[3].startswith("LIVE") and window.clocks[-1].startswith("ENDED")


def test_sigterm_ends_the_loop_between_steps_and_keeps_the_flight() -> None:
    import os
    import signal

    def terminate(k: int) -> None:
        if k == 10:
            os.kill(os.getpid(), signal.SIGTERM)

    before = signal.getsignal(signal.SIGTERM)
    result, _ = _session(_Stick(terminate), seconds=None)
    assert result.terminated and result.steps == 10 and result.record["steps"] == 10
    assert signal.getsignal(signal.SIGTERM) is before  # the handler is restored


def test_keys_sent_while_the_window_comes_up_are_kept_for_the_first_poll() -> None:
    import queue

    viewer = Viewer.__new__(Viewer)  # the channel only: no window process

    class _Alive:
        @staticmethod
        def is_alive() -> bool:
            return True

    viewer._keys, viewer._process, viewer.closed, viewer._early_keys = queue.Queue(), _Alive(), False, []
    for message in ({UP: PRESSED}, {UP: KEY_IS_DOWN}, "ready"):
        viewer._keys.put(message)
    viewer.wait_ready(timeout=5.0)
    device = KeyboardInput(client=-1, config=KeyboardConfig.load(None), dt=0.02, events=KeyEvents(viewer))
    assert float(device.poll().action[2]) == 1.0  # Up, pressed before the flight started, is held
    assert viewer.key_batches() == []
    viewer._keys.put({UP: PRESSED})
    waited: list[int] = []
    viewer.wait_ready(timeout=5.0, cancelled=lambda: waited.append(1) is None)  # cancelled at once
    assert waited == [1] and viewer.key_batches() == [{UP: PRESSED}]
