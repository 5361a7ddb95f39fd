"""The fly tool's input mapping and HUD text, without a display or a joystick."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from aca_gym.agents.fly import HudStatus, camera_basis, chase_distance, hud_lines, hud_text_position
from aca_gym.agents.teleop import (
    KEY_CODES,
    KEY_IS_DOWN,
    KEY_WAS_RELEASED,
    KEY_WAS_TRIGGERED,
    PYBULLET_SHORTCUTS,
    REQUESTS,
    GamepadConfig,
    GamepadInput,
    KeyboardConfig,
    KeyboardInput,
    apply_dead_zone,
    gamepad_command,
    key_help,
    keyboard_command,
)

DOWN = KEY_IS_DOWN
PRESSED = KEY_IS_DOWN | KEY_WAS_TRIGGERED


def test_key_codes_are_pybullets() -> None:
    from aca_gym.envs._pybullet import pybullet as p

    for name, const in (
        ("up", "B3G_UP_ARROW"),
        ("down", "B3G_DOWN_ARROW"),
        ("left", "B3G_LEFT_ARROW"),
        ("right", "B3G_RIGHT_ARROW"),
        ("page_up", "B3G_PAGE_UP"),
        ("page_down", "B3G_PAGE_DOWN"),
    ):
        assert KEY_CODES[name] == getattr(p, const)
    assert (KEY_IS_DOWN, KEY_WAS_TRIGGERED, KEY_WAS_RELEASED) == (
        p.KEY_IS_DOWN,
        p.KEY_WAS_TRIGGERED,
        p.KEY_WAS_RELEASED,
    )


def test_request_keys_do_not_clash_with_pybullet_shortcuts() -> None:
    letters = set(REQUESTS.values())
    assert len(letters) == len(REQUESTS)
    assert not letters & PYBULLET_SHORTCUTS


@pytest.mark.parametrize(
    ("key", "expected"),
    [
        ("up", [0, 0, 1]),  # toward +x: pitch +1
        ("down", [0, 0, -1]),
        ("left", [0, -1, 0]),  # toward +y: roll -1 (positive roll tilts toward -y)
        ("right", [0, 1, 0]),
        ("page_up", [1, 0, 0]),
        ("page_down", [-1, 0, 0]),
    ],
)
def test_each_held_key_gives_full_stick(key: str, expected: list[float]) -> None:
    for state in (DOWN, PRESSED, DOWN | KEY_WAS_RELEASED | KEY_WAS_TRIGGERED):
        cmd = keyboard_command({KEY_CODES[key]: state})
        assert cmd.action.dtype == np.float32 and cmd.action.tolist() == expected
        assert cmd.requests == frozenset()


def test_released_keys_and_opposites() -> None:
    assert keyboard_command({KEY_CODES["up"]: KEY_WAS_RELEASED}).action.tolist() == [0, 0, 0]
    both = keyboard_command({KEY_CODES["up"]: DOWN, KEY_CODES["down"]: DOWN, KEY_CODES["left"]: DOWN})
    assert both.action.tolist() == [0, -1, 0]
    diagonal = keyboard_command({KEY_CODES["up"]: DOWN, KEY_CODES["right"]: DOWN, KEY_CODES["page_up"]: DOWN})
    assert diagonal.action.tolist() == [1, 1, 1]


def test_requests_fire_once_on_press() -> None:
    cmd = keyboard_command({ord("h"): PRESSED, ord("r"): PRESSED, ord("q"): KEY_WAS_TRIGGERED, ord("f"): DOWN})
    assert cmd.requests == {"shield", "reset", "quit"}  # 'f' held from before: no new request
    assert keyboard_command({ord("f"): PRESSED}).requests == {"camera"}
    assert keyboard_command({ord("w"): PRESSED, ord("s"): PRESSED}).requests == frozenset()


def test_ramp_grows_while_held_and_drops_on_release() -> None:
    events = {KEY_CODES["up"]: DOWN}
    feed = iter([events] * 20 + [{}] + [events])
    device = KeyboardInput(client=-1, config=KeyboardConfig(ramp_seconds=0.1), dt=0.02, events=lambda: next(feed))
    levels = [float(device.poll().action[2]) for _ in range(22)]
    assert levels[:5] == pytest.approx([0.2, 0.4, 0.6, 0.8, 1.0])
    assert levels[5:20] == [1.0] * 15
    assert levels[20] == 0.0 and levels[21] == pytest.approx(0.2)
    no_ramp = KeyboardInput(client=-1, config=KeyboardConfig.load(None), dt=0.02, events=lambda: events)
    assert no_ramp.poll().action.tolist() == [0, 0, 1]


def test_keyboard_config_checks_its_range() -> None:
    with pytest.raises(ValueError, match="ramp_seconds"):
        KeyboardConfig(ramp_seconds=-1.0)
    assert KeyboardConfig.load(None).ramp_seconds == 0.0


def test_dead_zone() -> None:
    assert apply_dead_zone(0.05, 0.1) == 0.0
    assert apply_dead_zone(-0.1, 0.1) == 0.0
    assert apply_dead_zone(1.0, 0.1) == 1.0 and apply_dead_zone(-1.0, 0.1) == -1.0
    assert apply_dead_zone(0.55, 0.1) == pytest.approx(0.5)
    assert apply_dead_zone(-0.55, 0.1) == pytest.approx(-0.5)
    assert apply_dead_zone(0.1 + 1e-9, 0.1) == pytest.approx(0.0, abs=1e-8)  # continuous at the edge
    assert apply_dead_zone(1.3, 0.0) == 1.0
    with pytest.raises(ValueError, match="finite"):
        apply_dead_zone(float("nan"), 0.1)


def test_gamepad_axis_mapping_from_yaml() -> None:
    cfg = GamepadConfig.load(None)  # configs/input/gamepad.yaml
    axes = [0.0] * 6
    axes[cfg.axis_pitch] = -1.0  # right stick pushed forward reads -1
    axes[cfg.axis_roll] = 0.55
    axes[cfg.axis_vz] = -0.05  # inside the dead zone
    cmd = gamepad_command(axes, {cfg.button_shield, cfg.button_quit, 17}, cfg)
    assert cmd.action.tolist() == pytest.approx([0.0, 0.5, 1.0])
    assert cmd.requests == {"shield", "quit"}
    flipped = GamepadConfig.load({"invert_pitch": False, "axis_pitch": 4})
    axes[4] = -1.0
    assert gamepad_command(axes, (), flipped).action[2] == -1.0


def test_gamepad_config_errors() -> None:
    with pytest.raises(ValueError, match="must differ"):
        GamepadConfig.load({"axis_vz": 2, "axis_roll": 2})
    with pytest.raises(ValueError, match="dead_zone"):
        GamepadConfig.load({"dead_zone": 0.95})
    with pytest.raises(ValueError, match="unknown|nope"):
        GamepadConfig.load({"nope": 1})
    with pytest.raises(ValueError, match="has 2 axes"):
        gamepad_command([0.0, 0.0], (), GamepadConfig.load(None))


class FakeStick:
    """A joystick with pygame's reading methods (pygame cannot create a virtual joystick)."""

    def __init__(self) -> None:
        self.axes = [0.0] * 4
        self.buttons = [False] * 4

    def get_numaxes(self) -> int:
        return len(self.axes)

    def get_axis(self, i: int) -> float:
        return self.axes[i]

    def get_numbuttons(self) -> int:
        return len(self.buttons)

    def get_button(self, i: int) -> bool:
        return self.buttons[i]


def test_gamepad_input_reads_axes_and_button_presses() -> None:
    stick = FakeStick()
    pad = GamepadInput(GamepadConfig.load(None), joystick=stick)
    stick.axes[1] = -1.0  # left stick up: climb
    stick.buttons[0] = True
    first = pad.poll()
    assert first.action.tolist() == [1.0, 0.0, 0.0] and first.requests == {"shield"}
    assert pad.poll().requests == frozenset()  # still held: no new press
    stick.buttons[0] = False
    pad.poll()
    stick.buttons[0] = True
    assert pad.poll().requests == {"shield"}


def test_gamepad_through_pygame_dummy_driver_names_the_missing_pad() -> None:
    import pygame  # noqa: F401  (the [gamepad] extra; installed in CI)

    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_JOYSTICK_DEVICE", "/nonexistent")
    with pytest.raises(ValueError, match="no gamepad with index 5"):
        GamepadInput(GamepadConfig.load(None), index=5)


def test_key_help_lists_every_control() -> None:
    text = " ".join(key_help())
    for word in ("Up/Down", "Left/Right", "PgUp/PgDn", "h:", "r:", "f:", "q:"):
        assert word in text
    assert "dead zone 0.1" in " ".join(key_help("gamepad"))


def test_hud_lines_shielded() -> None:
    status = HudStatus(
        shield_on=True,
        intervened=True,
        fallback=False,
        delta_u_norm=0.1234,
        time_to_collision=0.84,
        clearance=0.5321,
        operator=(0.0, 0.0, 1.0),
        applied=(0.0, 0.0, -0.35),
        time=3.12,
        real_time_factor=0.5,
        help_lines=("help",),
    )
    lines = hud_lines(status)
    texts = [t for t, _ in lines]
    assert texts[0].startswith("SHIELD ON")
    assert texts[1] == "intervened YES   fallback no"
    assert texts[2] == "|du| 0.123   ttc 0.84 s   clearance 0.532 m"
    assert texts[3] == "operator vz +0.00 roll +0.00 pitch +1.00"
    assert texts[4] == "applied  vz +0.00 roll +0.00 pitch -0.35"
    assert texts[5] == "LIVE   t 3.12 s   real time x0.50"
    assert texts[-1] == "help"
    assert lines[5][1][0] > 0.8  # below the warning factor: red
    for _, colour in lines:
        assert len(colour) == 3 and all(0.0 <= c <= 1.0 for c in colour)


def test_hud_says_when_the_flight_is_live() -> None:
    def clock(phase: str) -> tuple[str, tuple[float, float, float]]:
        return hud_lines(HudStatus(shield_on=True, time=1.5, phase=phase))[5]

    waiting, live, ended = clock("waiting"), clock("live"), clock("ended")
    assert waiting[0].startswith("WAITING") and "keys pressed now are kept" in waiting[0]
    assert live[0] == "LIVE   t 1.50 s" and live[1][1] > 0.7  # green
    assert ended[0] == "ENDED   t 1.50 s" and ended[1] != live[1]
    with pytest.raises(ValueError, match="HudStatus.phase = 'flying': must be one of"):
        hud_lines(HudStatus(shield_on=True, phase="flying"))


def test_hud_lines_unshielded_and_no_prediction() -> None:
    texts = [t for t, _ in hud_lines(HudStatus(shield_on=False, clearance=1.0, message="COLLISION"))]
    assert texts[0].startswith("SHIELD OFF")
    assert texts[2] == "|du| -   ttc -   clearance 1.000 m"
    assert "COLLISION" in texts
    shielded = hud_lines(HudStatus(shield_on=True, time_to_collision=math.inf, clearance=2.0))
    assert "ttc -" in shielded[2][0]


def test_camera_basis_matches_pybullet() -> None:
    from aca_gym.envs._pybullet import connect_quietly
    from aca_gym.envs._pybullet import pybullet as p

    cid = connect_quietly(p.DIRECT)
    try:
        for yaw, pitch in ((0.0, -30.0), (-90.0, -20.0), (45.0, -60.0)):
            view = np.array(p.computeViewMatrixFromYawPitchRoll([0, 0, 0], 2, yaw, pitch, 0, 2, physicsClientId=cid))
            m = view.reshape(4, 4).T
            forward, right, up = camera_basis(yaw, pitch)
            assert forward == pytest.approx(-m[2, :3], abs=1e-6)
            assert right == pytest.approx(m[0, :3], abs=1e-6)
            assert up == pytest.approx(m[1, :3], abs=1e-6)
    finally:
        p.disconnect(physicsClientId=cid)


def test_chase_camera_stays_inside_the_room() -> None:
    forward, _, _ = camera_basis(-90.0, -20.0)  # looking toward +x
    assert chase_distance([3.0, 2.0, 1.0], forward, (6, 5, 3), 1.6) == 1.6
    d = chase_distance([0.8, 2.0, 1.0], forward, (6, 5, 3), 1.6)
    assert 0.8 - d * forward[0] == pytest.approx(0.05)
    assert chase_distance([0.1, 2.0, 1.0], forward, (6, 5, 3), 1.6) == 0.3
    rows = [hud_text_position((1.6, -90.0, -20.0, [3.0, 2.0, 1.0]), r) for r in range(3)]
    eye = np.array([3.0, 2.0, 1.0]) - 1.6 * forward
    assert all(float(np.dot(r - eye, forward)) == pytest.approx(0.5) for r in rows)  # in front of the eye
    assert rows[0][2] > rows[1][2] > rows[2][2]  # top to bottom
