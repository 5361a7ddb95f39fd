"""``aca-gym compare``: shields head to head on the same seeded episodes (docs/compare.md).

For each shield (a bundled config name such as ``default``, ``paper``, ``stop``, ``cp``, ``cbf``, a YAML path,
or ``none`` for no shield), every operator of :data:`aca_gym.agents.battery.OPERATORS` flies ``episodes``
episodes in each scenario, with seeds ``seed, seed + 1, ...`` (the same episodes for every shield), through
:func:`aca_gym.agents.battery.fly_operator` (the one episode loop, :func:`~aca_gym.agents.evaluation.run_episode`).
Per shield the result holds:

* collisions: episodes with a collision, the rate and its one-sided 95% upper bound (Clopper-Pearson);
* ``|du|`` over every control step (0 on pass-through): mean and 95th percentile (physical units), and per
  component (``delta_u_abs``: |du_vz| in m/s, |du_roll| and |du_pitch| in rad), which the charts plot;
* reckless-beeline: goal successes and *frozen* episodes: not at the goal, and some window of
  :data:`FROZEN_SECONDS` (5 s) in which the distance to the goal shrank by less than
  :data:`FROZEN_PROGRESS` (0.1 m) -- the pilot pushes for the goal and the filter holds the vehicle;
* the oblique approach of Fig. 5 (:func:`aca_gym.agents.experiments.run_experiment` ``"oblique"``): the
  tangential speed while sliding along the wall (m/s), the steps spent sliding, collision, clearance;
* decision time: wall-clock time of the filter's ``decide`` per control step (us), median and p95
  (host-dependent; the machine's load shows in it);
* the attack (:func:`aca_gym.agents.adversary.attack`, CMA-ES with ``attack_budget`` rollouts per
  scenario; 0 skips it): rollouts, collisions, least clearance.

Importing this module imports nothing heavy (argparse, dataclasses and typing only).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aca_gym.agents.progress import step_bar
from aca_gym.arg_types import int_at_least

__all__ = [
    "DEFAULT_SHIELDS",
    "FROZEN_SECONDS",
    "FROZEN_PROGRESS",
    "TABLE_COLUMNS",
    "ROW_COLUMNS",
    "DU_COMPONENTS",
    "CompareTask",
    "fly_task",
    "frozen",
    "compare",
    "format_compare_table",
    "plot_compare",
    "add_compare_arguments",
    "run_compare",
    "step_bar",
    "COMPARE_HELP",
]

COMPARE_HELP = "shields head to head on the same seeded episodes (collisions, |du|, beeline, slide, timing, attack)"
#: The shields compared by default.
DEFAULT_SHIELDS = ("default", "paper", "stop", "cp", "cbf")
#: The pseudo-shield name that flies without a shield.
NO_SHIELD = "none"
#: A beeline episode is frozen if, not at the goal, the distance to it shrinks by less than FROZEN_PROGRESS (m)
#: over some FROZEN_SECONDS (s) window.
FROZEN_SECONDS = 5.0
FROZEN_PROGRESS = 0.1
#: Flight time (s) of one compare episode (the safety battery's).
EPISODE_SECONDS = 20.0
#: Columns of the printed table and of ``rows`` in the JSON.
TABLE_COLUMNS = (
    "shield",
    "episodes",
    "collisions",
    "collision_ucb95",
    "du_mean",
    "du_p95",
    "beeline_success",
    "beeline_frozen",
    "slide_speed",
    "slide_steps",
    "decision_us_median",
    "decision_us_p95",
    "attack_collisions",
    "attack_rollouts",
    "attack_min_clearance",
)
#: The correction's components, as ``delta_u_abs`` names them, and their units.
DU_COMPONENTS = (("vz", "m/s"), ("roll", "rad"), ("pitch", "rad"))
#: Columns of ``rows`` in the JSON beyond the printed ones: mean and p95 of |du| per component.
DU_COMPONENT_COLUMNS = tuple(f"du_{c}_{stat}" for c, _ in DU_COMPONENTS for stat in ("mean", "p95"))
#: Every key of a row of ``rows`` (the JSON's ``columns``): the printed columns, then the per component |du|.
ROW_COLUMNS = TABLE_COLUMNS + DU_COMPONENT_COLUMNS


@dataclass(frozen=True)
class CompareTask:
    """One episode: ``operator`` in ``scenario`` behind ``shield`` (a config name/path or ``none``), seeded."""

    scenario: str
    shield: str
    operator: str
    seed: int
    seconds: float = EPISODE_SECONDS


def _build_env(scenario: str, shield: str) -> tuple[Any, list[float]]:
    """The battery's env of ``scenario`` behind ``shield``, with the filter's ``decide`` timed into a list (s)."""
    import gymnasium

    from aca_gym.agents.battery import make_env

    times: list[float] = []
    env = make_env(scenario, None if shield == NO_SHIELD else {"config": shield})
    if shield == NO_SHIELD:
        return env, times

    class _Timed(gymnasium.Wrapper):
        """Times the shield filter's ``decide`` (the filter is rebuilt on every reset)."""

        def reset(self, **kwargs: Any) -> Any:
            out = self.env.reset(**kwargs)
            filt = self.env.filter
            decide = filt.decide

            def timed(state: Any, command: Any) -> Any:
                started = time.perf_counter()
                decision = decide(state, command)
                times.append(time.perf_counter() - started)
                return decision

            filt.decide = timed
            return out

    return _Timed(env), times


def frozen(distances: Any, dt: float, success: bool) -> bool:
    """Whether a flight is frozen: not a success, and in some window of :data:`FROZEN_SECONDS` the distance
    to the goal (m, one per control step, ``dt`` s apart) shrank by less than :data:`FROZEN_PROGRESS`."""
    import numpy as np

    d = np.asarray(distances, dtype=np.float64)
    window = int(round(FROZEN_SECONDS / dt))
    if success or d.size <= window:
        return False
    ahead = np.lib.stride_tricks.sliding_window_view(d, window + 1)
    return bool(np.any(ahead[:, 0] - ahead.min(axis=1) < FROZEN_PROGRESS))


def fly_task(task: CompareTask) -> dict[str, Any]:
    """Fly one :class:`CompareTask`; the episode's numbers (picklable, for any backend).

    Returns
    -------
    dict
        ``collision``, ``success``, ``min_clearance`` (m), ``steps``, ``intervened``, ``fallbacks``,
        ``du`` (|du| per control step), ``du_abs`` (per control step ``[|du_vz| m/s, |du_roll| rad,
        |du_pitch| rad]``), ``decide_s`` (s per decision), ``frozen`` (beeline only, else None).
    """
    import numpy as np

    from aca_gym.agents.backends import cached
    from aca_gym.agents.battery import fly_operator

    env, times = cached(("compare", task.scenario, task.shield), lambda: _build_env(task.scenario, task.shield))
    start = len(times)
    rec = fly_operator(env, task.operator, task.seed, task.seconds)
    is_frozen = None
    if task.operator == "reckless-beeline":
        goal = np.asarray(env.unwrapped.goal, dtype=np.float64)
        is_frozen = frozen(np.linalg.norm(rec.positions - goal, axis=1), env.unwrapped.control_dt, rec.success)
    decide = times[start:]
    del times[start:]
    return {
        "collision": bool(rec.collision),
        "success": bool(rec.success),
        "min_clearance": float(rec.min_clearance),
        "steps": int(rec.steps),
        "intervened": int(rec.intervened_steps),
        "fallbacks": int(rec.fallback_steps),
        "du": rec.delta_u_norms.astype(float).tolist(),
        "du_abs": rec.delta_u_abs.astype(float).tolist(),
        "decide_s": list(decide),
        "frozen": is_frozen,
    }


def _check_names(label: str, names: Sequence[str], known: Sequence[str] | None = None) -> list[str]:
    names = [str(n).strip() for n in names]
    if not names or any(not n for n in names):
        raise ValueError(f"{label}: give at least one name, comma-separated, got {list(names)}")
    if len(set(names)) != len(names):
        raise ValueError(f"{label}: a name appears twice in {names}")
    if known is not None:
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ValueError(f"{label}: unknown {unknown}; known: {', '.join(known)}")
    return names


def _check_shields(shields: Sequence[str]) -> list[str]:
    """Every name loads (``ShieldConfig.load``) or is ``none``; errors name ``shields``."""
    from aca_gym.shields.config import ShieldConfig

    names = _check_names("shields", shields)
    for name in names:
        if name != NO_SHIELD:
            try:
                ShieldConfig.load(name)
            except (ValueError, TypeError, OSError) as exc:
                raise ValueError(f"shields: {name!r} is not a shield config ({exc})") from None
    return names


def _summarize_shield(episodes: list[dict[str, Any]], scenarios: Sequence[str], tasks: list[CompareTask]) -> dict:
    import numpy as np

    from aca_gym.metrics import binomial_upper_bound, summarize

    n = len(episodes)
    collisions = sum(e["collision"] for e in episodes)
    steps = sum(e["steps"] for e in episodes)
    du = np.concatenate([np.asarray(e["du"], dtype=np.float64) for e in episodes]) if episodes else np.zeros(0)
    du_abs = np.concatenate([np.asarray(e["du_abs"], dtype=np.float64).reshape(-1, 3) for e in episodes])
    decide = np.concatenate([np.asarray(e["decide_s"], dtype=np.float64) for e in episodes]) * 1e6
    beeline = [e for e in episodes if e["frozen"] is not None]
    per_scenario = {
        s: {
            "episodes": sum(1 for t in tasks if t.scenario == s),
            "collision_episodes": sum(e["collision"] for t, e in zip(tasks, episodes, strict=True) if t.scenario == s),
        }
        for s in scenarios
    }
    per_pair: dict[str, dict[str, int]] = {}
    for t, e in zip(tasks, episodes, strict=True):
        pair = per_pair.setdefault(f"{t.scenario}/{t.operator}", {"episodes": 0, "collision_episodes": 0})
        pair["episodes"] += 1
        pair["collision_episodes"] += int(e["collision"])
    return {
        "episodes": n,
        "collision_episodes": int(collisions),
        "collision_rate": collisions / max(n, 1),
        "collision_rate_ucb95": binomial_upper_bound(int(collisions), n),
        "min_clearance": float(min(e["min_clearance"] for e in episodes)),
        "steps": int(steps),
        "intervention_rate": sum(e["intervened"] for e in episodes) / max(steps, 1),
        "fallbacks": int(sum(e["fallbacks"] for e in episodes)),
        "delta_u_norm": summarize(du),
        "delta_u_abs": {c: summarize(du_abs[:, j]) for j, (c, _) in enumerate(DU_COMPONENTS)},
        "beeline": {
            "episodes": len(beeline),
            "successes": int(sum(e["success"] for e in beeline)),
            "success_rate": sum(e["success"] for e in beeline) / len(beeline) if beeline else None,
            "frozen": int(sum(bool(e["frozen"]) for e in beeline)) if beeline else None,
        },
        "decision_time_us": {
            "decisions": int(decide.size),
            "median": float(np.median(decide)) if decide.size else None,
            "p95": float(np.percentile(decide, 95)) if decide.size else None,
        },
        "per_scenario": per_scenario,
        "per_pair": per_pair,
    }


def _oblique(shield: str, seed: int) -> dict[str, Any]:
    """The Fig. 5 oblique approach behind ``shield`` (``none``: the experiment's unshielded run)."""
    from aca_gym.agents.experiments import run_experiment

    result = run_experiment("oblique", seed=seed, shield_config=None if shield == NO_SHIELD else shield)
    run = next(r for r in result["runs"] if r["shield"] == (shield != NO_SHIELD))
    return {
        "collision": bool(run["collision"]),
        "min_clearance": float(run["min_clearance"]),
        "sliding_steps": int(run["sliding_steps"]),
        "tangential_speed": float(run["tangential_speed_while_sliding"]),
        "normal_speed": float(run["normal_speed_while_sliding"]),
    }


def _attack(shield: str, scenarios: Sequence[str], budget: int, seed: int) -> dict[str, Any] | None:
    """CMA-ES with ``budget`` rollouts per scenario against ``shield``; None if ``budget`` is 0."""
    if budget == 0:
        return None
    from aca_gym.agents.adversary import attack

    rollouts, collisions, least = 0, 0, float("inf")
    for scenario in scenarios:
        kwargs: dict[str, Any] = (
            {"shielded": False} if shield == NO_SHIELD else {"shield": shield, "unshielded_baseline": False}
        )
        res = attack("cma", scenario=scenario, budget=budget, seed=seed, **kwargs)
        rollouts += int(res["rollouts"])
        collisions += int(res["collisions"])
        least = min(least, float(res["min_clearance"]))
    return {"method": "cma", "budget": budget, "rollouts": rollouts, "collisions": collisions, "min_clearance": least}


def _row(name: str, r: dict[str, Any]) -> dict[str, Any]:
    attack = r.get("attack")
    oblique = r.get("oblique") or {"tangential_speed": None, "sliding_steps": None}
    return {
        "shield": name,
        "episodes": r["episodes"],
        "collisions": r["collision_episodes"],
        "collision_ucb95": r["collision_rate_ucb95"],
        "du_mean": r["delta_u_norm"]["mean"],
        "du_p95": r["delta_u_norm"]["p95"],
        "beeline_success": r["beeline"]["success_rate"],
        "beeline_frozen": r["beeline"]["frozen"],
        "slide_speed": oblique["tangential_speed"],
        "slide_steps": oblique["sliding_steps"],
        "decision_us_median": r["decision_time_us"]["median"],
        "decision_us_p95": r["decision_time_us"]["p95"],
        "attack_collisions": None if attack is None else attack["collisions"],
        "attack_rollouts": None if attack is None else attack["rollouts"],
        "attack_min_clearance": None if attack is None else attack["min_clearance"],
        **{f"du_{c}_{stat}": r["delta_u_abs"][c][stat] for c, _ in DU_COMPONENTS for stat in ("mean", "p95")},
    }


def compare(
    shields: Sequence[str] = DEFAULT_SHIELDS,
    episodes: int = 10,
    scenarios: Sequence[str] = ("default",),
    *,
    seed: int = 0,
    operators: Sequence[str] | None = None,
    seconds: float = EPISODE_SECONDS,
    attack_budget: int = 20,
    backend: str = "serial",
    address: str | None = None,
    jobs: int | None = None,
    progress: Callable[[str], None] | None = None,
    progress_bar: bool = False,
) -> dict[str, Any]:
    """Compare shields on the same seeded episodes; the result dict (module docstring, docs/compare.md).

    Parameters
    ----------
    shields : sequence of str
        Shield config names or YAML paths; ``none`` flies unshielded.
    episodes : int
        Episodes per operator and scenario, >= 1 (seeds ``seed, ..., seed + episodes - 1``).
    scenarios : sequence of str
        Bundled scenario names or YAML paths.
    seed : int
        First seed, >= 0.
    operators : sequence of str, optional
        Scripted operators; default :data:`aca_gym.agents.battery.OPERATORS` (reckless-beeline among them).
    seconds : float
        Flight time of each episode (s), > 0.
    attack_budget : int
        CMA-ES rollouts per scenario and shield, >= 0 (0: no attack).
    backend, address, jobs
        Where the episodes run (:mod:`aca_gym.agents.backends`); the results other than the timings do not
        depend on it.
    progress : callable, optional
        Called with a line of text as each phase starts.
    progress_bar : bool
        A tqdm bar on stderr over the episodes, then the oblique approaches and attacks.

    Returns
    -------
    dict
        The result; on Ctrl-C (deferred to a step boundary) the episodes, approaches and attacks finished
        so far, with ``"interrupted": True`` (a shield with no finished episode is left out of ``rows``; a
        phase not reached is None).

    Raises
    ------
    ValueError
        Naming the argument.
    """
    import math

    from aca_gym.agents.backends import check_backend, map_episodes
    from aca_gym.agents.battery import OPERATORS
    from aca_gym.agents.operators import operator_names
    from aca_gym.scenario import ScenarioConfig

    names = _check_shields(shields)
    for label, value, low in (("episodes", episodes, 1), ("seed", seed, 0), ("attack_budget", attack_budget, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{label} must be an integer >= {low}, got {value!r}")
    if not isinstance(seconds, (int, float)) or not math.isfinite(seconds) or seconds <= 0:
        raise ValueError(f"seconds must be a finite number > 0, got {seconds!r}")
    scenarios = _check_names("scenarios", scenarios)
    for s in scenarios:
        try:
            ScenarioConfig.load(s)
        except (ValueError, TypeError, OSError) as exc:
            raise ValueError(f"scenarios: {s!r} is not a scenario ({exc})") from None
    ops = _check_names("operators", operators if operators is not None else OPERATORS, operator_names())
    backend, address, jobs = check_backend(backend, address, jobs)
    say = progress or (lambda _msg: None)
    tasks = [
        CompareTask(scenario, name, op, seed + i, float(seconds))
        for name in names
        for scenario in scenarios
        for op in ops
        for i in range(episodes)
    ]
    say(
        f"compare: {len(tasks)} episodes ({len(names)} shields x {len(scenarios)} scenarios x {len(ops)} operators "
        f"x {episodes}) on {backend}"
    )
    from aca_gym.agents.backends import MapInterrupted
    from aca_gym.agents.interrupts import DeferredInterrupt
    from aca_gym.agents.runs import shield_record
    from aca_gym.shields.config import ShieldConfig

    if any(name != NO_SHIELD for name in names):
        from aca_gym.numba_cache import announce_cold_cache

        announce_cold_cache()
    bar = step_bar(progress_bar, len(tasks) + len(names) * (1 + (attack_budget > 0)), "compare")
    flown: dict[int, dict[str, Any]] = {}
    extras: dict[str, dict[str, Any]] = {name: {"oblique": None, "attack": None} for name in names}
    interrupted = False
    try:
        with DeferredInterrupt():
            try:
                out = map_episodes(
                    fly_task, tasks, backend=backend, address=address, jobs=jobs, on_result=lambda i, r: bar(1)
                )
            except MapInterrupted as exc:
                flown.update(zip(exc.indices, exc.results, strict=True))
                raise
            flown.update(enumerate(out))
            for name in names:
                say(f"compare: {name}: oblique approach")
                extras[name]["oblique"] = _oblique(name, seed)
                bar(1)
                if attack_budget:
                    say(f"compare: {name}: CMA-ES attack, {attack_budget} rollouts per scenario")
                    extras[name]["attack"] = _attack(name, scenarios, attack_budget, seed)
                    bar(1)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar(0, close=True)
    per = len(tasks) // len(names)
    results: dict[str, Any] = {}
    for k, name in enumerate(names):
        mine = [i for i in range(k * per, (k + 1) * per) if i in flown]
        if not mine:
            continue  # interrupted before any of its episodes finished
        summary = _summarize_shield([flown[i] for i in mine], scenarios, [tasks[i] for i in mine])
        which = shield_record(None, None) if name == NO_SHIELD else shield_record(name, ShieldConfig.load(name))
        results[name] = {**summary, **extras[name], **which}
    return {
        "shields": names,
        "scenarios": list(scenarios),
        "operators": list(ops),
        "episodes": episodes,
        "seed": seed,
        "seconds": float(seconds),
        "attack_budget": attack_budget,
        "backend": backend,
        "frozen": {"seconds": FROZEN_SECONDS, "progress": FROZEN_PROGRESS},
        "columns": list(ROW_COLUMNS),
        "rows": [_row(name, results[name]) for name in results],
        "results": results,
        "interrupted": interrupted,
    }


def _cell(column: str, value: Any) -> str:
    from aca_gym.metrics import format_fixed

    if value is None:
        return "-"
    if column in ("shield",):
        return str(value)
    if isinstance(value, bool) or isinstance(value, int):
        return str(value)
    if column.startswith("decision"):
        return f"{value:.0f}"
    if column == "beeline_success":
        return f"{value:.2f}"
    return format_fixed(value, 3)


_HEADERS = {
    "shield": "shield",
    "episodes": "eps",
    "collisions": "coll",
    "collision_ucb95": "ucb95",
    "du_mean": "du_mean",
    "du_p95": "du_p95",
    "beeline_success": "bee_ok",
    "beeline_frozen": "frozen",
    "slide_speed": "slide",
    "slide_steps": "sl_stp",
    "decision_us_median": "t_med",
    "decision_us_p95": "t_p95",
    "attack_collisions": "att_col",
    "attack_rollouts": "att_n",
    "attack_min_clearance": "att_clr",
}


def format_compare_table(result: dict[str, Any]) -> str:
    """The fixed-width table of ``result["rows"]`` (decision times in us, speeds in m/s, clearance in m),
    then one line per shield naming its settings: ``settings NAME HASH`` (``-`` for ``none``; the hash of
    :func:`aca_gym.agents.runs.shield_record`, ``results[NAME]["shield_hash"]``)."""
    cells = [[_HEADERS[c] for c in TABLE_COLUMNS]]
    for row in result["rows"]:
        cells.append([_cell(c, row[c]) for c in TABLE_COLUMNS])
    widths = [max(len(line[i]) for line in cells) for i in range(len(TABLE_COLUMNS))]
    lines = [
        " ".join(
            cell.ljust(w) if i == 0 else cell.rjust(w) for i, (cell, w) in enumerate(zip(line, widths, strict=True))
        )
        for line in cells
    ]
    for row in result["rows"]:
        digest = result["results"].get(row["shield"], {}).get("shield_hash")
        lines.append(f"settings {row['shield'].ljust(widths[0])} {digest or '-'}")
    return "\n".join(lines)


def plot_compare(result: dict[str, Any], folder: str | Path) -> list[Path]:
    """The charts (PNG) of ``result`` into ``folder`` (created); the paths
    (:func:`aca_gym.agents.plots.plot_compare_charts`: rates with Clopper-Pearson intervals, units on every
    axis, decision time on a log scale)."""
    from aca_gym.agents.plots import plot_compare_charts

    return plot_compare_charts(result, folder)


# ---------------------------------------------------------------------------------------------- CLI
_non_negative, _positive = int_at_least(0), int_at_least(1)


def add_compare_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``aca-gym compare`` on ``parser``."""
    from aca_gym.agents.backends import add_backend_arguments

    parser.add_argument(
        "--shields",
        default=",".join(DEFAULT_SHIELDS),
        metavar="A,B,...",
        help=f"shield configs (names or YAML paths; 'none' = unshielded), default {','.join(DEFAULT_SHIELDS)}",
    )
    parser.add_argument("--episodes", type=_positive, default=10, help="episodes per operator and scenario (10)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--scenario", default=None, help="bundled scenario name or YAML path (default: default)")
    where.add_argument("--all-scenarios", action="store_true", help="every bundled scenario")
    parser.add_argument("--seed", type=_non_negative, default=0, help="first seed (0)")
    parser.add_argument(
        "--operators", default=None, metavar="A,B,...", help="scripted operators (default: the battery's eight)"
    )
    parser.add_argument(
        "--seconds", type=float, default=EPISODE_SECONDS, help=f"flight time per episode, s ({EPISODE_SECONDS:g})"
    )
    parser.add_argument(
        "--attack-budget", type=_non_negative, default=20, help="CMA-ES rollouts per scenario and shield (20; 0: none)"
    )
    parser.add_argument("--json", default=None, metavar="OUT.json", help="write the result (written atomically)")
    parser.add_argument("--plot", default=None, metavar="DIR", help="write bar charts (PNG) into this folder")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_backend_arguments(parser)


def run_compare(args: argparse.Namespace) -> int:
    """Run ``aca-gym compare`` from parsed arguments; print the table; 0 on success, 130 on Ctrl-C (the
    finished part printed and written, ``"interrupted": true``)."""
    from aca_gym.agents.backends import backend_from_args
    from aca_gym.atomic import write_json_atomic
    from aca_gym.cli import check_outputs
    from aca_gym.config import available_configs

    check_outputs(json=args.json, plot=("folder", args.plot))
    json_path, plot_dir = args.json, args.plot
    scenarios = available_configs("scenarios") if args.all_scenarios else [args.scenario or "default"]
    backend, address, jobs = backend_from_args(args)
    result = compare(
        [s for s in args.shields.split(",")],
        args.episodes,
        scenarios,
        seed=args.seed,
        operators=args.operators.split(",") if args.operators else None,
        seconds=args.seconds,
        attack_budget=args.attack_budget,
        backend=backend,
        address=address,
        jobs=jobs,
        progress=lambda msg: print(msg, file=sys.stderr, flush=True),
        progress_bar=not args.no_progress,
    )
    if result["rows"]:
        print(format_compare_table(result))
    if json_path is not None:
        write_json_atomic(json_path, result)
        print(f"wrote {json_path}")
    if plot_dir is not None and result["rows"]:
        for path in plot_compare(result, plot_dir):
            print(f"wrote {path}")
    if result["interrupted"]:
        kept = sum(r["episodes"] for r in result["results"].values())
        sys.stderr.write(f"aca-gym compare: interrupted; {kept} finished episodes kept\n")
        return 130
    return 0
