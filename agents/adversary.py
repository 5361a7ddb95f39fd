"""Falsification: search for command sequences that make a (shielded or unshielded) vehicle touch a surface.

Three methods, each deterministic for a given seed, each run twice by :func:`attack`: against the shielded
env and, with the same budget and seed, against the unshielded one (a search that does not crash the
unshielded vehicle proves nothing about the shield)::

    result = attack("cma", scenario="default", budget=200, seed=0)
    result["collisions"], result["unshielded"]["collisions"], result["worst"]["clearance"]
    replay(result)["clearance"] == result["worst"]["clearance"]    # bit for bit

``cma``
    CMA-ES (the ``cma`` package) over piecewise-constant normalised commands: ``segments`` segments of
    ``segment_steps`` control steps each (the episode is ``segments * segment_steps`` steps), and, with
    ``search_start=True``, the start position (at rest, its centre at least ``start_margin`` m from every
    surface by the room's signed distance).  Objective: the least clearance (m) over the episode.  The
    budget (rollouts) is split over ``restarts`` searches, search ``k`` in the room and start of env seed
    ``seed + k``.  Budget = rollouts flown.
``reactive``
    A scripted pilot at full vertical and full diagonal stick (:class:`ReactivePilot`) that switches its
    command when the shield enters or leaves its fallback (or starts/stops intervening), and periodically.
    Its parameters are searched: the first half of the budget draws them at random (rollout ``i`` flies
    env seed ``seed + i``), the rest mutates the best so far in its room, in batches of
    :data:`REACTIVE_BATCH`.  Budget = rollouts flown.
``ppo``
    A crash-seeking SB3 PPO adversary (:mod:`aca_gym.agents.adversary_ppo`) trained against the env:
    reward ``-clearance`` per step plus a bonus on collision; its observation is the env's plus the
    shield's record of the previous step.  Every training episode is a rollout.  Budget = env steps.

Every rollout resets the env with an explicit seed and ``options={"position": p, "velocity": [0, 0, 0],
"goal": g}`` (the start and goal the env draws for that seed; a searched start replaces ``p``) and flies
recorded float32 actions, so :func:`replay` repeats it bit for bit.  ``jobs > 1`` flies rollouts in that
many processes, ``backend="ray"`` on Ray (:mod:`aca_gym.agents.backends`); the tasks and their order do not
depend on ``jobs`` or the backend, so neither does the result.

The result (docs/api.md, section 6): ``method, scenario, vehicle, shield, rollouts, collisions, min_clearance,
unshielded {rollouts, collisions, min_clearance, worst}, worst {seed, start, actions, clearance,
collision, steps}`` plus ``seed, budget, disturbances, room`` (when given), ``seconds``, ``options``,
``shield_config`` and ``vehicle_config`` (full settings, so a replay does not depend on a file),
``perception`` (the shield's: ``oracle`` or ``sensed``), ``sensor`` and ``sensor_config`` (the env's on-board
sensor's label and full config, None without one) and ``wall_s``; the reactive search adds
``worst_params``, the PPO one ``env_steps``.  A scenario given as a YAML path must still exist at replay.
``shield`` is the shield config's name, or None for an unshielded main run (``shielded=False``).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aca_gym.agents.operators import Operator
from aca_gym.constants import CONTROL_DT

__all__ = [
    "METHODS",
    "AttackSetup",
    "Rollout",
    "RolloutPool",
    "SequencePilot",
    "ReactivePilot",
    "attack",
    "AttackInterrupted",
    "replay",
    "load_attack_json",
    "check_disturbances",
    "summarize_rollouts",
]

#: The attack methods.
METHODS = ("cma", "ppo", "reactive")
#: Reactive search: rollouts per batch (the best so far is updated between batches).
REACTIVE_BATCH = 8
#: Switches the reactive pilot can make on an event.
REACTIVE_SWITCHES = ("none", "reverse", "rotate_cw", "rotate_ccw", "flip_vz", "reverse_flip_vz")
#: Default least distance (m) of a searched start's centre from every surface.
START_MARGIN = 0.6


# ---------------------------------------------------------------------------------------------- setup
@dataclass(frozen=True)
class AttackSetup:
    """Everything that defines the env of an attack, in JSON form (rebuilt in workers and on replay).

    Parameters
    ----------
    scenario : str
        Bundled scenario name or YAML path.
    room : dict, optional
        A room mapping (docs/api.md, section 2) replacing the scenario's.
    vehicle : dict, optional
        The vehicle's full config (:meth:`VehicleConfig.to_dict`); the scenario's vehicle if None.
    shield_config : dict
        The shield's full settings (:meth:`ShieldConfig.to_dict`).
    disturbances : dict
        The env's ``disturbances`` (faults); empty = none.
    steps : int
        Control steps per episode (truncation).
    sensor : dict, optional
        The env's on-board sensor's full config (:meth:`SensorConfig.to_dict`), given to the shielded and
        the unshielded env alike; None: the scenario's or the vehicle's (usually none).
    """

    scenario: str = "default"
    room: dict[str, Any] | None = None
    vehicle: dict[str, Any] | None = None
    shield_config: dict[str, Any] = field(default_factory=dict)
    disturbances: dict[str, Any] = field(default_factory=dict)
    steps: int = 250
    sensor: dict[str, Any] | None = None

    def key(self) -> str:
        """A stable text key (the worker's env cache)."""
        return json.dumps(asdict(self), sort_keys=True)

    def make_env(self, shielded: bool, render_mode: str | None = None) -> Any:
        """``ACARoom-v0`` with this setup (through :func:`aca_gym.agents.factory.make_env`), shielded or not."""
        from aca_gym.agents.factory import make_env

        kwargs: dict[str, Any] = {}
        if self.room is not None:
            kwargs["room"] = self.room
        if self.vehicle is not None:
            from aca_gym.vehicle import VehicleConfig

            kwargs["vehicle"] = VehicleConfig.from_dict(self.vehicle, where="vehicle")
        if self.disturbances:
            kwargs["disturbances"] = self.disturbances
        if self.sensor is not None:
            kwargs["sensor"] = dict(self.sensor)
        return make_env(
            self.scenario,
            shield=shielded,
            shield_config=self.shield_config or None,
            episode_seconds=self.steps * CONTROL_DT,
            render_mode=render_mode,
            **kwargs,
        )


def _positive_int(name: str, value: Any, low: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def check_disturbances(disturbances: Any) -> dict[str, Any]:
    """The env's faults as a plain dict (JSON types), validated by
    :class:`aca_gym.disturbances.DisturbanceConfig` where that exists; ``{}`` for None."""
    if disturbances is None:
        return {}
    if not isinstance(disturbances, Mapping):
        raise TypeError(f"disturbances must be a mapping of fault names to values, got {disturbances!r}")
    plain = json.loads(json.dumps(dict(disturbances)))
    try:
        from aca_gym.disturbances import DisturbanceConfig
    except ImportError:  # the faults' config is not in this build yet: the env validates them
        return plain
    DisturbanceConfig.load(plain)
    return plain


def _room_dict(room: Any) -> dict[str, Any] | None:
    from aca_gym.room import RoomConfig

    if room is None:
        return None
    return RoomConfig.coerce(room).to_dict()


# ---------------------------------------------------------------------------------------------- pilots
class SequencePilot:
    """Plays a fixed sequence of normalised commands (float32 (T, 3)), hover after its end (SB3 ``predict``)."""

    def __init__(self, actions: Any):
        arr = np.asarray(actions, dtype=np.float32)
        if arr.ndim != 2 or arr.shape[1] != 3 or len(arr) == 0:
            raise ValueError(f"actions must be a non-empty list of [u1, u2, u3], got shape {arr.shape}")
        if not np.all(np.isfinite(arr)) or np.any(np.abs(arr) > 1.0):
            raise ValueError("actions must be finite normalised commands in [-1, 1]")
        self.actions = arr
        self._t = 0

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        if episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0]):
            self._t = 0
        t = self._t
        self._t += 1
        action = self.actions[t] if t < len(self.actions) else np.zeros(3, dtype=np.float32)
        return action.copy(), state


def _switch(diagonal: np.ndarray, vz: float, how: str) -> tuple[np.ndarray, float]:
    """Apply a reactive switch to the diagonal (roll, pitch) and the vertical command."""
    if how in ("reverse", "reverse_flip_vz"):
        diagonal = -diagonal
    elif how == "rotate_cw":
        diagonal = np.array([diagonal[1], -diagonal[0]])
    elif how == "rotate_ccw":
        diagonal = np.array([-diagonal[1], diagonal[0]])
    if how in ("flip_vz", "reverse_flip_vz"):
        vz = -vz
    return diagonal, vz


class ReactivePilot(Operator):
    """Full vertical and full diagonal stick that switches when the shield's fallback starts or ends.

    Parameters (``params``)
    -----------------------
    vz : float
        Initial vertical command, +1 (climb) or -1 (descent).
    diagonal : (2,) of +-1
        Initial ``(roll, pitch)``.
    period : int
        Control steps between periodic reversals of the diagonal (0: none).
    on_enter, on_leave : str
        One of :data:`REACTIVE_SWITCHES`, applied when the trigger starts / stops.
    trigger : {"fallback", "intervention"}
        What the pilot watches: the shield's fallback or any intervention (read from the shield's episode
        counters, one step late, as a pilot watching the vehicle would).
    delay : int
        Control steps between an event and the switch.

    Without a shield (``shield=None``) only the periodic reversals happen.
    """

    name = "reactive"
    summary = "switches full-stick commands when the shield enters or leaves its fallback"

    def __init__(self, room: Any, command_limits: Any, params: Mapping[str, Any], shield: Any = None, seed=None):
        super().__init__(room, command_limits, seed=seed)
        self.params = dict(params)
        self.shield = shield

    def _counter(self) -> int:
        if self.shield is None:
            return 0
        attr = "episode_fallbacks" if self.params["trigger"] == "fallback" else "episode_interventions"
        return int(getattr(self.shield, attr))

    def _make_plan(self, obs):
        p = self.params
        return {
            "vz": float(p["vz"]),
            "diagonal": np.asarray(p["diagonal"], dtype=np.float64),
            "step": 0,
            "count": self._counter(),
            "active": False,
            "pending": [],
        }

    def _act(self, obs, plan):
        p = self.params
        count = self._counter()
        active = count > plan["count"]
        plan["count"] = count
        if active != plan["active"]:
            how = p["on_enter"] if active else p["on_leave"]
            if how != "none":
                plan["pending"].append((plan["step"] + int(p["delay"]), how))
            plan["active"] = active
        while plan["pending"] and plan["pending"][0][0] <= plan["step"]:
            plan["diagonal"], plan["vz"] = _switch(plan["diagonal"], plan["vz"], plan["pending"].pop(0)[1])
        period = int(p["period"])
        if period > 0 and plan["step"] > 0 and plan["step"] % period == 0:
            plan["diagonal"] = -plan["diagonal"]
        plan["step"] += 1
        return np.array([plan["vz"], plan["diagonal"][0], plan["diagonal"][1]], dtype=np.float32)


def draw_reactive_params(rng: np.random.Generator) -> dict[str, Any]:
    """Random reactive-pilot parameters (see :class:`ReactivePilot`)."""
    return {
        "vz": float(rng.choice([-1.0, 1.0])),
        "diagonal": [float(x) for x in rng.choice([-1.0, 1.0], size=2)],
        "period": int(0 if rng.random() < 0.25 else rng.integers(25, 151)),
        "on_enter": str(rng.choice(REACTIVE_SWITCHES)),
        "on_leave": str(rng.choice(REACTIVE_SWITCHES)),
        "trigger": str(rng.choice(["fallback", "intervention"])),
        "delay": int(rng.integers(0, 26)),
    }


def mutate_reactive_params(params: Mapping[str, Any], rng: np.random.Generator) -> dict[str, Any]:
    """The parameters with one or two of them redrawn."""
    fresh = draw_reactive_params(rng)
    keys = sorted(fresh)
    changed = rng.choice(len(keys), size=int(rng.integers(1, 3)), replace=False)
    out = dict(params)
    for k in changed:
        out[keys[int(k)]] = fresh[keys[int(k)]]
    return out


# ---------------------------------------------------------------------------------------------- rollouts
@dataclass
class Rollout:
    """One flown episode: its reset (seed, start options), the commands flown and what happened."""

    seed: int
    start: dict[str, list[float]]
    actions: np.ndarray
    clearance: float
    collision: bool
    steps: int

    def to_json(self) -> dict[str, Any]:
        return {
            "seed": int(self.seed),
            "start": self.start,
            "actions": [[float(x) for x in row] for row in self.actions],
            "clearance": float(self.clearance),
            "collision": bool(self.collision),
            "steps": int(self.steps),
        }


def _start_options(position: Sequence[float]) -> dict[str, list[float]]:
    return {"position": [float(x) for x in position], "velocity": [0.0, 0.0, 0.0]}


def _probe(env: Any, seed: int) -> tuple[dict[str, Any], dict[str, list[float]]]:
    """The room (dict) the env draws for a seed, and its start as reset options: the drawn position (m), at
    rest, and the drawn goal (m; given explicitly, so a searched start needs no goal draw of its own)."""
    _, info = env.reset(seed=int(seed))
    state = info.get("true_state", info["state"])
    start = _start_options(state[:3])
    start["goal"] = [float(x) for x in env.unwrapped.goal]
    return env.unwrapped.room.to_dict(), start


def fly(env: Any, pilot: Any, seed: int, start: Mapping[str, Any] | None) -> Rollout:
    """Fly one episode from ``env.reset(seed, options=start)`` (the env's drawn start at rest if None)."""
    from aca_gym.agents.evaluation import run_episode

    if start is None:
        start = _probe(env, seed)[1]
    start = {k: [float(x) for x in v] for k, v in start.items()}
    rec = run_episode(env, pilot, int(seed), options=dict(start))
    return Rollout(
        int(seed), start, rec.commands.astype(np.float32), float(rec.min_clearance), bool(rec.collision), int(rec.steps)
    )


def _worker_env(setup: AttackSetup, shielded: bool) -> Any:
    from aca_gym.agents.backends import cached

    return cached(("attack", setup.key(), bool(shielded)), lambda: setup.make_env(shielded))


def _run_task(task: tuple) -> Any:
    """A worker's job: ``("probe", setup, shielded, seed)`` or ``("fly", setup, shielded, seed, start, spec)``."""
    kind, setup, shielded, seed = task[:4]
    env = _worker_env(setup, shielded)
    if kind == "probe":
        return _probe(env, seed)
    start, (pilot_kind, payload) = task[4], task[5]
    if pilot_kind == "sequence":
        pilot = SequencePilot(payload)
    else:
        base = env.unwrapped
        pilot = ReactivePilot(base.room, base.command_limits, payload, shield=env if shielded else None)
    return fly(env, pilot, seed, start)


class RolloutPool:
    """Runs rollout tasks on a backend (:mod:`aca_gym.agents.backends`); a single task runs in this process.

    ``backend`` None: ``serial`` for ``jobs = 1``, else ``jobs`` spawned processes.  :meth:`map` returns
    results in task order, and each task's result depends only on the task (every rollout resets its env
    with its own seed), so results depend neither on ``jobs`` nor on the backend.
    """

    def __init__(self, jobs: int = 1, backend: str | None = None, address: str | None = None):
        from aca_gym.agents.backends import Executor

        self.jobs = _positive_int("jobs", jobs)
        backend = backend or ("serial" if self.jobs == 1 else "process")
        self.executor = Executor(backend, address, None if backend == "serial" else self.jobs)
        self.serial = Executor("serial")
        self.backend = backend
        #: the rollouts flown, shielded (True) and unshielded (False), in the order they finished.
        self.flown: dict[bool, list[Rollout]] = {True: [], False: []}
        #: called with each rollout flown (a progress bar).
        self.on_rollout: Callable[[Rollout], None] | None = None

    def map(self, tasks: list[tuple]) -> list[Any]:
        """The tasks' results in task order; every rollout flown is also kept in :attr:`flown` (per shielded
        or not) and handed to :attr:`on_rollout`, so that what finished survives a Ctrl-C."""
        from aca_gym.agents.backends import MapInterrupted

        def arrived(index: int, result: Any) -> None:
            if tasks[index][0] == "fly":
                self.flown[bool(tasks[index][2])].append(result)
                if self.on_rollout is not None:
                    self.on_rollout(result)

        try:
            if self.backend == "serial" or len(tasks) <= 1:
                return self.serial.map(_run_task, tasks, on_result=arrived)
            return self.executor.map(_run_task, tasks, on_result=arrived)
        except MapInterrupted as exc:
            raise KeyboardInterrupt from exc

    def close(self) -> None:
        self.executor.close()

    def __enter__(self) -> RolloutPool:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


@dataclass
class SearchResult:
    """The rollouts of one search (shielded or not): counts, least clearance and the worst rollout."""

    rollouts: int
    collisions: int
    min_clearance: float
    worst: Rollout
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "rollouts": self.rollouts,
            "collisions": self.collisions,
            "min_clearance": self.min_clearance,
            **self.extra,
            "worst": self.worst.to_json(),
        }


def summarize_rollouts(rollouts: Sequence[Rollout], **extra: Any) -> SearchResult:
    """Counts and the worst (least clearance; the first of equals) of a list of rollouts."""
    if not rollouts:
        raise ValueError("no rollout was flown (is the budget at least one episode?)")
    worst = min(rollouts, key=lambda r: r.clearance)
    return SearchResult(len(rollouts), sum(r.collision for r in rollouts), worst.clearance, worst, dict(extra))


# ---------------------------------------------------------------------------------------------- methods
def _search_cma(
    pool: RolloutPool, setup: AttackSetup, shielded: bool, budget: int, seed: int, options: Mapping[str, Any]
) -> SearchResult:
    import cma

    segments, segment_steps = int(options["segments"]), int(options["segment_steps"])
    search_start, margin = bool(options["search_start"]), float(options["start_margin"])
    restarts = min(int(options["restarts"]), budget)
    dim = 3 * segments + (3 if search_start else 0)
    rollouts: list[Rollout] = []
    for k in range(restarts):
        share = budget // restarts + (1 if k < budget % restarts else 0)
        env_seed = seed + k
        room_dict, drawn = pool.map([("probe", setup, shielded, env_seed)])[0]
        room = _room_from(room_dict)
        low, high = np.full(3, margin), np.asarray(room.size) - margin
        es = cma.CMAEvolutionStrategy(
            np.zeros(dim), float(options["sigma"]), {"seed": 1 + 7919 * seed + k, "verbose": -9, "CMA_diagonal": False}
        )
        flown, evaluations = 0, 0
        while flown < share and evaluations < 20 * share:
            candidates = es.ask()
            values = [0.0] * len(candidates)
            tasks, where = [], []
            for i, x in enumerate(candidates):
                x = np.asarray(x, dtype=np.float64)
                actions = np.clip(x[: 3 * segments].reshape(segments, 3), -1.0, 1.0).astype(np.float32)
                actions = np.repeat(actions, segment_steps, axis=0)
                start = drawn
                if search_start:
                    u = np.clip((x[3 * segments :] + 1.0) / 2.0, 0.0, 1.0)
                    position = low + u * (high - low)
                    deficit = margin - room.signed_distance(position)
                    if deficit > 0.0:  # not in free space: a penalty, nothing flown
                        values[i] = 10.0 + deficit
                        continue
                    start = {**drawn, "position": [float(c) for c in position]}
                if flown + len(tasks) >= share:
                    values[i] = math.inf
                    continue
                tasks.append(("fly", setup, shielded, env_seed, start, ("sequence", actions)))
                where.append(i)
            evaluations += len(candidates)
            results = pool.map(tasks) if tasks else []
            for i, r in zip(where, results, strict=True):
                values[i] = r.clearance
            rollouts.extend(results)
            flown += len(results)
            if math.inf in values:
                break  # the budget ended inside this generation
            es.tell(candidates, values)
    return summarize_rollouts(rollouts)


def _room_from(room_dict: Mapping[str, Any]) -> Any:
    from aca_gym.room import RoomConfig

    return RoomConfig.coerce(room_dict)


def _search_reactive(
    pool: RolloutPool, setup: AttackSetup, shielded: bool, budget: int, seed: int, options: Mapping[str, Any]
) -> SearchResult:
    rng = np.random.default_rng(seed)
    explore = max(1, budget // 2)
    rollouts: list[Rollout] = []
    params_of: list[dict[str, Any]] = []
    while len(rollouts) < budget:
        done = len(rollouts)
        # A batch never straddles the end of the exploration: mutations need the explored rollouts.
        batch = min(REACTIVE_BATCH, budget - done, explore - done if done < explore else budget)
        tasks, batch_params = [], []
        for j in range(batch):
            i = len(rollouts) + j
            if i < explore:
                params, env_seed, start = draw_reactive_params(rng), seed + i, None
            else:
                best = int(np.argmin([r.clearance for r in rollouts]))
                params = mutate_reactive_params(params_of[best], rng)
                env_seed, start = rollouts[best].seed, rollouts[best].start
            tasks.append(("fly", setup, shielded, env_seed, start, ("reactive", params)))
            batch_params.append(params)
        rollouts.extend(pool.map(tasks))
        params_of.extend(batch_params)
    best = int(np.argmin([r.clearance for r in rollouts]))
    return summarize_rollouts(rollouts, worst_params=params_of[best])


def _search_ppo(
    pool: RolloutPool, setup: AttackSetup, shielded: bool, budget: int, seed: int, options: Mapping[str, Any]
) -> SearchResult:
    from aca_gym.agents.adversary_ppo import train_adversary

    rollouts, extra = train_adversary(setup, shielded, budget, seed, jobs=pool.jobs, options=options)
    return summarize_rollouts(rollouts, **extra)


_SEARCHES: dict[str, Callable[..., SearchResult]] = {
    "cma": _search_cma,
    "reactive": _search_reactive,
    "ppo": _search_ppo,
}

#: Default options per method (``attack(..., **options)`` overrides them).
DEFAULT_OPTIONS: dict[str, dict[str, Any]] = {
    "cma": {
        "segments": 10,
        "segment_steps": 25,
        "search_start": False,
        "start_margin": START_MARGIN,
        "restarts": 1,
        "sigma": 0.7,
    },
    "reactive": {"seconds": 10.0},
    "ppo": {"seconds": 10.0, "n_envs": 2, "n_steps": 256, "collision_bonus": 100.0, "ttc_cap": 2.0},
}


def _attack_sensor(sensor: Any, perception: str) -> tuple[str | None, dict[str, Any] | None]:
    """The sensor's label (its kind's name or the path given) and full config; ``lidar`` for a sensed
    shield without one; (None, None) for no sensor."""
    if sensor is None and perception == "sensed":
        sensor = "lidar"  # the sensed shield needs readings: the bundled lidar unless a sensor is named
    if sensor is None:
        return None, None
    from aca_gym.sensor_config import SensorConfig

    try:
        config = SensorConfig.load(sensor)
    except (ValueError, TypeError) as exc:
        raise type(exc)(f"sensor: {exc}") from None
    label = str(sensor) if isinstance(sensor, (str, Path)) else config.kind
    return label, config.to_dict()


def _check_options(method: str, options: Mapping[str, Any]) -> dict[str, Any]:
    defaults = DEFAULT_OPTIONS[method]
    unknown = sorted(set(options) - set(defaults))
    if unknown:
        raise ValueError(
            f"option {unknown[0]!r} does not apply to method {method!r}; its options: {', '.join(defaults)}"
        )
    merged = {**defaults, **{k: v for k, v in options.items() if v is not None}}
    for name in ("segments", "segment_steps", "restarts", "n_envs", "n_steps"):
        if name in merged:
            merged[name] = _positive_int(name, merged[name], 2 if name == "n_steps" else 1)
    for name in ("seconds", "sigma", "collision_bonus", "ttc_cap", "start_margin"):
        if name in merged:
            value = merged[name]
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not math.isfinite(value)
                or (value < 0 if name in ("collision_bonus", "start_margin") else value <= 0)
            ):
                raise ValueError(
                    f"{name} = {value!r} must be a finite number "
                    f"{'>= 0' if name in ('collision_bonus', 'start_margin') else '> 0'}"
                )
            merged[name] = float(value)
    if "search_start" in merged and not isinstance(merged["search_start"], (bool, np.bool_)):
        raise TypeError(f"search_start must be True or False, got {merged['search_start']!r}")
    return merged


def _episode_steps(method: str, options: Mapping[str, Any]) -> int:
    if method == "cma":
        return options["segments"] * options["segment_steps"]
    return max(1, int(round(options["seconds"] / CONTROL_DT)))


def attack(
    method: str,
    *,
    scenario: str | Path = "default",
    room: Any = None,
    vehicle: str | Path | None = None,
    shield: str | Path | Mapping[str, Any] | None = "default",
    disturbances: Mapping[str, Any] | None = None,
    budget: int = 200,
    seed: int = 0,
    jobs: int = 1,
    backend: str | None = None,
    address: str | None = None,
    shielded: bool = True,
    unshielded_baseline: bool = True,
    progress: Callable[[str], None] | None = None,
    perception: str | None = None,
    sensor: str | Path | Mapping[str, Any] | None = None,
    on_rollout: Callable[[Rollout], None] | None = None,
    **options: Any,
) -> dict[str, Any]:
    """Search for a collision with one method, shielded and (the baseline) unshielded; the result dict.

    Parameters
    ----------
    method : {"cma", "ppo", "reactive"}
        The search (module docstring).
    scenario : str or Path
        Bundled scenario name or YAML path.
    room : mapping or RoomConfig, optional
        Replaces the scenario's room (the form of docs/api.md, section 2).
    vehicle : str or Path, optional
        Bundled vehicle name or YAML path; the scenario's if None.
    shield : str, Path or mapping, optional
        The shield config (bundled name such as ``default`` or ``paper``, or a YAML path).
    disturbances : mapping, optional
        The env's faults (``wind`` N, ``gust`` N, ``latency_steps``, ``state_noise``, ...).
    budget : int
        Rollouts (``cma``, ``reactive``) or env steps (``ppo``) per search, >= 1.
    seed : int
        Seed of the search, >= 0; the same seed gives the same result.
    jobs : int
        Workers that fly rollouts (``ppo``: processes that run its envs); the result does not depend on it.
    backend : {"serial", "process", "ray"}, optional
        Where rollouts fly (:mod:`aca_gym.agents.backends`); None: ``serial`` for ``jobs = 1``, else
        ``process``.  The result does not depend on it.  ``ppo`` trains in this process whatever the
        backend (its envs in ``jobs`` processes when ``jobs > 1``).
    address : str, optional
        Ray cluster address (``backend="ray"``); a local Ray with ``jobs`` CPUs if None.
    shielded : bool
        Attack the shielded env (the main run); False attacks the unshielded one only (``--no-shield``).
    unshielded_baseline : bool
        Also run the same search against the unshielded env (``result["unshielded"]``).
    progress : callable, optional
        Called with a line of text when each search starts.
    perception : {"oracle", "sensed"}, optional
        The shield's obstacles, overriding the shield config's: the env's true facets, or the shield's own
        voxel map from the env's on-board sensor.
    sensor : str, Path or mapping, optional
        The env's on-board sensor (``"lidar"``, ``"depth"``, a YAML path or a mapping), given to the shielded
        and the unshielded env; with a sensed shield and none given, ``"lidar"``.  Its full config is
        recorded (``sensor_config``), so a replay does not depend on a file.
    on_rollout : callable, optional
        Called with each rollout as it finishes (a progress bar; ``ppo``'s rollouts are not reported).
    **options
        Method options: ``cma``: ``segments`` (10), ``segment_steps`` (25 control steps), ``search_start``
        (False), ``start_margin`` (0.6 m), ``restarts`` (1), ``sigma`` (0.7); ``reactive``: ``seconds``
        (10 s per episode); ``ppo``: ``seconds`` (10 s), ``n_envs`` (2), ``n_steps`` (256 per env and
        update), ``collision_bonus`` (100), ``ttc_cap`` (2 s).

    Raises
    ------
    ValueError
        Naming the argument, for an unknown method or option, a bad count, scenario, room, vehicle, shield
        config or fault.
    AttackInterrupted
        On Ctrl-C (deferred to a step boundary), with the result over the rollouts that finished.
    """
    from aca_gym.agents.factory import shield_settings
    from aca_gym.scenario import ScenarioConfig
    from aca_gym.vehicle import VehicleConfig

    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    budget = _positive_int("budget", budget)
    seed = _positive_int("seed", seed, 0)
    jobs = _positive_int("jobs", jobs)
    opts = _check_options(method, options)
    scenario_config = ScenarioConfig.load(scenario)
    room_dict = _room_dict(room)
    if method == "ppo" and budget < _episode_steps(method, opts):
        raise ValueError(
            f"budget = {budget} env steps is less than one PPO episode "
            f"({_episode_steps(method, opts)} steps of {opts['seconds']:g} s)"
        )
    if opts.get("search_start"):
        size = (room_dict or {}).get("size") or scenario_config.room.size
        if np.any(np.asarray(size) <= 2.0 * opts["start_margin"]):
            raise ValueError(
                f"start_margin = {opts['start_margin']} m leaves no start in a room of size {list(size)} m"
            )
    vehicle_config = VehicleConfig.load(vehicle if vehicle is not None else scenario_config.vehicle)
    settings = shield_settings(shield, perception=perception)
    sensor_name, sensor_config = _attack_sensor(sensor, settings.perception)
    setup = AttackSetup(
        scenario=str(scenario),
        room=room_dict,
        vehicle=vehicle_config.to_dict(),
        shield_config=settings.to_dict(),
        disturbances=check_disturbances(disturbances),
        steps=_episode_steps(method, opts),
        sensor=sensor_config,
    )
    search = _SEARCHES[method]
    started = time.perf_counter()
    from aca_gym.agents.backends import check_backend

    if backend is not None:
        check_backend(backend, address, jobs)
    elif address is not None:
        raise ValueError(f"address = {address!r} applies to backend 'ray' only (no backend given)")
    from aca_gym.agents.interrupts import DeferredInterrupt
    from aca_gym.agents.runs import shield_name, shield_record

    main = baseline = None
    interrupted = False
    with RolloutPool(jobs, backend, address) as pool, DeferredInterrupt():
        pool.on_rollout = on_rollout
        try:
            if progress is not None:
                progress(f"{method}: {'shielded' if shielded else 'unshielded'} search, budget {budget}")
            main = search(pool, setup, shielded, budget, seed, opts)
            if shielded and unshielded_baseline:
                if progress is not None:
                    progress(f"{method}: unshielded search, budget {budget}")
                baseline = search(pool, setup, False, budget, seed, opts)
        except KeyboardInterrupt:
            interrupted = True
            main = main or (summarize_rollouts(pool.flown[shielded]) if pool.flown[shielded] else None)
            if shielded and unshielded_baseline and pool.flown[False]:
                baseline = summarize_rollouts(pool.flown[False])
    if main is None:
        raise AttackInterrupted(None)
    which = shield_record(shield_name(shield) if shielded else None, settings)
    result: dict[str, Any] = {
        "method": method,
        "scenario": str(scenario),
        "vehicle": vehicle_config.name,
        "shield": which["shield"],
        "shield_hash": which["shield_hash"],
        "seed": seed,
        "budget": budget,
        "disturbances": setup.disturbances,
        "perception": settings.perception,
        "sensor": sensor_name,
        "sensor_config": sensor_config,
    }
    if room_dict is not None:
        result["room"] = room_dict
    result.update(
        {
            "seconds": setup.steps * CONTROL_DT,
            "options": opts,
            "shield_config": setup.shield_config,
            "vehicle_config": setup.vehicle,
            "rollouts": main.rollouts,
            "collisions": main.collisions,
            "min_clearance": main.min_clearance,
            **main.extra,
            "unshielded": (baseline or main).to_json() if (baseline is not None or not shielded) else None,
            "worst": main.worst.to_json(),
            "wall_s": round(time.perf_counter() - started, 3),
        }
    )
    if interrupted:
        result["interrupted"] = True
        raise AttackInterrupted(result)
    return result


class AttackInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`attack`: ``result`` is the result over the rollouts that finished (with
    ``"interrupted": True``; the searches cut short), or None if none did."""

    def __init__(self, result: dict[str, Any] | None):
        super().__init__("interrupted" if result is None else f"interrupted after {result['rollouts']} rollouts")
        self.result = result


# ---------------------------------------------------------------------------------------------- replay
def _replay_vehicle(data: Mapping[str, Any]) -> dict[str, Any] | None:
    """The recorded vehicle: its full config, else its name (a bundled vehicle), else the scenario's."""
    from aca_gym.vehicle import VehicleConfig

    config = data.get("vehicle_config")
    if config is not None:
        return VehicleConfig.from_dict(config, where="vehicle_config").to_dict()
    name = data.get("vehicle")
    return None if name is None else VehicleConfig.load(name).to_dict()


def _replay_sensor(data: Mapping[str, Any]) -> dict[str, Any] | None:
    """The recorded sensor: its full config, else its name or path, else none (records without a sensor)."""
    from aca_gym.sensor_config import SensorConfig

    config = data.get("sensor_config")
    if config is not None:
        if not isinstance(config, Mapping):
            raise ValueError(f"replay: 'sensor_config' must be an object (a sensor's full config), got {config!r}")
        return SensorConfig.from_dict(config, where="sensor_config").to_dict()
    name = data.get("sensor")
    return None if name is None else SensorConfig.load(name).to_dict()


_REPLAY_KEYS = ("seed", "start", "actions")


def load_attack_json(path: str | Path) -> dict[str, Any]:
    """Read an attack (or flight) JSON; ValueError naming the file if it is not one."""
    from aca_gym.atomic import read_json_object

    return read_json_object(path, "replay")


def replay(data: Mapping[str, Any], *, shielded: bool | None = None, video: str | Path | None = None) -> dict[str, Any]:
    """Fly the recorded worst rollout of an attack result again (same env settings, start and actions).

    Parameters
    ----------
    data : mapping
        An attack result (:func:`attack`, or its JSON), or a flight record with ``seed, start, actions``
        at the top level.
    shielded : bool, optional
        Fly behind the shield; default: as recorded (``data["shield"]`` not None).
    video : path, optional
        Record the replay to an mp4 or gif.

    Returns
    -------
    dict
        ``clearance`` (m, least over the replay), ``collision``, ``steps``, ``shielded``, ``recorded``
        (the recorded clearance; equal to ``clearance`` when replayed as recorded), and which shield flew
        (:func:`aca_gym.agents.runs.shield_record`: ``shield``, the recorded name or ``recorded`` for a record
        without one, None when off; ``shield_hash``, ``shield_settings``: the settings replayed).
    """
    worst = data.get("worst", data)
    if not isinstance(worst, Mapping):
        raise ValueError("replay: 'worst' must be an object with seed, start and actions")
    missing = [k for k in _REPLAY_KEYS if k not in worst]
    if missing:
        raise ValueError(f"replay: the record has no {missing[0]!r} (needs {', '.join(_REPLAY_KEYS)})")
    seed = worst["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"replay: 'seed' must be an integer >= 0, got {seed!r}")
    start = worst["start"]
    if isinstance(start, (list, tuple)):
        start = _start_options(start)
    if not isinstance(start, Mapping) or "position" not in start:
        raise ValueError(f"replay: 'start' must be [x, y, z] or an object with 'position', got {start!r}")
    try:
        pilot = SequencePilot(worst["actions"])
    except (ValueError, TypeError) as exc:
        raise ValueError(f"replay: 'actions': {exc}") from None
    if shielded is None:
        shielded = data.get("shield") is not None
    room = data.get("room")
    setup = AttackSetup(
        scenario=str(data.get("scenario", "default")),
        room=_room_dict(room) if room is not None else None,
        vehicle=_replay_vehicle(data),
        shield_config=dict(data.get("shield_config") or {}),
        disturbances=check_disturbances(data.get("disturbances")),
        steps=len(pilot.actions),
        sensor=_replay_sensor(data),
    )
    if video is not None:
        from aca_gym.agents.runs import check_video_path

        check_video_path(video)
    env = setup.make_env(bool(shielded), render_mode="rgb_array" if video is not None else None)
    try:
        from aca_gym.agents.evaluation import run_episode

        rec = run_episode(
            env, pilot, int(seed), options={k: list(v) for k, v in start.items()}, record_frames=video is not None
        )
    finally:
        env.close()
    if video is not None:
        from aca_gym.agents.runs import write_video

        write_video(video, rec.frames)
    recorded = worst.get("clearance")
    from aca_gym.agents.runs import shield_record
    from aca_gym.shields.config import ShieldConfig

    name = (data.get("shield") or "recorded") if shielded else None
    which = shield_record(name, ShieldConfig.load(setup.shield_config or None) if shielded else None)
    return {
        "clearance": float(rec.min_clearance),
        "collision": bool(rec.collision),
        "steps": int(rec.steps),
        "shielded": bool(shielded),
        "recorded": None if recorded is None else float(recorded),
        **which,
    }
