"""One evaluation loop for anything with ``predict`` (scripted operators and SB3 models alike).

As in stable-baselines3's ``common/evaluation.py``, the policy only needs
``predict(obs, state=None, episode_start=None, deterministic=True) -> (action, state)``.  A scripted
:class:`~aca_gym.agents.operators.Operator` is additionally told the room and the seed of each episode.

Episode ``i`` of a run with seed ``S`` resets the env with ``seed=S + i`` (and the operator with the same
seed), so a shielded and an unshielded run with the same ``S`` fly the same episodes (``--compare``).

The summary of a run (:func:`summarize_run`) has the keys of the ``aca-gym evaluate --json`` contract:
``policy, scenario, shield, episodes, seed, collision_episodes, collision_rate, collision_rate_ucb95,
success_rate, mean_return, steps, intervention_rate, delta_u_norm {mean, p95, max}, min_clearance,
fallbacks``.  ``delta_u_norm`` is taken over every step of the run (steps without intervention count as
0), in physical units (``|du|`` of ``(m/s, rad, rad)``); ``intervention_rate`` is the share of steps with
``du != 0``; ``fallbacks`` counts steps on which the shield used its fallback command.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from aca_gym.agents.belief_plot import find_sensed_map, overlay_belief, take_belief
from aca_gym.agents.interrupts import DeferredInterrupt, active_interrupt
from aca_gym.metrics import binomial_upper_bound, format_fixed, summarize

__all__ = [
    "Policy",
    "StepTally",
    "EpisodeRecord",
    "EvaluationInterrupted",
    "run_episode",
    "evaluate",
    "summarize_run",
    "format_table",
    "CSV_COLUMNS",
    "csv_row",
    "shield_label",
]


class Policy(Protocol):
    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]: ...


@dataclass
class StepTally:
    """Counts of 0.02 s control steps, read from each step's ``info``; the one place that reads
    ``info["shield"]`` and :class:`~aca_gym.agents.wrappers.ActionRepeat`'s ``info["substeps"]``.

    ``collision`` is the env's own flag (the shield only adds ``info["shield"]``); ``min_clearance`` (m)
    is the least ``info["clearance"]`` seen (``inf`` before any).
    """

    steps: int = 0
    intervened: int = 0
    fallback: int = 0
    delta_u_norm_sum: float = 0.0
    collision: bool = False
    success: bool = False
    min_clearance: float = float("inf")
    #: per component |du_vz| (m/s), |du_roll|, |du_pitch| (rad), summed over the control steps.
    delta_u_abs_sum: np.ndarray = field(default_factory=lambda: np.zeros(3))
    #: the last :meth:`add`'s per component |du| (m/s, rad, rad; summed over its substeps).
    last_delta_u_abs: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def add(self, info: dict[str, Any]) -> float:
        """Count one env step's ``info`` (several control steps behind ``ActionRepeat``).

        Returns
        -------
        float
            The step's |du| (physical units; summed over the substeps; 0 without a shield).  Its per component
            magnitudes are in :attr:`last_delta_u_abs`.
        """
        self.collision |= bool(info.get("collision", False))
        self.success |= bool(info.get("is_success", False))
        if "clearance" in info:
            self.min_clearance = min(self.min_clearance, float(info["clearance"]))
        sub = info.get("substeps")
        du_abs = np.zeros(3)
        if sub is not None:
            steps, intervened, fallback = int(sub["steps"]), int(sub["intervened"]), int(sub["fallback"])
            du = float(sub["delta_u_norm_sum"])
            du_abs = np.asarray(sub.get("delta_u_abs_sum", du_abs), dtype=np.float64)
        else:
            shield = info.get("shield")
            steps = 1
            if shield is None:
                intervened, fallback, du = 0, 0, 0.0
            else:
                intervened, fallback = int(bool(shield["intervened"])), int(bool(shield["fallback"]))
                du = float(shield["delta_u_norm"])
                if "delta_u" in shield:
                    du_abs = np.abs(np.asarray(shield["delta_u"], dtype=np.float64).reshape(3))
        self.steps += steps
        self.intervened += intervened
        self.fallback += fallback
        self.delta_u_norm_sum += du
        self.last_delta_u_abs = du_abs
        self.delta_u_abs_sum = self.delta_u_abs_sum + du_abs
        return du

    def substeps(self) -> dict[str, Any]:
        """The counts as ``ActionRepeat``'s ``info["substeps"]``: steps, intervened, fallback, delta_u_norm_sum,
        delta_u_abs_sum (per component, m/s, rad, rad)."""
        return {
            "steps": self.steps,
            "intervened": self.intervened,
            "fallback": self.fallback,
            "delta_u_norm_sum": self.delta_u_norm_sum,
            "delta_u_abs_sum": self.delta_u_abs_sum.copy(),
        }


@dataclass
class EpisodeRecord:
    """What happened in one episode; per-step arrays have one row per control step (0.02 s)."""

    seed: int
    steps: int = 0
    episode_return: float = 0.0
    collision: bool = False
    success: bool = False
    min_clearance: float = float("inf")
    intervened_steps: int = 0
    fallback_steps: int = 0
    room: Any = None
    #: positions (steps + 1, 3) m, including the start.
    positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    #: the policy's normalised command (steps, 3).
    commands: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    #: the normalised command actually applied (steps, 3): the shield's output, or the command.
    applied: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    #: |du| per step (steps,), physical units; zeros without a shield.
    delta_u_norms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: |du| per step and component (steps, 3): |du_vz| (m/s), |du_roll|, |du_pitch| (rad); zeros without a shield.
    delta_u_abs: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    #: video frames of the episode (only when recorded; behind a sensed shield with its map as an inset).
    frames: list = field(default_factory=list)
    #: behind a sensed shield: its map at the episode's end, the layer at the path's median altitude
    #: (:class:`~aca_gym.agents.belief_plot.BeliefSlice`, a small uint8 array); None otherwise.
    belief: Any = None


class EvaluationInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`evaluate`; ``records`` holds the episodes finished before it."""

    def __init__(self, records: list[EpisodeRecord]):
        super().__init__(f"interrupted after {len(records)} finished episodes")
        self.records = records


def _is_operator(policy: Any) -> bool:
    from aca_gym.agents.operators import Operator

    return isinstance(policy, Operator)


def run_episode(
    env: Any,
    policy: Policy,
    seed: int,
    *,
    deterministic: bool = True,
    record_frames: bool = False,
    options: dict[str, Any] | None = None,
    max_steps: int | None = None,
    interrupt: DeferredInterrupt | None = None,
) -> EpisodeRecord:
    """Fly one episode of ``env`` with ``policy`` from ``env.reset(seed=seed)``.

    Parameters
    ----------
    env : gymnasium.Env
        ``ACARoom-v0``, possibly shielded (then ``info["shield"]`` is read).
    policy : Policy
        Anything with SB3's ``predict``.
    seed : int
        Seed of the env's reset (and of a scripted operator's choices).
    record_frames : bool
        Keep ``env.render()`` frames (the env must have ``render_mode="rgb_array"``).
    options : dict, optional
        ``reset`` options (``position``, ``velocity``, ``goal``), e.g. for the paper's experiments.
    max_steps : int, optional
        Stop after this many env steps even if the episode has not ended (>= 1); None: until it ends.
    interrupt : DeferredInterrupt, optional
        Checked after every step: a deferred Ctrl-C raises KeyboardInterrupt between steps; default: the
        innermost one installed (:func:`~aca_gym.agents.interrupts.active_interrupt`), if any.
    """
    if max_steps is not None and (not isinstance(max_steps, (int, np.integer)) or max_steps < 1):
        raise ValueError(f"max_steps must be an integer >= 1 or None, got {max_steps!r}")
    interrupt = interrupt if interrupt is not None else active_interrupt()
    obs, info = env.reset(seed=seed, options=options)
    if _is_operator(policy):
        policy.reset(room=env.unwrapped.room, seed=seed)
    rec = EpisodeRecord(seed=seed, room=env.unwrapped.room)
    tally = StepTally(min_clearance=float(info["clearance"]))
    positions = [np.asarray(info["state"][:3], dtype=np.float64)]
    commands, applied, du_norms, du_abs = [], [], [], []
    state, episode_start = None, np.ones((1,), dtype=bool)
    sensed = find_sensed_map(env) is not None
    if record_frames:
        rec.frames.append(_frame(env, positions[-1], sensed))
    done = False
    while not done and (max_steps is None or rec.steps < max_steps):
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
        action = np.asarray(action, dtype=np.float32).reshape(3)
        episode_start = np.zeros((1,), dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        done = bool(terminated or truncated)
        rec.steps += 1
        rec.episode_return += float(reward)
        du_norms.append(tally.add(info))
        du_abs.append(tally.last_delta_u_abs)
        positions.append(np.asarray(info["state"][:3], dtype=np.float64))
        commands.append(action)
        shield = info.get("shield")
        applied.append(action if shield is None else np.asarray(shield["action"], dtype=np.float32))
        if record_frames:
            rec.frames.append(_frame(env, positions[-1], sensed))
        if interrupt is not None:
            interrupt.check()
    rec.collision, rec.success, rec.min_clearance = tally.collision, tally.success, tally.min_clearance
    rec.intervened_steps, rec.fallback_steps = tally.intervened, tally.fallback
    rec.positions = np.asarray(positions)
    rec.commands = np.asarray(commands, dtype=np.float32).reshape(-1, 3)
    rec.applied = np.asarray(applied, dtype=np.float32).reshape(-1, 3)
    rec.delta_u_norms = np.asarray(du_norms, dtype=np.float64)
    rec.delta_u_abs = np.asarray(du_abs, dtype=np.float64).reshape(-1, 3)
    if sensed:
        rec.belief = take_belief(env, float(np.median(rec.positions[:, 2])))
    return rec


def _frame(env: Any, position: np.ndarray, sensed: bool) -> np.ndarray:
    """``env.render()``; behind a sensed shield with the map's layer at the vehicle's height as an inset
    (framed on the room, 0.2 m around it, so the inset keeps its scale)."""
    frame = env.render()
    if not sensed:
        return frame
    lx, ly, _ = env.unwrapped.room.size
    belief = take_belief(env, float(position[2]), window=(-0.2, lx + 0.2, -0.2, ly + 0.2))
    return frame if belief is None else overlay_belief(frame, belief, position)


def evaluate(
    env: Any,
    policy: Policy,
    episodes: int,
    seed: int = 0,
    *,
    deterministic: bool = True,
    video_episodes: int = 0,
    on_episode: Callable[[EpisodeRecord], None] | None = None,
) -> list[EpisodeRecord]:
    """Fly ``episodes`` episodes with seeds ``seed, seed + 1, ...``; return their records.

    Parameters
    ----------
    episodes : int
        Number of episodes, >= 1.
    video_episodes : int
        Record frames for the first this many episodes.
    on_episode : callable, optional
        Called with each finished record (a progress bar, a per-episode print).

    Raises
    ------
    EvaluationInterrupted
        On Ctrl-C (deferred to the end of the current step, see :mod:`aca_gym.agents.interrupts`), with the
        finished episodes; the episode in flight is dropped.
    """
    if not isinstance(episodes, (int, np.integer)) or isinstance(episodes, bool) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    records: list[EpisodeRecord] = []
    with DeferredInterrupt() as interrupt:
        try:
            for i in range(int(episodes)):
                interrupt.check()
                rec = run_episode(
                    env,
                    policy,
                    seed + i,
                    deterministic=deterministic,
                    record_frames=i < video_episodes,
                    interrupt=interrupt,
                )
                records.append(rec)
                if on_episode is not None:
                    on_episode(rec)
        except KeyboardInterrupt:
            raise EvaluationInterrupted(records) from None
    return records


def summarize_run(
    records: list[EpisodeRecord], *, policy: str, scenario: str, shield: bool | str | None, seed: int, **extra: Any
) -> dict[str, Any]:
    """The ``--json`` row of a run (keys in the module docstring), plus ``extra`` keys (e.g. ``tau``,
    ``shield_hash``).  ``shield``: the shield's name (``aca-gym evaluate`` records it), None when off, or a
    bool (on / off, for callers that do not name it)."""
    n = len(records)
    if n == 0:
        raise ValueError("summarize_run needs at least one episode record")
    collisions = sum(r.collision for r in records)
    steps = sum(r.steps for r in records)
    du = np.concatenate([r.delta_u_norms for r in records])
    return {
        "policy": policy,
        "scenario": scenario,
        "shield": shield if isinstance(shield, str) or shield is None else bool(shield),
        "episodes": n,
        "seed": int(seed),
        "collision_episodes": int(collisions),
        "collision_rate": collisions / n,
        "collision_rate_ucb95": binomial_upper_bound(int(collisions), n),
        "success_rate": sum(r.success for r in records) / n,
        "mean_return": float(np.mean([r.episode_return for r in records])),
        "steps": int(steps),
        "intervention_rate": sum(r.intervened_steps for r in records) / max(steps, 1),
        "delta_u_norm": summarize(du),
        "min_clearance": float(min(r.min_clearance for r in records)),
        "fallbacks": int(sum(r.fallback_steps for r in records)),
        **extra,
    }


#: Columns of the ``--csv`` file (``delta_u_norm`` flattened).
CSV_COLUMNS = (
    "policy",
    "scenario",
    "shield",
    "shield_hash",
    "episodes",
    "seed",
    "collision_episodes",
    "collision_rate",
    "collision_rate_ucb95",
    "success_rate",
    "mean_return",
    "steps",
    "intervention_rate",
    "delta_u_norm_mean",
    "delta_u_norm_p95",
    "delta_u_norm_max",
    "min_clearance",
    "fallbacks",
)


def csv_row(run: dict[str, Any]) -> dict[str, Any]:
    """A run flattened to :data:`CSV_COLUMNS`."""
    flat = {"shield_hash": None, **{k: run[k] for k in CSV_COLUMNS if k in run}}
    for stat, value in run["delta_u_norm"].items():
        flat[f"delta_u_norm_{stat}"] = value
    return {k: flat[k] for k in CSV_COLUMNS}


_TABLE = (  # header, width, formatter
    ("policy", 18, lambda r: r["policy"]),
    ("scenario", 22, lambda r: r["scenario"]),
    ("shield", 7, lambda r: shield_label(r)),
    ("shield_hash", 12, lambda r: r.get("shield_hash") or "-"),
    ("eps", 5, lambda r: f"{r['episodes']}"),
    ("coll", 5, lambda r: f"{r['collision_episodes']}"),
    ("rate", 6, lambda r: f"{r['collision_rate']:.3f}"),
    ("ucb95", 6, lambda r: f"{r['collision_rate_ucb95']:.3f}"),
    ("succ", 5, lambda r: f"{r['success_rate']:.2f}"),
    ("return", 8, lambda r: f"{r['mean_return']:.1f}"),
    ("interv", 6, lambda r: f"{r['intervention_rate']:.3f}"),
    ("du_mean", 7, lambda r: f"{r['delta_u_norm']['mean']:.3f}"),
    ("du_p95", 7, lambda r: f"{r['delta_u_norm']['p95']:.3f}"),
    ("du_max", 7, lambda r: f"{r['delta_u_norm']['max']:.3f}"),
    ("min_clr", 7, lambda r: format_fixed(r["min_clearance"])),
    ("fallbk", 6, lambda r: f"{r['fallbacks']}"),
)


def shield_label(run: dict[str, Any]) -> str:
    """A run's shield for a table or a legend: its name, ``on`` for an unnamed one, ``off``."""
    shield = run["shield"]
    return shield if isinstance(shield, str) else ("on" if shield else "off")


def format_table(runs: list[dict[str, Any]]) -> str:
    """A fixed-width text table, one row per run (columns: see ``aca-gym evaluate --help``)."""
    lines = [" ".join(f"{h:>{w}}" if i > 3 else f"{h:<{w}}" for i, (h, w, _) in enumerate(_TABLE))]
    for run in runs:
        lines.append(
            " ".join(f"{fmt(run):>{w}}" if i > 3 else f"{fmt(run):<{w}}" for i, (_, w, fmt) in enumerate(_TABLE))
        )
    return "\n".join(lines)
