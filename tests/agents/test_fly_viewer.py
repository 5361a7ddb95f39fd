"""The fly tool's window channel and scene state, without a display: key-event merging, the keyboard read
through the window process, what the window is handed after a step, and a window process that dies."""

from __future__ import annotations

import numpy as np
import pytest

from aca_gym.agents.fly import HudStatus, hud_lines, scene_state
from aca_gym.agents.fly_viewer import KeyEvents, Viewer, arrow_points, merge_key_events, path_points
from aca_gym.agents.teleop import (
    KEY_CODES,
    KEY_IS_DOWN,
    KEY_WAS_RELEASED,
    KEY_WAS_TRIGGERED,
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
