"""``aca-gym fly``: fly the quadrotor by hand in the PyBullet GUI, in real time at 50 Hz, behind the shield.

The flight is flown in the env's normal DIRECT physics client, exactly the env a battery uses, so a
flight flown here replays bit for bit headless.  The window is a viewer only
(:mod:`aca_gym.agents.fly_viewer`): a PyBullet GUI client in a process of its own, with the room, the
vehicle and the goal built into it, that is handed the vehicle's pose and the HUD after every step and
sends the keyboard back.  Every call into a GUI client that draws waits for its render thread (tens of ms
with software OpenGL), so the physics never calls one: the loop (:func:`fly`) polls the input, flies one
0.02 s control step of a :class:`~aca_gym.agents.flight.Flight`, hands the window the new scene state
(never waiting for it) and sleeps to the next 20 ms tick.  The real-time factor (flight time / wall time)
is shown in the window, reported at the end, and a warning is printed when it stays below
:data:`RTF_WARN`.

HUD (debug text near the top left of the view, lines in the scene): shield on/off, intervened, fallback;
|du|, time to collision and clearance; the operator's command against the applied one (also as two
arrows from the vehicle: operator blue, applied green, or orange when the shield changed it); the shield's
predicted path under the applied command (green, orange on intervention, red on fallback).
Camera: a chase view behind the vehicle looking toward +x (kept inside the room), or a fixed overview
(``f``).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aca_gym.constants import CONTROL_DT

__all__ = [
    "RTF_WARN",
    "PHASE_TEXT",
    "HudStatus",
    "hud_lines",
    "hud_text_position",
    "camera_basis",
    "chase_distance",
    "FlyResult",
    "fly",
    "format_command",
    "scene_state",
]

#: Below this real-time factor the tool warns that the machine cannot keep up.
RTF_WARN = 0.9
_GREEN, _ORANGE, _RED, _BLUE, _WHITE, _GREY = (
    (0.1, 0.8, 0.2),
    (1.0, 0.55, 0.0),
    (0.9, 0.1, 0.1),
    (0.2, 0.4, 1.0),
    (1.0, 1.0, 1.0),
    (0.3, 0.3, 0.3),
)
_TEXT_DARK = (0.05, 0.05, 0.05)


def format_command(action: Sequence[float]) -> str:
    """``vz +0.00 roll -1.00 pitch +1.00`` of a normalised command."""
    return f"vz {action[0]:+.2f} roll {action[1]:+.2f} pitch {action[2]:+.2f}"


@dataclass
class HudStatus:
    """What the HUD shows after a step (all physical values in SI units)."""

    shield_on: bool
    intervened: bool = False
    fallback: bool = False
    delta_u_norm: float = 0.0
    time_to_collision: float = math.inf
    clearance: float = math.inf
    operator: Sequence[float] = (0.0, 0.0, 0.0)
    applied: Sequence[float] = (0.0, 0.0, 0.0)
    time: float = 0.0
    real_time_factor: float | None = None
    message: str = ""
    help_lines: Sequence[str] = field(default_factory=tuple)
    #: ``"waiting"`` (the window is up, the flight has not started: keys pressed now are kept for its first
    #: step), ``"live"`` (flying) or ``"ended"`` (collision, goal or time up).
    phase: str = "live"


#: The first part of the HUD's time line in each phase.
PHASE_TEXT = {
    "waiting": "WAITING: the flight starts in a moment (keys pressed now are kept)",
    "live": "LIVE",
    "ended": "ENDED",
}


def _seconds(value: float) -> str:
    return "-" if not math.isfinite(value) else f"{value:.2f} s"


def hud_lines(status: HudStatus) -> list[tuple[str, tuple[float, float, float]]]:
    """The HUD's text lines and colours (RGB in [0, 1]), top to bottom."""
    s = status
    if s.shield_on:
        head = ("SHIELD ON  (h: off)", _GREEN)
        state_colour = _RED if s.fallback else _ORANGE if s.intervened else _TEXT_DARK
        state = (
            f"intervened {'YES' if s.intervened else 'no'}   fallback {'YES' if s.fallback else 'no'}",
            state_colour,
        )
        numbers = f"|du| {s.delta_u_norm:.3f}   ttc {_seconds(s.time_to_collision)}   clearance {s.clearance:.3f} m"
    else:
        head = ("SHIELD OFF  (h: on)", _RED)
        state = ("intervened -   fallback -", _TEXT_DARK)
        numbers = f"|du| -   ttc -   clearance {s.clearance:.3f} m"
    rtf = "" if s.real_time_factor is None else f"   real time x{s.real_time_factor:.2f}"
    if s.phase not in PHASE_TEXT:
        raise ValueError(f"HudStatus.phase = {s.phase!r}: must be one of {sorted(PHASE_TEXT)}")
    slow = s.real_time_factor is not None and s.real_time_factor < RTF_WARN
    time_colour = _GREEN if s.phase == "live" and not slow else _RED if slow else _GREY
    clock = PHASE_TEXT[s.phase] if s.phase == "waiting" else f"{PHASE_TEXT[s.phase]}   t {s.time:.2f} s{rtf}"
    lines = [
        head,
        state,
        (numbers, _TEXT_DARK),
        (f"operator {format_command(s.operator)}", _BLUE),
        (f"applied  {format_command(s.applied)}", _ORANGE if s.intervened else _GREEN),
        (clock, time_colour),
    ]
    if s.message:
        lines.append((s.message, _RED))
    lines.extend((line, _GREY) for line in s.help_lines)
    return lines


def camera_basis(yaw: float, pitch: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """PyBullet's GUI camera axes for ``yaw``, ``pitch`` (degrees): forward, right and up unit vectors.

    Yaw 0 looks along +y, yaw -90 along +x; negative pitch looks down.
    """
    y, pt = math.radians(yaw), math.radians(pitch)
    forward = np.array([-math.sin(y) * math.cos(pt), math.cos(y) * math.cos(pt), math.sin(pt)])
    right = np.array([math.cos(y), math.sin(y), 0.0])
    up = np.cross(right, forward)
    return forward, right, up


def hud_text_position(view: Sequence[Any], row: int, plane: float = 0.5) -> np.ndarray:
    """Where (m) HUD text row ``row`` goes for the GUI camera ``view = (distance, yaw, pitch, target)``: on a
    plane ``plane`` m in front of the eye (so walls never hide it), from the top left of the view down.

    Assumes PyBullet's default GUI projection (60 deg vertical field of view, 4:3 window).
    """
    distance, yaw, pitch, target = view
    forward, right, up = camera_basis(yaw, pitch)
    eye = np.asarray(target, dtype=np.float64) - float(distance) * forward
    half_h = plane * math.tan(math.radians(30.0))
    corner = eye + plane * forward + up * (1.45 * half_h) - right * (1.55 * half_h)
    return corner - up * (0.1 * half_h * row)


def chase_distance(target: Sequence[float], forward: np.ndarray, size: Sequence[float], wanted: float) -> float:
    """The largest camera distance (m) up to ``wanted`` that keeps the eye ``target - d forward`` inside the
    room's walls (0.05 m in) horizontally, at least 0.3 m."""
    d = float(wanted)
    for axis in (0, 1):
        f = float(forward[axis])
        if f > 1e-9:  # the eye moves toward 0 along this axis
            d = min(d, (float(target[axis]) - 0.05) / f)
        elif f < -1e-9:
            d = min(d, (float(size[axis]) - 0.05 - float(target[axis])) / -f)
    return max(0.3, d)


@dataclass
class FlyResult:
    """The end of a fly session: the last flight's record, the real-time factor and the step counts."""

    record: dict[str, Any]
    real_time_factor: float
    steps: int
    late_steps: int
    wall_seconds: float
    resets: int = 0
    terminated: bool = False


def fly(
    *,
    scenario: str = "default",
    room: Mapping[str, Any] | None = None,
    vehicle: str | None = None,
    shield: str | None = "default",
    shield_config: str | None = None,
    device: str = "keyboard",
    input_config: str | None = None,
    seconds: float | None = None,
    seed: int = 0,
    disturbances: Mapping[str, Any] | None = None,
    out: Callable[[str], None] = print,
    ready: Callable[[], None] | None = None,
) -> FlyResult:
    """Fly in the PyBullet GUI until ``q``/Esc/the window is closed, SIGTERM, or ``seconds`` of session time.

    The window shows the start marked WAITING while the flight code warms up, then LIVE; keys pressed
    while it waits are kept for the first step.  SIGTERM ends the loop between two steps and returns the
    flight so far (``FlyResult.terminated``); a second SIGTERM, or Ctrl-C, ends it at once with the same.

    The window is a process of its own (``multiprocessing`` spawn), so a script that calls this at import
    level needs the usual ``if __name__ == "__main__":`` guard.

    Parameters
    ----------
    scenario : str
        Bundled scenario name or YAML path.
    room : mapping, optional
        A room replacing the scenario's.
    vehicle : str, optional
        Vehicle name or YAML (default: the scenario's).
    shield : str or None
        The shield config to start with (None: start unshielded; ``h`` switches it on with
        ``shield_config`` or the bundled default).
    shield_config : str, optional
        The config used when the shield is on (default: ``shield``, else ``default``).
    device : {"keyboard", "gamepad"}
    input_config : str, optional
        Input config name or YAML (``configs/input/<device>.yaml`` by default).
    seconds : float, optional
        End the session after this much time (s) of the 50 Hz schedule, also when the flight ended before
        (collision, goal; ``r`` flies again in the time left); None: until quit (flights of at most one hour).
    seed : int
        Seed of the reset (room draw, start, goal); ``r`` resets to the same start.
    disturbances : mapping, optional
        Faults of the env.
    out : callable
        Where the start-up help and the final report go.
    ready : callable, optional
        Called once the window is up and the loop starts (tests drive the keyboard from then on).

    Returns
    -------
    FlyResult
        ``record`` is the FLIGHT.json content of the flight since the last reset.

    Raises
    ------
    ValueError
        No display (the reason), bad arguments, an input device that cannot be opened, or a window
        process that ended before it came up.
    """
    from aca_gym.agents.adversary import check_disturbances
    from aca_gym.agents.flight import Flight, FlightSetup
    from aca_gym.agents.fly_viewer import KeyEvents, Viewer
    from aca_gym.agents.teleop import GamepadConfig, key_help, make_input
    from aca_gym.envs.render import gui_problem
    from aca_gym.shield_config import ShieldConfig
    from aca_gym.vehicle import VehicleConfig

    if seconds is not None and not (math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds = {seconds!r} must be a finite number > 0")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    problem = gui_problem()
    if problem is not None:
        raise ValueError(f"aca-gym fly opens the PyBullet GUI, which needs a display: {problem} (try xvfb-run)")
    config_source = shield_config if shield_config is not None else (shield or "default")
    shield_settings = ShieldConfig.load(config_source).replace(return_paths=True)
    from aca_gym.numba_cache import announce_cold_cache

    announce_cold_cache()  # the window opens only once the shield's kernels are compiled
    steps = int(round((seconds if seconds is not None else 3600.0) / CONTROL_DT))
    vehicle_dict = VehicleConfig.load(vehicle).to_dict() if vehicle is not None else None
    setup = FlightSetup(
        scenario=scenario,
        room=dict(room) if room is not None else None,
        vehicle=vehicle_dict,
        shield_config=shield_settings.to_dict(),
        disturbances=check_disturbances(disturbances),
        steps=steps,
    )
    env = setup.make_env(True)  # the DIRECT env a battery flies: the window only shows it
    base = env.unwrapped
    input_device = viewer = None
    try:
        rows = len(hud_lines(HudStatus(shield_on=True, message="x", help_lines=key_help(device))))
        viewer = Viewer(
            {
                "room": base.room.to_dict(),
                "vehicle": base.vehicle.to_dict(),
                "goal_radius": min(0.1, base.scenario.goal_tolerance),  # the env's marker size
                "rows": rows,
            }
        )
        input_device = make_input(device, -1, CONTROL_DT, input_config, events=KeyEvents(viewer))
        help_lines = key_help(device, input_device.config if isinstance(input_device.config, GamepadConfig) else None)
        header = {
            "scenario": scenario,
            "room": setup.room,
            "vehicle": base.vehicle.name,
            "vehicle_config": base.vehicle.to_dict(),
            "shield": shield,
            "shield_config": setup.shield_config,
            "disturbances": setup.disturbances,
            "input": device,
        }
        out(f"aca-gym fly: {scenario}, vehicle {base.vehicle.name}, shield {'on' if shield else 'off'}, seed {seed}")
        for line in help_lines:
            out("  " + line)
        return _loop(
            env, viewer, input_device, Flight, seed, shield is not None, seconds, help_lines, header, out, ready
        )
    finally:
        if input_device is not None:
            input_device.close()
        if viewer is not None:
            viewer.close()
        env.close()


def _quaternion(rotation_vector: Sequence[float]) -> list[float]:
    """The unit quaternion (x, y, z, w) of a rotation vector (rad)."""
    r = np.asarray(rotation_vector, dtype=np.float64)
    angle = float(np.linalg.norm(r))
    if angle < 1e-12:
        return [0.0, 0.0, 0.0, 1.0]
    xyz = r / angle * math.sin(angle / 2.0)
    return [float(xyz[0]), float(xyz[1]), float(xyz[2]), math.cos(angle / 2.0)]


def scene_state(
    true_state: Sequence[float],
    goal: Sequence[float],
    room: Mapping[str, Any],
    status: HudStatus,
    predicted_path: Any,
    chase: bool,
) -> dict[str, Any]:
    """What the window shows after a step: the vehicle's pose, the goal, the room, the HUD's lines and colours.

    Parameters
    ----------
    true_state : sequence of float
        The env's 12-D true state (position m, velocity m/s, rotation vector rad, rates rad/s).
    goal : sequence of float
        Goal position (m).
    room : mapping
        The room (``RoomConfig.to_dict()``).
    status : HudStatus
    predicted_path : array-like or None
        The shield's predicted path (N + 1, 3) in m, None when the shield is off.
    chase : bool
        Chase camera (else the fixed overview).
    """
    from aca_gym.agents.fly_viewer import arrow_points, path_points

    position = [float(x) for x in true_state[:3]]
    if status.shield_on and predicted_path is not None:
        path = path_points(predicted_path)
    else:
        path = np.asarray(position, dtype=np.float64).reshape(1, 3)
    applied_colour = _ORANGE if status.intervened else _GREEN
    return {
        "position": position,
        "orientation": _quaternion(true_state[6:9]),
        "goal": [float(x) for x in goal],
        "room": room,
        "chase": bool(chase),
        "lines": hud_lines(status),
        "path": path.tolist(),
        "path_colour": _RED if status.fallback else applied_colour,
        "arrows": [
            ("operator", arrow_points(position, status.operator).tolist(), _BLUE),
            ("applied", arrow_points(position, status.applied).tolist(), applied_colour),
        ],
    }


def _loop(
    env: Any,
    viewer: Any,
    device: Any,
    flight_cls: Any,
    seed: int,
    shield_on: bool,
    seconds: float | None,
    help_lines: Sequence[str],
    header: dict[str, Any],
    out: Callable[[str], None],
    ready: Callable[[], None] | None,
) -> FlyResult:
    """Fly until quit, the window closes, SIGTERM, or ``seconds`` (s) of session time; see :func:`fly`."""
    import signal

    from aca_gym.agents.interrupts import DeferredInterrupt

    base = env.unwrapped
    status = HudStatus(shield_on=shield_on, help_lines=help_lines, phase="waiting")
    view: dict[str, Any] = {"path": None, "chase": True, "room": None}

    def show(flight: Any) -> None:
        view["room"] = view["room"] or base.room.to_dict()
        viewer.show(
            scene_state(flight.info["true_state"], base.goal, view["room"], status, view["path"], view["chase"])
        )

    with DeferredInterrupt(signal.SIGTERM) as termination:
        # One hands-off step before the flight (while the window comes up) loads the compiled step and shield
        # code; the flight then starts from a fresh reset (as after r), so the warm-up leaves no trace.  The
        # window shows the start meanwhile, marked WAITING; the keys it reads are kept for the first step.
        warm_up = flight_cls(env, seed)
        status.clearance = float(warm_up.info["clearance"])
        show(warm_up)
        warm_up.step(np.zeros(3, dtype=np.float32), True)
        flight = flight_cls(env, seed)
        show(flight)
        viewer.wait_ready(cancelled=lambda: termination.requested)
        status.phase = "live"
        if ready is not None:
            ready()
        result = _fly_session(env, viewer, device, flight_cls, seed, seconds, status, flight, termination, show, view)
    flight, flown_steps, late, resets, flying_wall, interrupted = result
    rtf = flown_steps * CONTROL_DT / flying_wall if flying_wall > 0 else math.nan
    record = flight.to_json(
        **header, real_time_factor=None if math.isnan(rtf) else rtf, late_steps=late, wall_seconds=flying_wall
    )
    if interrupted or termination.requested:
        why = "terminated (SIGTERM)" if termination.requested else "interrupted"
        out(f"aca-gym fly: {why}; the flight so far is kept")
    out(
        f"flew {flown_steps} steps ({flown_steps * CONTROL_DT:.2f} s) in {flying_wall:.2f} s of wall time: "
        f"real-time factor {rtf:.2f}; {late} steps finished late; {resets} resets"
    )
    out(
        f"last flight: {flight.steps} steps, collision {'yes' if flight.tally.collision else 'no'}, "
        f"least clearance {flight.tally.min_clearance:.3f} m, {flight.tally.intervened} interventions"
    )
    if flown_steps and rtf < RTF_WARN:
        _stderr(
            f"aca-gym fly: warning: this machine could not keep up with 50 Hz (real-time factor {rtf:.2f} < "
            f"{RTF_WARN}); the flight is still exact (it replays bit for bit), only slower than real time"
        )
    return FlyResult(record, rtf, flown_steps, late, flying_wall, resets, termination.requested)


def _fly_session(
    env: Any,
    viewer: Any,
    device: Any,
    flight_cls: Any,
    seed: int,
    seconds: float | None,
    status: HudStatus,
    flight: Any,
    termination: Any,
    show: Callable[[Any], None],
    view: dict[str, Any],
) -> tuple[Any, int, int, int, float, bool]:
    """The 50 Hz loop: the last flight, steps flown, steps late, resets, the wall time (s) spent flying, and
    whether Ctrl-C (or a second SIGTERM) ended it.

    With ``seconds``, the session ends after that many 0.02 s ticks of the schedule, flown or not: a
    flight that ended early (collision, goal) keeps the window up with its message until then (``r``
    flies again within the time left).
    """
    ticks = round(seconds / CONTROL_DT) if seconds is not None else None
    flown_steps = late = resets = ticked = 0
    flying_wall = 0.0
    interrupted = False
    tick = time.perf_counter()
    try:
        while not termination.requested:
            begun = time.perf_counter()
            command = device.poll()
            if device.name != "keyboard":
                viewer.key_batches()  # the keyboard device drains the window's channel itself
            if viewer.closed or "quit" in command.requests:
                break
            if "shield" in command.requests:
                status.shield_on = not status.shield_on
            if "camera" in command.requests:
                view["chase"] = not view["chase"]
            if "reset" in command.requests:
                flight, resets = flight_cls(env, seed), resets + 1
                view["room"], view["path"] = None, None
                status.message, status.clearance, status.phase = "", float(flight.info["clearance"]), "live"
            stepped = not flight.done
            if stepped:
                info = flight.step(command.action, status.shield_on)
                flown_steps += 1
                shield_info = info.get("shield") or {}
                view["path"] = shield_info.get("predicted_path")
                _update_status(status, flight, info, command.action, shield_info)
                if flight.done:
                    status.phase = "ended"
                    timed_out = seconds is not None and flight.time >= seconds - 1e-9
                    status.message = "" if timed_out else _end_message(flight, info)
            show(flight)
            tick += CONTROL_DT
            now = time.perf_counter()
            if now > tick:
                late += int(stepped)
                if now - tick > CONTROL_DT:
                    tick = now  # behind by more than a step: do not try to catch up
            remaining = tick - time.perf_counter()
            if remaining > 0:
                time.sleep(remaining)
            if stepped:
                flying_wall += time.perf_counter() - begun
                status.real_time_factor = flown_steps * CONTROL_DT / flying_wall
            ticked += 1
            if ticks is not None and ticked >= ticks:
                break  # after the last tick, so that S s of session take S s
    except KeyboardInterrupt:
        interrupted = True  # Ctrl-C or a second SIGTERM: the flight so far is kept
    return flight, flown_steps, late, resets, flying_wall, interrupted


def _update_status(status: HudStatus, flight: Any, info: dict[str, Any], operator: np.ndarray, shield: dict) -> None:
    status.operator = [float(x) for x in operator]
    status.applied = flight.applied[-1]
    status.clearance = float(info["clearance"])
    status.time = flight.time
    status.intervened = bool(shield.get("intervened", False))
    status.fallback = bool(shield.get("fallback", False))
    status.delta_u_norm = float(shield.get("delta_u_norm", 0.0))
    status.time_to_collision = float(shield.get("time_to_collision", math.inf))


def _end_message(flight: Any, info: dict[str, Any]) -> str:
    if flight.collision_surface is not None:
        what = f"COLLISION with {flight.collision_surface} at {flight.time:.1f} s"
    elif info.get("is_success"):
        what = f"GOAL reached at {flight.time:.1f} s"
    else:
        what = f"time is up at {flight.time:.1f} s"
    return f"{what}  --  r: fly again, q: quit"


def _stderr(line: str) -> None:
    sys.stderr.write(line + "\n")
