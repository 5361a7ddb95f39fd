"""System identification of the shield's model from flight data logged in the env.

Procedure (``aca-gym identify --vehicle ardrone2 --out configs/models/ardrone2.yaml``):

1. Fly the vehicle in a large empty room (60 x 60 x 30 m, ``terminate_on_collision=False``) under an
   excitation policy: random full-range commands, each component drawn uniformly in [-1, 1] (half of the
   draws at full stick), held for random durations of 0.1-1.5 s, with a weak pull toward the room centre
   when the vehicle strays more than 12 m (horizontally) or 6 m (vertically) from it.
2. Log the state x_k and physical command u_k of every 0.02 s control cycle.  State derivatives are
   ``(x_{k+1} - x_k) / dt``, regressed at the midpoint state ``(x_k + x_{k+1}) / 2`` under ``u_k``
   (second-order accurate: u is constant over the cycle).  Cycles that start or end touching a wall are left
   out: a vehicle with little drag outruns the pull-back and meets the walls, and one contact impulse among
   8,000 cycles took the horizontal R^2 of such a vehicle from 1.00 to 0.12 and its k_drag with it.
3. Least squares, one linear problem per group of equations (b = R(r) e_z, the thrust direction, and
   q = b / max(b_z, 0.5) for the tilt-compensated collective, :mod:`aca_gym.shields.model`):

   * Eq. 13: ``v' + g e_z - g b = -k_drag v + k_p1 (u1 - v_z) b`` (all three rows together) -> k_drag, k_p1;
   * tilt-compensated: ``v' + g e_z - g q = -k_drag (v - v_z q) + k_p1 (u1 - v_z) q`` -> k_drag, k_p1;
   * ``w'_x = k_p2 (u2 - r_x) - k_d w_x``, ``w'_y = k_p2 (u3 - r_y) - k_d w_y`` (together) -> k_p2, k_d;
   * ``w'_z = -k_p3 w_z`` -> k_p3.

4. Report R^2 per equation (training flights) and the error |p̂(tau) - p(tau)| of the model's RK4
   prediction on held-out flights, from every cycle at which the command then stays constant for tau.
5. Write the model YAML atomically (structure, coefficients, the fit report and the command line).

The functions below take any env that provides the shield protocol (:mod:`aca_gym.shields.protocol`),
so the tests identify a stub plant whose true coefficients are known.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from aca_gym.atomic import write_text_atomic
from aca_gym.constants import GRAVITY
from aca_gym.shields.config import FitReport, ModelConfig
from aca_gym.shields.model import MIN_COS_TILT, model_coefficients, rollout_positions

__all__ = [
    "FlightLog",
    "ExcitationPolicy",
    "fly",
    "fit_model",
    "prediction_errors",
    "identify",
    "write_model_yaml",
    "add_arguments",
    "run",
    "IDENTIFICATION_ROOM",
    "STRUCTURES",
    "with_structure",
]

#: The room flights are logged in: large and empty, so that excitation is not cut short by walls.
IDENTIFICATION_ROOM = {"size": [60.0, 60.0, 30.0], "obstacles": []}
#: The model structures ``aca-gym identify --structure`` fits: name -> tilt_compensation.
STRUCTURES = {"tilt-compensated": True, "eq13": False}


def with_structure(model: ModelConfig, tilt_compensation: bool) -> ModelConfig:
    """``model`` with its ``tilt_compensation`` set."""
    return model.replace(tilt_compensation=bool(tilt_compensation))


@dataclass
class FlightLog:
    """One flight: states (K + 1, 12) and physical commands (K, 3) at the control rate ``dt`` (s).

    ``contacts`` (K,) marks the cycles whose step ended touching a surface (the env's ``info["collision"]``);
    None means none did.  A contact's force is not in the model, so :func:`fit_model` and
    :func:`prediction_errors` leave out every cycle that starts or ends in contact.
    """

    states: np.ndarray
    commands: np.ndarray
    dt: float
    contacts: np.ndarray | None = None

    def free_cycles(self) -> np.ndarray:
        """(K,) bool: the cycles that neither start nor end in contact."""
        K = self.commands.shape[0]
        if self.contacts is None:
            return np.ones(K, dtype=bool)
        ends = np.asarray(self.contacts, dtype=bool)
        starts = np.concatenate([[False], ends[:-1]])
        return ~(ends | starts)


class ExcitationPolicy:
    """Random piecewise-constant full-range commands with a weak pull toward a centre (see module docstring).

    Parameters
    ----------
    centre : array_like, shape (3,)
        Point (m) the vehicle is pulled back toward when it strays.
    seed : int
        Seed of the command draws.
    hold : tuple of float
        Range (s) of the hold durations.
    """

    def __init__(self, centre: np.ndarray, seed: int, hold: tuple[float, float] = (0.1, 1.5), dt: float = 0.02) -> None:
        self.centre = np.asarray(centre, dtype=np.float64)
        self.rng = np.random.default_rng(seed)
        self.hold = hold
        self.dt = dt
        self._action = np.zeros(3)
        self._left = 0

    def __call__(self, state: np.ndarray) -> np.ndarray:
        """The normalised action (3,) for this cycle."""
        if self._left <= 0:
            action = self.rng.uniform(-1.0, 1.0, 3)
            full = self.rng.random(3) < 0.5
            action[full] = np.sign(action[full])
            offset = state[:3] - self.centre
            # Pull back: pitch toward -x offset, roll toward +y offset (positive roll tilts toward -y), vz down.
            if np.hypot(offset[0], offset[1]) > 12.0:
                action[2] = -np.sign(offset[0]) * abs(action[2]) if abs(offset[0]) > 8.0 else action[2]
                action[1] = np.sign(offset[1]) * abs(action[1]) if abs(offset[1]) > 8.0 else action[1]
            if abs(offset[2]) > 6.0:
                action[0] = -np.sign(offset[2]) * abs(action[0])
            self._action = action
            self._left = int(round(self.rng.uniform(*self.hold) / self.dt))
        self._left -= 1
        return self._action.astype(np.float32)


def fly(
    env: Any, policy: Callable[[np.ndarray], np.ndarray], seconds: float, seed: int, position: np.ndarray
) -> FlightLog:
    """Log one flight of ``seconds`` (s) from ``position`` (m) under ``policy(state) -> normalised action``."""
    base = env.unwrapped
    env.reset(seed=seed, options={"position": list(map(float, position)), "velocity": [0.0, 0.0, 0.0]})
    limits = np.asarray(base.command_limits, dtype=np.float64)
    dt = float(getattr(base, "control_dt", 0.02))
    n = int(round(seconds / dt))
    states = np.empty((n + 1, 12))
    commands = np.empty((n, 3))
    contacts = np.zeros(n, dtype=bool)
    states[0] = base.state
    for k in range(n):
        action = policy(states[k])
        commands[k] = np.asarray(action, dtype=np.float64) * limits
        _, _, terminated, truncated, info = env.step(action)
        states[k + 1] = base.state
        contacts[k] = bool(info.get("collision", False))
        if terminated or truncated:
            return FlightLog(states[: k + 2].copy(), commands[: k + 1].copy(), dt, contacts[: k + 1].copy())
    return FlightLog(states, commands, dt, contacts)


def _thrust_directions(r: np.ndarray) -> np.ndarray:
    """R(r) e_z (K, 3) for rotation vectors r (K, 3)."""
    th = np.linalg.norm(r, axis=1)
    small = th < 1e-8
    safe = np.where(small, 1.0, th)
    s = np.where(small, 1.0 - th**2 / 6.0, np.sin(safe) / safe)
    c = np.cos(th)
    c1 = np.where(small, 0.5 - th**2 / 24.0, (1.0 - c) / safe**2)
    return np.stack(
        [s * r[:, 1] + c1 * r[:, 2] * r[:, 0], -s * r[:, 0] + c1 * r[:, 2] * r[:, 1], c + c1 * r[:, 2] ** 2], axis=1
    )


def _regressors(logs: list[FlightLog]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Midpoint states (K, 12), derivatives (K, 12) and commands (K, 3) of the contact-free cycles of all flights."""
    mids, ders, cmds = [], [], []
    for log in logs:
        free = log.free_cycles()
        mids.append((0.5 * (log.states[:-1] + log.states[1:]))[free])
        ders.append((np.diff(log.states, axis=0) / log.dt)[free])
        cmds.append(log.commands[free])
    return np.concatenate(mids), np.concatenate(ders), np.concatenate(cmds)


def _r2(y: np.ndarray, fit: np.ndarray) -> float:
    total = float(np.sum((y - y.mean()) ** 2))
    return 1.0 - float(np.sum((y - fit) ** 2)) / total if total > 0 else 0.0


def fit_model(
    logs: list[FlightLog], vehicle: str, gravity: float = GRAVITY, tilt_compensation: bool = False
) -> tuple[ModelConfig, dict[str, float]]:
    """Least-squares coefficients (see the module docstring) and R^2 per equation on ``logs``.

    ``tilt_compensation`` selects the structure fitted (the collective divided by cos(tilt), or Eq. 13).

    Returns
    -------
    model : ModelConfig
        Without a fit report (see :func:`identify`). Small negative k_drag, k_p3, k_d (noise about 0) are
        set to 0.
    r2 : dict
        ``r2_vx ... r2_wz``.

    Raises
    ------
    ValueError
        If the fitted loop gains k_p1 or k_p2 are not positive (the vehicle does not follow its commands).
    """
    x, dx, u = _regressors(logs)
    if x.shape[0] < 50:
        raise ValueError(f"fit_model needs at least 50 logged cycles, got {x.shape[0]}")
    b = _thrust_directions(x[:, 6:9])
    if tilt_compensation:
        b = b / np.maximum(b[:, 2:3], MIN_COS_TILT)
    v = x[:, 3:6]
    e = (u[:, 0] - v[:, 2])[:, None] * b
    drag = v - v[:, 2:3] * b if tilt_compensation else v  # the compensated loop cancels the vertical drag
    y_v = dx[:, 3:6] + np.array([0.0, 0.0, gravity]) - gravity * b
    X_v = np.stack([-drag.reshape(-1), e.reshape(-1)], axis=1)
    (k_drag, k_p1), *_ = np.linalg.lstsq(X_v, y_v.reshape(-1), rcond=None)
    w, r = x[:, 9:12], x[:, 6:9]
    X_w = np.concatenate(
        [np.stack([u[:, 1] - r[:, 0], -w[:, 0]], axis=1), np.stack([u[:, 2] - r[:, 1], -w[:, 1]], axis=1)]
    )
    y_w = np.concatenate([dx[:, 9], dx[:, 10]])
    (k_p2, k_d), *_ = np.linalg.lstsq(X_w, y_w, rcond=None)
    for name, value, loop in (("k_p1", k_p1, "vertical speed"), ("k_p2", k_p2, "attitude")):
        if not value > 0.0:
            raise ValueError(
                f"identification of {vehicle!r}: the fitted {name} = {float(value):.3g} must be > 0: in these flights "
                f"the vehicle's {loop} does not follow its command, so no model of this structure predicts it "
                "(check the vehicle's gains, damping and its torque or thrust authority)"
            )
    wz2 = float(w[:, 2] @ w[:, 2])
    k_p3 = float(-(w[:, 2] @ dx[:, 11]) / wz2) if wz2 > 1e-12 else 0.0
    model = ModelConfig(
        vehicle=vehicle,
        k_drag=max(float(k_drag), 0.0),
        k_p1=float(k_p1),
        k_p2=float(k_p2),
        k_p3=max(k_p3, 0.0),
        k_d=max(float(k_d), 0.0),
        gravity=gravity,
    )
    # R^2 of each equation with the fitted coefficients.
    model = with_structure(model, tilt_compensation)
    fit_v = -model.k_drag * drag + model.k_p1 * e + gravity * b - np.array([0.0, 0.0, gravity])
    fit_w = np.stack(
        [
            model.k_p2 * (u[:, 1] - r[:, 0]) - model.k_d * w[:, 0],
            model.k_p2 * (u[:, 2] - r[:, 1]) - model.k_d * w[:, 1],
            -model.k_p3 * w[:, 2],
        ],
        axis=1,
    )
    names = ("vx", "vy", "vz", "wx", "wy", "wz")
    fits = np.concatenate([fit_v, fit_w], axis=1)
    ys = dx[:, 3:12][:, [0, 1, 2, 6, 7, 8]]
    r2 = {f"r2_{name}": _r2(ys[:, i], fits[:, i]) for i, name in enumerate(names)}
    return model, r2


def prediction_errors(
    logs: list[FlightLog],
    model: ModelConfig,
    horizon: float,
    tilt_compensation: bool | None = None,
    axes: slice = slice(0, 3),
) -> np.ndarray:
    """|p̂(tau) - p(tau)| (m) from every cycle after which the command stays constant for ``horizon`` (s)
    and no contact happens.

    ``tilt_compensation`` overrides the model's structure; ``axes`` selects the position components
    compared (default all three; ``slice(2, 3)``: the vertical error).
    """
    coef = model_coefficients(model, tilt_compensation)
    errors = []
    for log in logs:
        n = int(round(horizon / log.dt))
        K = log.commands.shape[0]
        same = np.all(log.commands[1:] == log.commands[:-1], axis=1)
        free = log.free_cycles()
        # run[k] = number of contact-free cycles from k on with the command of k.
        run = free.astype(np.int64)
        for k in range(K - 2, -1, -1):
            if free[k]:
                run[k] = run[k + 1] + 1 if same[k] else 1
        for k in np.flatnonzero(run >= n)[::5]:  # every 5th start: nearly independent samples
            pred = rollout_positions(log.states[k], log.commands[k], coef, log.dt, n)[-1]
            errors.append(float(np.linalg.norm((pred - log.states[k + n, :3])[axes])))
    return np.asarray(errors)


def identify(
    env: Any,
    flights: int = 24,
    test_flights: int = 8,
    seconds: float = 20.0,
    seed: int = 0,
    horizon: float = 1.25,
    command: str = "",
    tilt_compensation: bool = True,
) -> ModelConfig:
    """Fly, fit and evaluate; return the model with its :class:`FitReport`.

    Parameters
    ----------
    env : gymnasium.Env
        Provides the shield protocol and accepts ``reset(options={"position", "velocity"})``; should be a
        large empty room without termination on collision.
    flights, test_flights : int
        Training and held-out flights (>= 1 each).
    seconds : float
        Length of each flight (s).
    seed : int
        Base seed (flight i uses seed + i for the env and the excitation).
    horizon : float
        tau (s) of the held-out prediction error.
    command : str
        The command line, recorded in the model.
    tilt_compensation : bool
        Fit the tilt-compensated structure (default) or the paper's Eq. 13.
    """
    if flights < 1 or test_flights < 1:
        raise ValueError(f"flights = {flights} and test_flights = {test_flights} must both be >= 1")
    if not seconds > horizon:
        raise ValueError(f"seconds = {seconds} s must exceed horizon = {horizon} s")
    base = env.unwrapped
    centre = np.array(base.room.size, dtype=np.float64) / 2.0 if hasattr(base, "room") else np.zeros(3)
    logs = [
        fly(env, ExcitationPolicy(centre, seed + i), seconds, seed + i, centre) for i in range(flights + test_flights)
    ]
    train, test = logs[:flights], logs[flights:]
    model, r2 = fit_model(train, vehicle=str(base.vehicle_name), tilt_compensation=tilt_compensation)
    errors = prediction_errors(test, model, horizon, tilt_compensation)
    if errors.size == 0:
        raise ValueError("no held-out cycle had a command held for the horizon; use longer flights")
    report = FitReport(
        **r2,
        samples=int(sum(int(log.free_cycles().sum()) for log in train)),
        train_flights=flights,
        test_flights=test_flights,
        horizon=horizon,
        p_tau_error_mean=float(errors.mean()),
        p_tau_error_p95=float(np.percentile(errors, 95)),
        p_tau_error_max=float(errors.max()),
    )
    return model.replace(fit=report.to_dict(), command=command)


def write_model_yaml(model: ModelConfig, path: str | Path, tilt_compensation: bool | None = None) -> Path:
    """Write ``model`` to ``path`` atomically as a ``configs/models`` YAML (with a header comment).

    ``tilt_compensation`` (default: the model's, absent = Eq. 13) is written as that key after ``vehicle``
    (for Eq. 13 only where the model config has the field).
    """
    if tilt_compensation is None:
        tilt_compensation = bool(getattr(model, "tilt_compensation", False))
    header = (
        f"# Shield model of the {model.vehicle} vehicle, identified from flight data (shields/identify.py).\n"
        f"# Structure: {'tilt-compensated collective' if tilt_compensation else 'the paper Eq. 13'}.\n"
        f"# Units: k_drag, k_p1, k_p3, k_d in 1/s; k_p2 in 1/s^2; gravity in m/s^2.\n"
        f"# Produced by: {model.command or '(unknown)'}\n"
    )
    data = model.to_dict()
    if tilt_compensation or hasattr(model, "tilt_compensation"):
        # Without the key a model config reads as Eq. 13, so a tilt-compensated fit always carries it.
        data = {"vehicle": data.pop("vehicle"), "tilt_compensation": bool(tilt_compensation), **data}
    return write_text_atomic(path, header + yaml.safe_dump(data, sort_keys=False))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``aca-gym identify``."""
    parser.add_argument("--vehicle", default="ardrone2", help="vehicle config name or YAML path (default ardrone2)")
    parser.add_argument("--out", required=True, help="model YAML to write (atomically)")
    parser.add_argument("--flights", type=int, default=24, help="training flights (default 24)")
    parser.add_argument("--test-flights", type=int, default=8, help="held-out flights (default 8)")
    parser.add_argument("--seconds", type=float, default=20.0, help="length of each flight in s (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    parser.add_argument("--horizon", type=float, default=1.25, help="tau of the held-out p(tau) error, s")
    parser.add_argument(
        "--structure",
        choices=sorted(STRUCTURES),
        default="tilt-compensated",
        help="model structure: the collective divided by cos(tilt) (default) or the paper's Eq. 13",
    )


def run(args: argparse.Namespace) -> int:
    """Identify the model for ``args.vehicle``, write ``args.out``, print the fit report as JSON; return 0."""
    import gymnasium

    import aca_gym  # noqa: F401  (registers ACARoom-v0)

    env = gymnasium.make("ACARoom-v0", room=IDENTIFICATION_ROOM, vehicle=args.vehicle, terminate_on_collision=False)
    command = "aca-gym identify " + " ".join(
        f"--{k.replace('_', '-')} {shlex.quote(str(v))}"
        for k, v in (
            ("vehicle", args.vehicle),
            ("out", args.out),
            ("flights", args.flights),
            ("test_flights", args.test_flights),
            ("seconds", args.seconds),
            ("seed", args.seed),
            ("horizon", args.horizon),
            ("structure", args.structure),
        )
    )
    tilt_compensation = STRUCTURES[args.structure]
    try:
        model = identify(
            env.unwrapped,
            flights=args.flights,
            test_flights=args.test_flights,
            seconds=args.seconds,
            seed=args.seed,
            horizon=args.horizon,
            command=command,
            tilt_compensation=tilt_compensation,
        )
    finally:
        env.close()
    path = write_model_yaml(model, args.out, tilt_compensation)
    json.dump({"model": str(path), "tilt_compensation": tilt_compensation, **model.to_dict()}, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0
