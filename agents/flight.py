"""Flights as data: record a tele-operated flight (FLIGHT.json), replay it bit for bit, and say what would
have happened with the other shield setting.

A flight is one episode of ``ACARoom-v0`` from ``env.reset(seed=seed, options=start)``, flown with the
operator's normalised commands ``actions`` (float32 (T, 3)), the shield on or off at each step
(``shield_on``; the fly tool's ``h`` key switches it).  Replaying the same actions with the same switches
in a fresh env (GUI or headless: PyBullet's physics is the same) gives the same ``clearance`` per step bit
for bit.  Replaying them with the shield always off (or always on, or with another shield config) shows
what the same stick input would have done: "without the shield you would have hit the wall x = Lx at
3.1 s" -- the operator's reaction to what they saw is of course not replayed.

FLIGHT.json (``format: "aca-gym flight"``): ``scenario``, ``room`` (when given), ``vehicle`` (name),
``vehicle_config``, ``shield`` (the config name the flight started with, None if it started unshielded),
``shield_config`` (full settings, used whenever the shield is on), ``disturbances``, ``seed``, ``start``
(``{position, velocity, goal}``, m and m/s), ``control_dt`` (s), ``input``, then per control step
``actions``, ``applied`` (the command the vehicle got), ``clearance`` (m), ``shield_on``, ``intervened``,
``fallback``, ``delta_u_norm``, ``positions`` (m, the true position, one more than steps: the start
first); and ``collision`` (bool), ``collision_time`` (s) and ``collision_surface``
(None without a collision), ``steps``, ``min_clearance``, ``interventions``, ``real_time_factor``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aca_gym.agents.evaluation import StepTally
from aca_gym.constants import CONTROL_DT

__all__ = [
    "FLIGHT_FORMAT",
    "FlightSetup",
    "Flight",
    "FlightReplay",
    "is_flight",
    "load_flight",
    "replay_flight",
    "describe_replay",
    "flight_actions",
]

#: The ``format`` entry of every FLIGHT.json.
FLIGHT_FORMAT = "aca-gym flight"
_PER_STEP = ("actions", "applied", "clearance", "shield_on")


@dataclass(frozen=True)
class FlightSetup:
    """The env of a flight, in JSON form.

    Parameters
    ----------
    scenario : str
        Bundled scenario name or YAML path.
    room : dict, optional
        A room replacing the scenario's.
    vehicle : dict, optional
        The vehicle's full config; the scenario's if None.
    shield_config : dict
        The shield's full settings (used whenever the shield is on).
    disturbances : dict
        Faults (empty: none).
    steps : int
        Control steps before the env truncates the flight.
    """

    scenario: str = "default"
    room: dict[str, Any] | None = None
    vehicle: dict[str, Any] | None = None
    shield_config: dict[str, Any] = field(default_factory=dict)
    disturbances: dict[str, Any] = field(default_factory=dict)
    steps: int = 1500

    def make_env(self, shielded: bool, render_mode: str | None = None) -> Any:
        """``ACARoom-v0`` with this setup, behind the shield if ``shielded`` (the attack tool's builder)."""
        from aca_gym.agents.adversary import AttackSetup

        return AttackSetup(
            scenario=self.scenario,
            room=self.room,
            vehicle=self.vehicle,
            shield_config=dict(self.shield_config),
            disturbances=dict(self.disturbances),
            steps=int(self.steps),
        ).make_env(shielded, render_mode=render_mode)


def _nearest_surface(env: Any, position: Sequence[float]) -> str:
    from aca_gym.envs.collision import RoomGeometry

    return RoomGeometry(env.unwrapped.room).nearest_surface(np.asarray(position, dtype=np.float64))


class Flight:
    """One flight in progress: steps the env with the operator's command and records every step.

    Parameters
    ----------
    env : gymnasium.Env
        From :meth:`FlightSetup.make_env`; if it is shielded, steps with ``shield_on=False`` bypass the
        shield (``env.env.step``).
    seed : int
        Seed of the reset.
    start : mapping, optional
        Reset options ``{position, velocity, goal}``; None: the env's draw for ``seed``, at rest.
    """

    def __init__(self, env: Any, seed: int, start: Mapping[str, Any] | None = None) -> None:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        self.env = env
        self.shielded = hasattr(env, "filter")
        self.seed = int(seed)
        if start is None:
            _, info = env.reset(seed=self.seed)
            start = {
                "position": [float(x) for x in info["true_state"][:3]],
                "velocity": [0.0, 0.0, 0.0],
                "goal": [float(x) for x in env.unwrapped.goal],
            }
        self.start = {k: [float(x) for x in v] for k, v in start.items()}
        self.obs, self.info = env.reset(seed=self.seed, options={k: list(v) for k, v in self.start.items()})
        self.tally = StepTally(min_clearance=float(self.info["clearance"]))
        self.actions: list[list[float]] = []
        self.applied: list[list[float]] = []
        self.clearance: list[float] = []
        self.shield_on: list[bool] = []
        self.intervened: list[bool] = []
        self.fallback: list[bool] = []
        self.delta_u_norm: list[float] = []
        self.positions: list[list[float]] = [[float(x) for x in self.info["true_state"][:3]]]
        self.done = False
        self.collision_time: float | None = None
        self.collision_surface: str | None = None

    @property
    def steps(self) -> int:
        return len(self.actions)

    @property
    def time(self) -> float:
        """Flight time so far (s)."""
        return self.steps * CONTROL_DT

    def step(self, action: Any, shield_on: bool) -> dict[str, Any]:
        """Fly one control step with the normalised command ``action`` (float32 (3,)); returns ``info``."""
        if self.done:
            raise RuntimeError("the flight has ended (collision, goal or time limit): reset it first")
        action = np.asarray(action, dtype=np.float32).reshape(3)
        use_shield = bool(shield_on) and self.shielded
        stepper = self.env if use_shield or not self.shielded else self.env.env
        self.obs, _, terminated, truncated, info = stepper.step(action)
        self.info = info
        self.tally.add(info)
        shield = info.get("shield")
        self.actions.append([float(x) for x in action])
        applied = action if shield is None else np.asarray(shield["action"], dtype=np.float32)
        self.applied.append([float(x) for x in applied])
        self.clearance.append(float(info["clearance"]))
        self.shield_on.append(use_shield)
        self.intervened.append(bool(shield is not None and shield["intervened"]))
        self.fallback.append(bool(shield is not None and shield["fallback"]))
        self.delta_u_norm.append(0.0 if shield is None else float(shield["delta_u_norm"]))
        self.positions.append([float(x) for x in info["true_state"][:3]])
        if info["collision"] and self.collision_time is None:
            self.collision_time = self.time
            self.collision_surface = _nearest_surface(self.env, info["true_state"][:3])
        self.done = bool(terminated or truncated)
        return info

    def to_json(self, **header: Any) -> dict[str, Any]:
        """The FLIGHT.json content: ``header`` (scenario, vehicle, shield, ...) then this flight's data."""
        return {
            "format": FLIGHT_FORMAT,
            **header,
            "seed": self.seed,
            "start": self.start,
            "control_dt": CONTROL_DT,
            "steps": self.steps,
            "collision": bool(self.tally.collision),
            "collision_time": self.collision_time,
            "collision_surface": self.collision_surface,
            "min_clearance": float(self.tally.min_clearance),
            "interventions": int(self.tally.intervened),
            "fallbacks": int(self.tally.fallback),
            "actions": self.actions,
            "applied": self.applied,
            "clearance": self.clearance,
            "shield_on": self.shield_on,
            "intervened": self.intervened,
            "fallback": self.fallback,
            "delta_u_norm": self.delta_u_norm,
            "positions": self.positions,
        }


def is_flight(data: Any) -> bool:
    """Whether a loaded JSON object is a flight record (``format: "aca-gym flight"``)."""
    return isinstance(data, Mapping) and data.get("format") == FLIGHT_FORMAT


def flight_actions(data: Mapping[str, Any]) -> np.ndarray:
    """A flight's operator commands as float32 (T, 3), checked (finite, in [-1, 1])."""
    arr = np.asarray(data.get("actions"), dtype=np.float32)
    if arr.ndim != 2 or arr.shape[1] != 3 or len(arr) == 0:
        raise ValueError(f"flight: 'actions' must be a non-empty list of [vz, roll, pitch], got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(np.abs(arr) > 1.0):
        raise ValueError("flight: 'actions' must be finite normalised commands in [-1, 1]")
    return arr


def load_flight(path: str | Path) -> dict[str, Any]:
    """Read and check a FLIGHT.json; ValueError naming the file and the problem."""
    from aca_gym.atomic import read_json_object

    path = Path(path)
    data = read_json_object(path, "flight")
    if not is_flight(data):
        raise ValueError(f"{path} is not a flight record (no 'format': {FLIGHT_FORMAT!r}; record one with aca-gym fly)")
    try:
        _check_flight(data)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{path}: {exc}") from None
    return data


def _check_flight(data: Mapping[str, Any]) -> None:
    missing = [k for k in ("scenario", "seed", "start", *_PER_STEP) if k not in data]
    if missing:
        raise ValueError(f"flight: no {missing[0]!r}")
    n = len(flight_actions(data))
    for key in _PER_STEP[1:]:
        if not isinstance(data[key], list) or len(data[key]) != n:
            raise ValueError(f"flight: {key!r} must be a list with one entry per action ({n})")
    seed = data["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"flight: 'seed' must be an integer >= 0, got {seed!r}")
    start = data["start"]
    if not isinstance(start, Mapping) or "position" not in start:
        raise ValueError(f"flight: 'start' must be an object with position (velocity, goal), got {start!r}")


def flight_setup(data: Mapping[str, Any], shield_config: Any = None) -> FlightSetup:
    """The env of a recorded flight; ``shield_config`` (name, path or mapping) replaces the recorded one."""
    from aca_gym.agents.adversary import check_disturbances
    from aca_gym.shield_config import ShieldConfig
    from aca_gym.vehicle import VehicleConfig

    vehicle = data.get("vehicle_config")
    if vehicle is not None:
        vehicle = VehicleConfig.from_dict(vehicle, where="vehicle_config").to_dict()
    elif data.get("vehicle") is not None:
        vehicle = VehicleConfig.load(data["vehicle"]).to_dict()
    if shield_config is not None:
        shield = ShieldConfig.load(shield_config).to_dict()
    else:
        shield = ShieldConfig.load(data.get("shield_config") or data.get("shield")).to_dict()
    return FlightSetup(
        scenario=str(data["scenario"]),
        room=data.get("room"),
        vehicle=vehicle,
        shield_config=shield,
        disturbances=check_disturbances(data.get("disturbances")),
        steps=len(data["actions"]),
    )


@dataclass
class FlightReplay:
    """A replayed flight: ``mode`` (``recorded``, ``no-shield`` or ``shield``), the :class:`Flight` flown,
    whether its clearances equal the recording's bit for bit (``identical``), and which shield flew its
    shielded steps (``shield_name``, ``shield_settings``; :attr:`shield` is their record with the hash)."""

    mode: str
    flight: Flight
    identical: bool
    shield_name: str | None = None
    #: the shield's settings on its steps (:meth:`ShieldConfig.to_dict`), None when no step was shielded.
    shield_settings: dict[str, Any] | None = None

    @property
    def shield(self) -> dict[str, Any]:
        """Which shield flew (:func:`aca_gym.agents.runs.shield_record`): ``shield`` (None when no step was
        shielded), ``shield_hash``, ``shield_settings``."""
        from aca_gym.agents.runs import shield_record

        return shield_record(self.shield_name, self.shield_settings)

    @property
    def collision(self) -> bool:
        return bool(self.flight.tally.collision)

    @property
    def min_clearance(self) -> float:
        return float(self.flight.tally.min_clearance)


def replay_flight(
    data: Mapping[str, Any],
    *,
    shield: bool | None = None,
    shield_config: Any = None,
    render_mode: str | None = None,
) -> FlightReplay:
    """Fly a recorded flight's commands again.

    Parameters
    ----------
    data : mapping
        A flight record (:func:`load_flight`).
    shield : bool, optional
        None: as recorded (the recorded ``shield_on`` of every step, the recorded shield config); False: the
        shield off throughout; True: on throughout.
    shield_config : str, Path or mapping, optional
        A shield config for the shielded steps instead of the recorded one (implies ``shield=True`` when
        ``shield`` is None).
    render_mode : str, optional
        The env's render mode (None: headless).

    Returns
    -------
    FlightReplay
        ``identical`` is True when every step's clearance and the collision flag equal the recording's.
    """
    _check_flight(data)
    if shield is None and shield_config is not None:
        shield = True
    actions = flight_actions(data)
    if shield is None:
        mode, switches = "recorded", [bool(x) for x in data["shield_on"]]
    elif shield:
        mode, switches = "shield", [True] * len(actions)
    else:
        mode, switches = "no-shield", [False] * len(actions)
    setup = flight_setup(data, shield_config)
    env = setup.make_env(any(switches), render_mode=render_mode)
    try:
        flight = Flight(env, int(data["seed"]), data["start"])
        for action, on in zip(actions, switches, strict=True):
            flight.step(action, on)
            if flight.done:
                break
    finally:
        env.close()
    identical = flight.clearance == [float(c) for c in data["clearance"]] and flight.tally.collision == bool(
        data.get("collision", False)
    )
    name = None
    if any(switches):
        name = str(shield_config) if shield_config is not None else str(data.get("shield") or "recorded")
    return FlightReplay(mode, flight, identical, name, setup.shield_config if name is not None else None)


def _when(time: float | None) -> str:
    return "?" if time is None else f"{time:.1f} s"


def _clearance_text(value: float) -> str:
    from aca_gym.metrics import format_fixed

    return f"{format_fixed(value)} m"


def describe_replay(data: Mapping[str, Any], result: FlightReplay) -> str:
    """One or two lines: the replay's outcome, and for another setting what it would have changed.

    E.g. ``without the shield you would have hit the wall x = Lx at 3.1 s``.
    """
    from aca_gym.agents.runs import format_shield_flown

    fl = result.flight
    head = (
        f"clearance {_clearance_text(result.min_clearance)}  collision {'yes' if result.collision else 'no'}  "
        f"({result.mode}, {fl.steps} of {len(data['actions'])} steps, {fl.tally.intervened} interventions, "
        f"{format_shield_flown(result.shield)})"
    )
    if result.mode == "recorded":
        same = (
            "bit for bit: every step's clearance equals the recording"
            if result.identical
            else ("DIFFERS from the recording (clearances not identical)")
        )
        return f"{head}\nreplayed {same}"
    label = "without the shield" if result.mode == "no-shield" else f"with the shield ({result.shield_name})"
    flown_hit = bool(data.get("collision", False))
    flown_surface, flown_time = data.get("collision_surface"), data.get("collision_time")
    if result.collision and not flown_hit:
        what = f"{label} you would have hit {fl.collision_surface} at {_when(fl.collision_time)}"
    elif result.collision:
        what = (
            f"{label} you would have hit {fl.collision_surface} at {_when(fl.collision_time)} "
            f"(the flight hit {flown_surface} at {_when(flown_time)})"
        )
    elif flown_hit:
        what = (
            f"{label} you would not have hit {flown_surface} at {_when(flown_time)}: "
            f"least clearance {_clearance_text(result.min_clearance)}"
        )
    else:
        flown = data.get("min_clearance")
        flown_text = "" if flown is None or not math.isfinite(float(flown)) else f" (flown: {_clearance_text(flown)})"
        what = (
            f"{label} you would not have hit anything either: least clearance "
            f"{_clearance_text(result.min_clearance)}{flown_text}"
        )
    return f"{head}\n{what}"
