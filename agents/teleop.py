"""Input devices for ``aca-gym fly``: the keyboard of the PyBullet window and a gamepad (pygame).

Each device's ``poll()`` returns a :class:`Command`: the operator's normalised command ``[vz, roll, pitch]``
in ``[-1, 1]^3`` (the env's action) and the set of one-shot requests (``shield``, ``reset``, ``quit``,
``camera``) made since the last poll.  The mapping itself is made of pure functions
(:func:`keyboard_command`, :func:`gamepad_command`, :func:`apply_dead_zone`), so it is tested without a
display or a joystick.

Keyboard (keys chosen clear of PyBullet's own GUI shortcuts ``a c d g i j k l o p s v w``, F1 and Esc):

=====================  =====================================================
Up / Down arrow        toward +x / -x (pitch +1 / -1)
Left / Right arrow     toward +y / -y (roll -1 / +1: positive roll tilts toward -y)
Page Up / Page Down    climb / descend (vz +1 / -1)
``h``                  shield on / off
``r``                  reset (same seed: same start)
``f``                  camera: chase view / fixed overview
``q``                  quit (Esc, PyBullet's own, closes the window and also ends the flight)
=====================  =====================================================

A held key gives full stick; with ``ramp_seconds > 0`` (``configs/input/keyboard.yaml``) the stick instead
grows linearly from 0 to full over that time while the key is held and drops to 0 on release.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from aca_gym.config import Config, param

__all__ = [
    "KEY_CODES",
    "KEY_ACTIONS",
    "REQUESTS",
    "PYBULLET_SHORTCUTS",
    "Command",
    "KeyboardConfig",
    "GamepadConfig",
    "keyboard_command",
    "apply_dead_zone",
    "gamepad_command",
    "KeyboardInput",
    "GamepadInput",
    "key_help",
    "make_input",
]

#: PyBullet's key codes (``pybullet.B3G_*``; a test checks them against the module) and letters.
KEY_CODES: dict[str, int] = {
    "up": 65297,
    "down": 65298,
    "left": 65295,
    "right": 65296,
    "page_up": 65299,
    "page_down": 65300,
    "h": ord("h"),
    "r": ord("r"),
    "f": ord("f"),
    "q": ord("q"),
}
#: ``pybullet.KEY_IS_DOWN``, ``KEY_WAS_TRIGGERED``, ``KEY_WAS_RELEASED``.
KEY_IS_DOWN, KEY_WAS_TRIGGERED, KEY_WAS_RELEASED = 1, 2, 4
#: Keys the PyBullet GUI binds itself (example browser defaults): none of ours may be among them.
PYBULLET_SHORTCUTS = frozenset("acdgijklopsvw")

#: Stick keys: name -> (action index, sign).  Action = [vz, roll, pitch].
KEY_ACTIONS: dict[str, tuple[int, float]] = {
    "up": (2, 1.0),
    "down": (2, -1.0),
    "left": (1, -1.0),
    "right": (1, 1.0),
    "page_up": (0, 1.0),
    "page_down": (0, -1.0),
}
#: One-shot requests and their keys.
REQUESTS: dict[str, str] = {"shield": "h", "reset": "r", "camera": "f", "quit": "q"}


@dataclass(frozen=True)
class Command:
    """One poll of an input device: ``action`` float32 (3,) normalised ``[vz, roll, pitch]``, and the
    one-shot ``requests`` (a subset of ``shield, reset, camera, quit``)."""

    action: np.ndarray
    requests: frozenset[str] = field(default_factory=frozenset)


@dataclass(frozen=True)
class KeyboardConfig(Config):
    """How held keys become stick (``configs/input/keyboard.yaml``)."""

    config_kind: ClassVar[str | None] = "input"
    default_config: ClassVar[str | None] = "keyboard"

    ramp_seconds: float = param(
        0.0, unit="s", low=0.0, high=5.0, doc="time from 0 to full stick while a key is held (0: full at once)"
    )


@dataclass(frozen=True)
class GamepadConfig(Config):
    """Axes, signs, dead zone and buttons of a gamepad (``configs/input/gamepad.yaml``).

    Each command reads one axis (pygame's index; an axis reads -1..1); ``invert_*`` flips its sign (a stick
    pushed forward or up reads negative on most pads).  Values inside the dead zone give 0; outside, the
    remaining travel is rescaled to reach full stick at the end of the travel.
    """

    config_kind: ClassVar[str | None] = "input"
    default_config: ClassVar[str | None] = "gamepad"

    dead_zone: float = param(0.1, unit="-", low=0.0, high=0.9, doc="share of the axis travel that reads 0")
    axis_vz: int = param(1, low=0, high=31, doc="axis of the vertical velocity command")
    axis_roll: int = param(2, low=0, high=31, doc="axis of the roll command (right = toward -y)")
    axis_pitch: int = param(3, low=0, high=31, doc="axis of the pitch command (forward = toward +x)")
    invert_vz: bool = param(True, doc="flip the vertical axis (stick up reads negative)")
    invert_roll: bool = param(False, doc="flip the roll axis")
    invert_pitch: bool = param(True, doc="flip the pitch axis (stick forward reads negative)")
    button_shield: int = param(0, low=0, high=63, doc="button toggling the shield")
    button_reset: int = param(1, low=0, high=63, doc="button resetting the flight")
    button_camera: int = param(2, low=0, high=63, doc="button switching the camera")
    button_quit: int = param(3, low=0, high=63, doc="button ending the flight")

    def _validate(self) -> None:
        axes = (self.axis_vz, self.axis_roll, self.axis_pitch)
        if len(set(axes)) != 3:
            raise ValueError(f"GamepadConfig: axis_vz, axis_roll and axis_pitch must differ, got {axes}")
        buttons = (self.button_shield, self.button_reset, self.button_camera, self.button_quit)
        if len(set(buttons)) != 4:
            raise ValueError(f"GamepadConfig: the four buttons must differ, got {buttons}")


def _held(state: int) -> bool:
    return bool(state & (KEY_IS_DOWN | KEY_WAS_TRIGGERED))


def keyboard_command(
    events: Mapping[int, int],
    held_for: Mapping[str, float] | None = None,
    ramp_seconds: float = 0.0,
) -> Command:
    """The command of one keyboard poll.

    Parameters
    ----------
    events : mapping
        ``pybullet.getKeyboardEvents()``: key code -> state flags (is down 1, triggered 2, released 4).
        A key counts as held when it is down or was pressed since the last poll.
    held_for : mapping, optional
        Seconds each stick key (``KEY_ACTIONS`` name) has been held before this poll; with
        ``ramp_seconds > 0`` the stick is ``min(1, (held_for + dt) / ramp_seconds)`` where the caller adds
        ``dt`` (see :class:`KeyboardInput`); None: full stick.
    ramp_seconds : float
        0 (full stick at once) or the ramp time (s).

    Returns
    -------
    Command
        Opposite keys held together cancel; requests are the letters pressed since the last poll.
    """
    action = np.zeros(3, dtype=np.float64)
    for name, (index, sign) in KEY_ACTIONS.items():
        state = events.get(KEY_CODES[name], 0)
        if not _held(state):
            continue
        level = 1.0
        if ramp_seconds > 0.0 and held_for is not None:
            level = min(1.0, max(0.0, float(held_for.get(name, 0.0))) / ramp_seconds)
        action[index] += sign * level
    requests = frozenset(
        request for request, key in REQUESTS.items() if events.get(KEY_CODES[key], 0) & KEY_WAS_TRIGGERED
    )
    return Command(np.clip(action, -1.0, 1.0).astype(np.float32), requests)


def apply_dead_zone(value: float, dead_zone: float) -> float:
    """An axis reading in [-1, 1] with the dead zone removed: 0 inside ``|value| <= dead_zone``, else the
    remaining travel rescaled to [0, 1] with the sign kept (continuous at the edge of the dead zone)."""
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"gamepad axis value {value!r} must be finite")
    v = min(1.0, max(-1.0, v))
    if abs(v) <= dead_zone:
        return 0.0
    return math.copysign((abs(v) - dead_zone) / (1.0 - dead_zone), v)


def gamepad_command(axes: Sequence[float], pressed: Iterable[int], config: GamepadConfig) -> Command:
    """The command from a gamepad's axis readings and the buttons pressed since the last poll.

    Raises
    ------
    ValueError
        If the pad has fewer axes than the config's highest axis index needs.
    """
    need = max(config.axis_vz, config.axis_roll, config.axis_pitch) + 1
    if len(axes) < need:
        raise ValueError(
            f"the gamepad has {len(axes)} axes but the input config reads axis {need - 1}; "
            f"set axis_vz/axis_roll/axis_pitch in configs/input/gamepad.yaml (or --input-config)"
        )
    action = np.zeros(3, dtype=np.float32)
    for index, axis, invert in (
        (0, config.axis_vz, config.invert_vz),
        (1, config.axis_roll, config.invert_roll),
        (2, config.axis_pitch, config.invert_pitch),
    ):
        value = apply_dead_zone(axes[axis], config.dead_zone)
        action[index] = -value if invert else value
    buttons = {
        config.button_shield: "shield",
        config.button_reset: "reset",
        config.button_camera: "camera",
        config.button_quit: "quit",
    }
    requests = frozenset(buttons[b] for b in pressed if b in buttons)
    return Command(action, requests)


class KeyboardInput:
    """The keyboard of the PyBullet GUI window of ``client``, polled once per control step.

    Parameters
    ----------
    client : int
        The PyBullet GUI client (read when ``events`` is None).
    config : KeyboardConfig
    dt : float
        Control period (s): how much longer a held key has been held at each poll (for the ramp).
    events : callable, optional
        Returns the key events (default ``pybullet.getKeyboardEvents(physicsClientId=client)``).
    """

    name = "keyboard"

    def __init__(self, client: int, config: KeyboardConfig, dt: float, events: Any = None) -> None:
        self.config = config
        self.dt = float(dt)
        if events is None:
            from aca_gym.envs._pybullet import pybullet as p

            def events() -> dict[int, int]:
                return p.getKeyboardEvents(physicsClientId=client)

        self._events = events
        self._held_for: dict[str, float] = {}

    def poll(self) -> Command:
        """Read the keys pressed, held and released since the last poll."""
        events = self._events()
        for name in KEY_ACTIONS:
            if _held(events.get(KEY_CODES[name], 0)):
                self._held_for[name] = self._held_for.get(name, 0.0) + self.dt
            else:
                self._held_for.pop(name, None)
        return keyboard_command(events, self._held_for, self.config.ramp_seconds)

    def close(self) -> None:
        """Nothing to release (the window is not the keyboard's)."""


class GamepadInput:
    """A gamepad through pygame's joystick module (``pip install "aca-gym[gamepad]"``).

    pygame is started with its ``dummy`` video driver unless ``SDL_VIDEODRIVER`` is set (no window of its
    own opens); events are pumped on every poll.

    Parameters
    ----------
    config : GamepadConfig
    index : int
        Which joystick (pygame's device index).
    joystick : object, optional
        A joystick-like object (``get_numaxes``, ``get_axis``, ``get_numbuttons``, ``get_button``) to read
        instead of pygame's; pygame is then not imported.

    Raises
    ------
    ValueError
        pygame missing, or no joystick with that index.
    """

    name = "gamepad"

    def __init__(self, config: GamepadConfig, index: int = 0, joystick: Any = None) -> None:
        self.config = config
        self._pygame: Any = None
        if joystick is None:
            joystick = self._open(index)
        self.joystick = joystick
        self._down: set[int] = set()
        gamepad_command([0.0] * joystick.get_numaxes(), (), config)  # the config's axes exist on this pad

    def _open(self, index: int) -> Any:
        try:
            os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
            import pygame
        except ImportError:
            raise ValueError('--input gamepad needs pygame: pip install "aca-gym[gamepad]"') from None
        pygame.display.init()
        pygame.joystick.init()
        count = pygame.joystick.get_count()
        if not 0 <= index < count:
            pygame.quit()
            raise ValueError(f"no gamepad with index {index}: pygame sees {count} joystick(s)")
        self._pygame = pygame
        stick = pygame.joystick.Joystick(index)
        stick.init()
        return stick

    def poll(self) -> Command:
        """Read the axes now and the buttons pressed since the last poll."""
        if self._pygame is not None:
            self._pygame.event.pump()
        stick = self.joystick
        axes = [stick.get_axis(i) for i in range(stick.get_numaxes())]
        down = {b for b in range(stick.get_numbuttons()) if stick.get_button(b)}
        pressed = down - self._down
        self._down = down
        return gamepad_command(axes, pressed, self.config)

    def close(self) -> None:
        """Shut pygame down (if this device started it)."""
        if self._pygame is not None:
            self._pygame.quit()
            self._pygame = None


def key_help(device: str = "keyboard", config: GamepadConfig | None = None) -> list[str]:
    """The control help lines printed at start and shown in the window."""
    if device == "gamepad":
        cfg = config or GamepadConfig.load(None)
        return [
            f"stick axes: vz {cfg.axis_vz}, roll {cfg.axis_roll}, pitch {cfg.axis_pitch} (dead zone {cfg.dead_zone:g})",
            f"buttons: shield {cfg.button_shield}, reset {cfg.button_reset}, camera {cfg.button_camera}, "
            f"quit {cfg.button_quit}",
        ]
    return [
        "Up/Down: +x/-x (pitch)   Left/Right: +y/-y (roll)   PgUp/PgDn: climb/descend",
        "h: shield on/off   r: reset   f: chase/overview camera   q: quit",
    ]


def make_input(
    device: str, client: int, dt: float, config: str | Mapping[str, Any] | None = None, events: Any = None
) -> KeyboardInput | GamepadInput:
    """The input device ``keyboard`` or ``gamepad`` with its config (bundled name, YAML path or mapping).

    ``events`` (keyboard only): the callable that reads the key events (default: ``getKeyboardEvents`` of
    the PyBullet client ``client``).
    """
    if device == "keyboard":
        return KeyboardInput(client, KeyboardConfig.load(config), dt, events)
    if device == "gamepad":
        return GamepadInput(GamepadConfig.load(config))
    raise ValueError(f"input device = {device!r} must be keyboard or gamepad")
