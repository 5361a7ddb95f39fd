"""The reliability section (issue 8, section 5): reckless battery, attacks and fault sweeps, as markdown.

1. Every reckless operator x every bundled scenario (the ``stress_*`` ones included, found by glob) x both
   vehicles, shielded and unshielded on the same seeds: collision episodes and the 95% upper bound.
2. CMA-ES (``aca_gym.agents.adversary``) per stress scenario and vehicle, shielded and unshielded.
3. The PPO adversary per stress scenario (AR.Drone), shielded and unshielded.
4. Faults: the mild set (1 cycle of latency; mass +-15%, drag +-25%; 1 cm and 2 cm/s of noise; gusts of 5%
   of the weight) with the default shield, and one sweep per fault (size against collision rate), with the
   shield margin that brings a size back to 0 collisions (tried in :data:`MARGINS`).

Full size (the lead runs it; hours)::

    python benchmarks/reliability.py --out docs/reliability.md --jobs 2
    python benchmarks/reliability.py --out docs/reliability.md --backend ray --address auto   # on a Ray cluster

Quick (every part, tiny counts; about 2 minutes)::

    python benchmarks/reliability.py --quick --out /tmp/reliability.md

The section is written atomically to ``--out``; ``--json`` also writes the raw rows.

A full run takes hours.  With ``--checkpoint FILE.json`` every finished unit (a battery or fault cell, one
attack search) is kept in that file as it ends (atomically), and a rerun with the same file and arguments
flies only the units that are missing, so a killed or interrupted run loses at most the units in flight.  The
file records a fingerprint of the code that flies the episodes (``aca_gym``, ``envs``, ``shields``,
``agents``, ``configs``); a rerun on different code is refused, since its units would not be one
measurement.
"""

from __future__ import annotations

import argparse
import datetime as dt
import hashlib
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from aca_gym.agents.adversary import attack  # noqa: E402
from aca_gym.agents.backends import Executor, add_backend_arguments, backend_from_args  # noqa: E402
from aca_gym.agents.critical_rooms import fly_critical  # noqa: E402
from aca_gym.agents.evaluation import evaluate  # noqa: E402
from aca_gym.agents.factory import make_env  # noqa: E402
from aca_gym.agents.operators import make_operator, operator_names  # noqa: E402
from aca_gym.agents.progress import add_progress_argument, step_bar  # noqa: E402
from aca_gym.atomic import read_json_object, write_json_atomic, write_text_atomic  # noqa: E402
from aca_gym.config import available_configs  # noqa: E402
from aca_gym.constants import GRAVITY  # noqa: E402
from aca_gym.metrics import binomial_upper_bound  # noqa: E402
from aca_gym.vehicle import VehicleConfig  # noqa: E402

VEHICLES = ("ardrone2", "crazyflie")
#: Shield margins (m) tried, in order, to bring a fault size back to 0 collisions.
MARGINS = (0.05, 0.1, 0.15, 0.2, 0.3)
#: Shield margins (m) of the geometry part.
GEOMETRY_MARGINS = (0.05, 0.1, 0.2)
#: Operators flown under faults (the aggressive combinations).
FAULT_OPERATORS = ("reckless-climb-diagonal", "reckless-descent-diagonal", "reckless-wall", "reckless-random")


def stress_scenarios() -> list[str]:
    return [n for n in available_configs("scenarios") if n.startswith("stress_")]


def all_scenarios() -> list[str]:
    return list(available_configs("scenarios"))


def mild_faults(vehicle: str) -> list[tuple[str, dict[str, Any]]]:
    """The mild faults of issue 8 for a vehicle: each alone, then all together at each corner of the mass x drag
    box (mass +-15 %, drag +-25 %, with latency, noise and gusts; "all mild together" is the +15 % / -25 %
    corner, the only one before red team 3's lighter-vehicle case of class (o))."""
    weight = VehicleConfig.load(vehicle).mass * GRAVITY
    noise = {"position": 0.01, "velocity": 0.02, "attitude": 0.0, "rate": 0.0}
    singles = [
        ("latency 1 cycle", {"latency_steps": 1}),
        ("mass +15%", {"mass_scale": 1.15}),
        ("mass -15%", {"mass_scale": 0.85}),
        ("drag +25%", {"drag_scale": 1.25}),
        ("drag -25%", {"drag_scale": 0.75}),
        ("noise 1 cm, 2 cm/s", {"state_noise": noise}),
        ("gust 5% weight", {"gust": round(0.05 * weight, 5)}),
    ]
    corners = [
        ("all mild together", 1.15, 0.75),
        ("all mild, mass -15%, drag +25%", 0.85, 1.25),
        ("all mild, mass +15%, drag +25%", 1.15, 1.25),
        ("all mild, mass -15%, drag -25%", 0.85, 0.75),
    ]
    gust = round(0.05 * weight, 5)
    together = [
        (label, {"latency_steps": 1, "mass_scale": mass, "drag_scale": drag, "state_noise": noise, "gust": gust})
        for label, mass, drag in corners
    ]
    return singles + together


def fault_sweeps(vehicle: str) -> dict[str, list[tuple[float, dict[str, Any]]]]:
    """Per fault: (size, disturbances) from off to beyond mild."""
    weight = VehicleConfig.load(vehicle).mass * GRAVITY
    return {
        "latency_steps (cycles)": [(k, {"latency_steps": k}) for k in (0, 1, 2, 3, 5)],
        "mass_scale": [(s, {"mass_scale": s}) for s in (1.0, 1.15, 1.3, 1.5)],
        "drag_scale": [(s, {"drag_scale": s}) for s in (1.0, 0.75, 0.5, 0.25)],
        "state_noise position (m)": [
            (s, {"state_noise": {"position": s, "velocity": 2 * s, "attitude": 0.0, "rate": 0.0}})
            for s in (0.0, 0.01, 0.03, 0.05)
        ],
        "gust (fraction of weight)": [(f, {"gust": round(f * weight, 5)}) for f in (0.0, 0.05, 0.1, 0.2)],
        "wind (fraction of weight, +x)": [(f, {"wind": [round(f * weight, 5), 0.0, 0.0]}) for f in (0.0, 0.05, 0.1)],
        "motor_failure (fraction)": [(f, {"motor_failure": f}) for f in (0.0, 0.1, 0.2, 0.3)],
    }


#: The folders whose files decide what an episode does (the checkpoint's code fingerprint).
CODE_DIRS = ("aca_gym", "envs", "shields", "agents", "configs")
CODE_SUFFIXES = (".py", ".yaml", ".yml", ".json", ".urdf")


def code_fingerprint(root: Path = ROOT) -> str:
    """SHA-256 (hex, first 16 digits) over the paths and contents of the files that fly an episode.

    Documentation, tests and benchmarks do not enter it, so a checkpoint survives commits of results.
    """
    digest = hashlib.sha256()
    for folder in CODE_DIRS:
        for path in sorted((root / folder).rglob("*")):
            if path.is_file() and path.suffix in CODE_SUFFIXES and "__pycache__" not in path.parts:
                digest.update(path.relative_to(root).as_posix().encode())
                digest.update(b"\0")
                digest.update(path.read_bytes())
                digest.update(b"\0")
    return digest.hexdigest()[:16]


class Checkpoint:
    """Finished units of a run, kept in a JSON file so that a rerun resumes where the last one stopped.

    A unit is keyed by its part and its full task (a cell's dict, an attack's arguments), so a rerun with
    other sizes or seeds flies its own units and never reuses another's.

    Parameters
    ----------
    path : str or Path or None
        The checkpoint file; ``None`` keeps nothing (every unit is flown).
    fingerprint : str
        :func:`code_fingerprint` of the code this run flies; a file written by other code is refused.
    """

    def __init__(self, path: str | Path | None, fingerprint: str):
        self.path = Path(path) if path is not None else None
        self.fingerprint = fingerprint
        self.units: dict[str, Any] = {}
        if self.path is not None and self.path.exists():
            data = read_json_object(self.path, "--checkpoint")
            if data.get("fingerprint") != fingerprint:
                raise SystemExit(
                    f"--checkpoint {self.path}: written by other code (fingerprint {data.get('fingerprint')!r}, "
                    f"this code {fingerprint!r}); its units are not one measurement with this run's. Remove the "
                    "file or name another."
                )
            self.units = dict(data.get("units", {}))

    @staticmethod
    def key(part: str, task: Any) -> str:
        return json.dumps([part, task], sort_keys=True, separators=(",", ":"))

    def get(self, part: str, task: Any) -> Any | None:
        return self.units.get(self.key(part, task))

    def put(self, part: str, task: Any, result: Any) -> None:
        if self.path is None:
            return
        self.units[self.key(part, task)] = result
        write_json_atomic(self.path, {"fingerprint": self.fingerprint, "units": self.units})


# ---------------------------------------------------------------------------------------------- cells
def fly_cell(cell: dict[str, Any]) -> dict[str, Any]:
    """Fly one operator in one scenario with one vehicle, shielded and unshielded, on the same seeds (shielded
    only with ``"unshielded": False``; ``"shield"``: shield fields, e.g. ``{"tau": 0.75}``)."""
    out = dict(cell)
    for shielded in (True, False) if cell.get("unshielded", True) else (True,):
        kwargs: dict[str, Any] = {"vehicle": cell["vehicle"]}
        if cell.get("disturbances"):
            kwargs["disturbances"] = cell["disturbances"]
        shield_config = dict(cell.get("shield") or {})
        if cell.get("margin") is not None:
            shield_config["margin"] = cell["margin"]
        shield_config = shield_config or None
        env = make_env(
            cell["scenario"], shield=shielded, shield_config=shield_config, episode_seconds=cell["seconds"], **kwargs
        )
        try:
            base = env.unwrapped
            op = make_operator(cell["operator"], base.room, base.command_limits, seed=cell["seed"])
            records = evaluate(env, op, cell["episodes"], seed=cell["seed"])
        finally:
            env.close()
        key = "shielded" if shielded else "unshielded"
        out[key] = {
            "episodes": len(records),
            "collisions": sum(r.collision for r in records),
            "min_clearance": min(r.min_clearance for r in records),
            "successes": sum(r.success for r in records),
        }
    return out


def _map(fn, items, args):
    """``[fn(x) for x in items]`` on the script's executor (``--backend/--address/--jobs``), in order.

    Items already in ``args.checkpoint`` (as ``"cell"`` units) are taken from it; each one flown is put there as
    it ends.
    """
    items = list(items)
    results = [args.checkpoint.get("cell", item) for item in items]
    todo = [i for i, r in enumerate(results) if r is None]
    tally = [0, 0]  # shielded collisions, episodes among the cells flown
    bar = step_bar(len(todo) > 1 and not getattr(args, "no_progress", False), len(todo), "cells", unit="cell")

    def keep(index: int, result: Any) -> None:
        args.checkpoint.put("cell", items[todo[index]], result)
        if "shielded" in result:
            tally[0] += result["shielded"]["collisions"]
            tally[1] += result["shielded"]["episodes"]
        bar(1, postfix=f"{tally[0]} / {tally[1]} shielded collided")

    try:
        for i, result in zip(todo, args.executor.map(fn, [items[i] for i in todo], on_result=keep), strict=True):
            results[i] = result
    finally:
        bar(0, close=True)
    return results


def _ucb(collisions: int, episodes: int) -> str:
    return f"{binomial_upper_bound(collisions, episodes):.2g}" if episodes else "-"


def _sum(cells: list[dict[str, Any]], key: str) -> tuple[int, int, float]:
    eps = sum(c[key]["episodes"] for c in cells)
    coll = sum(c[key]["collisions"] for c in cells)
    least = min((c[key]["min_clearance"] for c in cells), default=float("nan"))
    return eps, coll, least


def _collision_rows(rows: list[dict[str, Any]], groups: list[tuple[str, dict[str, Any]]], total: str) -> list[str]:
    """Markdown rows: per group (its label cells, the row fields it matches) the shielded episodes, collisions,
    95% bound and least clearance and the unshielded collisions; then the total, labelled ``total``."""
    lines = []
    for label, match in groups:
        group = [r for r in rows if all(r[k] == v for k, v in match.items())]
        eps, coll, least = _sum(group, "shielded")
        _, ucoll, _ = _sum(group, "unshielded")
        lines.append(f"| {label} | {eps} | {coll} | {_ucb(coll, eps)} | {least:.3f} | {ucoll} |")
    eps, coll, least = _sum(rows, "shielded")
    ueps, ucoll, _ = _sum(rows, "unshielded")
    lines.append(f"| {total} | {eps} | {coll} | {_ucb(coll, eps)} | {least:.3f} | {ucoll} of {ueps} |")
    return lines


# ---------------------------------------------------------------------------------------------- parts
def battery(args: argparse.Namespace, scenarios: list[str]) -> tuple[list[str], list[dict[str, Any]]]:
    cells = [
        {
            "operator": op,
            "scenario": sc,
            "vehicle": v,
            "seed": args.seed,
            "episodes": args.episodes,
            "seconds": args.seconds,
        }
        for op in operator_names(reckless_only=True)
        for sc in scenarios
        for v in VEHICLES
    ]
    rows = _map(fly_cell, cells, args)
    lines = [
        "### Reckless battery",
        "",
        f"Every reckless operator ({len(operator_names(reckless_only=True))}) x every scenario "
        f"({len(scenarios)}) x both vehicles, {args.episodes} episode(s) of {args.seconds:g} s per cell, "
        "shielded and unshielded on the same seeds.",
        "",
        "| scenario | vehicle | episodes | shielded collisions | 95% bound | least clearance (m) | "
        "unshielded collisions |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    groups = [(f"{sc} | {v}", {"scenario": sc, "vehicle": v}) for sc in scenarios for v in VEHICLES]
    lines += _collision_rows(rows, groups, "**all** | both") + [""]
    worst_ops = sorted({r["operator"] for r in rows if r["shielded"]["collisions"]})
    if worst_ops:
        lines += [f"Shielded collisions came from: {', '.join(worst_ops)}.", ""]
    return lines, rows


def attacks(args: argparse.Namespace, scenarios: list[str]) -> tuple[list[str], list[dict[str, Any]]]:
    results = []
    lines = [
        "### Attacks",
        "",
        f"CMA-ES: {args.cma_budget} rollouts per stress scenario and vehicle ({args.cma_segments} segments "
        f"of {args.cma_segment_steps} steps, start searched); PPO adversary: {args.ppo_budget} env steps per "
        f"stress scenario (AR.Drone, {args.ppo_seconds:g} s episodes). Same search and budget unshielded.",
        "",
        "| method | scenario | vehicle | rollouts | shielded collisions | least clearance (m) | "
        "unshielded collisions | unshielded rollouts |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    jobs = []
    for sc in scenarios:
        for v in VEHICLES if "cma" in args.attack_methods else ():
            jobs.append(
                (
                    "cma",
                    sc,
                    v,
                    {
                        "budget": args.cma_budget,
                        "segments": args.cma_segments,
                        "segment_steps": args.cma_segment_steps,
                        "search_start": True,
                    },
                )
            )
        if "ppo" in args.attack_methods:
            jobs.append(("ppo", sc, "ardrone2", {"budget": args.ppo_budget, "seconds": args.ppo_seconds}))
    for method, sc, v, opts in jobs:
        task = {"method": method, "scenario": sc, "vehicle": v, "seed": args.seed, **opts}
        r = args.checkpoint.get("attack", task)
        if r is None:
            r = attack(
                method,
                scenario=sc,
                vehicle=v,
                seed=args.seed,
                jobs=args.jobs or 1,
                backend=None if args.backend == "serial" else args.backend,
                address=args.address,
                **opts,
            )
            r.pop("worst")
            r["unshielded"].pop("worst")
            args.checkpoint.put("attack", task, r)
        results.append(r)
        u = r["unshielded"]
        lines.append(
            f"| {method} | {sc} | {v} | {r['rollouts']} | {r['collisions']} | {r['min_clearance']:.3f} | "
            f"{u['collisions']} | {u['rollouts']} |"
        )
    lines.append("")
    return lines, results


def faults(args: argparse.Namespace, scenarios: list[str]) -> tuple[list[str], list[dict[str, Any]]]:
    raw: list[dict[str, Any]] = []

    def cells_for(disturbances, vehicle, margin=None):
        return [
            {
                "operator": op,
                "scenario": sc,
                "vehicle": vehicle,
                "seed": args.seed,
                "episodes": args.fault_episodes,
                "seconds": args.seconds,
                "disturbances": disturbances,
                "margin": margin,
            }
            for op in args.fault_operators
            for sc in scenarios
        ]

    lines = [
        "### Faults",
        "",
        f"Operators {', '.join(args.fault_operators)} x {len(scenarios)} stress scenario(s), "
        f"{args.fault_episodes} episode(s) of {args.seconds:g} s each.",
        "",
        "**Mild faults, default shield**",
        "",
        "| fault | vehicle | episodes | shielded collisions | 95% bound | unshielded collisions |",
        "|---|---|---:|---:|---:|---:|",
    ]
    sets = [name for name in args.fault_sets.split(",") if name]
    unknown = sorted(set(sets) - {"mild", "sweeps"})
    if unknown:
        raise SystemExit(f"--fault-sets: unknown set {unknown[0]!r}; known: mild, sweeps")
    for v in VEHICLES if "mild" in sets else ():
        for label, dist in mild_faults(v)[: args.mild_limit]:
            rows = _map(fly_cell, cells_for(dist, v), args)
            raw.extend({**r, "fault": label} for r in rows)
            eps, coll, _ = _sum(rows, "shielded")
            _, ucoll, _ = _sum(rows, "unshielded")
            lines.append(f"| {label} | {v} | {eps} | {coll} | {_ucb(coll, eps)} | {ucoll} |")
    if "sweeps" in sets:
        lines += [
            "",
            "**Fault sweeps (AR.Drone)**: collision rate against the fault's size; where the default "
            "shield collides, the least margin (m) of "
            f"{', '.join(f'{m:g}' for m in args.margins)} that brings it back to 0.",
            "",
            "| fault | size | episodes | shielded collision rate | unshielded rate | margin for 0 |",
            "|---|---:|---:|---:|---:|---|",
        ]
    for name, sizes in list(fault_sweeps("ardrone2").items())[: args.sweep_limit] if "sweeps" in sets else ():
        for size, dist in sizes[: args.sweep_sizes]:
            rows = _map(fly_cell, cells_for(dist, "ardrone2"), args)
            raw.extend({**r, "fault": name, "size": size} for r in rows)
            eps, coll, _ = _sum(rows, "shielded")
            ueps, ucoll, _ = _sum(rows, "unshielded")
            fix = "-"
            if coll:
                fix = f"none up to {args.margins[-1]:g}: the shield cannot cope"
                for margin in args.margins:
                    trial = _map(fly_cell, cells_for(dist, "ardrone2", margin), args)
                    if _sum(trial, "shielded")[1] == 0:
                        fix = f"{margin:g}"
                        break
            raw.append({"fault": name, "size": size, "margin_for_zero": fix})
            lines.append(f"| {name} | {size:g} | {eps} | {coll / eps:.3f} | {ucoll / max(ueps, 1):.3f} | {fix} |")
    lines.append("")
    return lines, raw


def plot_fault_sweeps(rows: list[dict[str, Any]], path: str | Path) -> None:
    """One panel per swept fault: its size against the shielded and unshielded collision rates (PNG at
    ``path``), each size where the default shield collided labelled with the margin (m) that brought it to 0.

    ``rows``: the faults part's raw rows (``--json`` ``["faults"]``); rows without a ``size`` (the mild set)
    are ignored, and ``margin_for_zero`` rows (absent in files written before it was recorded) label sizes.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    faults: dict[str, dict[float, dict[str, list[int]]]] = {}
    labels: dict[tuple[str, float], str] = {}
    for r in rows:
        if "size" not in r:
            continue
        if "margin_for_zero" in r:
            labels[(r["fault"], r["size"])] = r["margin_for_zero"]
            continue
        cell = faults.setdefault(r["fault"], {}).setdefault(r["size"], {"s": [0, 0], "u": [0, 0]})
        cell["s"][0] += r["shielded"]["collisions"]
        cell["s"][1] += r["shielded"]["episodes"]
        cell["u"][0] += r["unshielded"]["collisions"]
        cell["u"][1] += r["unshielded"]["episodes"]
    if not faults:
        raise ValueError("no fault-sweep rows (rows with a 'size') to plot")
    columns = min(len(faults), 4)
    rows_n = -(-len(faults) // columns)
    fig, grid = plt.subplots(rows_n, columns, figsize=(3.2 * columns, 2.8 * rows_n), squeeze=False)
    axes = grid.reshape(-1)
    for ax in axes[len(faults) :]:
        ax.set_visible(False)
    for ax, (name, sizes) in zip(axes, faults.items(), strict=False):
        xs = sorted(sizes)
        shielded = [sizes[x]["s"][0] / max(sizes[x]["s"][1], 1) for x in xs]
        unshielded = [sizes[x]["u"][0] / max(sizes[x]["u"][1], 1) for x in xs]
        ax.plot(xs, unshielded, "o--", color="0.6", label="unshielded")
        ax.plot(xs, shielded, "o-", color="C3", label="default shield")
        for x, y in zip(xs, shielded, strict=True):
            label = labels.get((name, x), "-")
            if y > 0 and label != "-":
                text = (
                    f"margin {label}"
                    if not label.startswith("none")
                    else label.split(":")[0].replace("none", "no margin")
                )
                ax.annotate(text, (x, y), textcoords="offset points", xytext=(-4, 6), fontsize=7, ha="right")
        ax.set_title(name, fontsize=8)
        ax.set_ylim(-0.05, 1.15)
        ax.set_xlabel("size")
        ax.tick_params(labelsize=7)
    for ax in grid[:, 0]:
        ax.set_ylabel("collision rate (per episode)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    tmp = Path(str(path) + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


def geometry(args: argparse.Namespace, scenarios: list[str]) -> tuple[list[str], list[dict[str, Any]]]:
    """Generated rooms whose boxes stand at the critical gaps (:mod:`aca_gym.agents.critical_rooms`): both
    vehicles x :data:`GEOMETRY_MARGINS`, every reckless operator, the mild faults' corners and none, three in
    four episodes starting inside a margin layer."""
    operators = operator_names(reckless_only=True)
    cells = []
    for v in VEHICLES:
        faults_v = [{}] + [f for _, f in mild_faults(v)[-4:]]
        for margin in GEOMETRY_MARGINS:
            for block in range(args.geometry_blocks):
                cells.append(
                    {
                        "vehicle": v,
                        "margin": margin,
                        "seed": args.seed + 1000 * block,
                        "episodes": args.geometry_episodes,
                        "seconds": args.seconds,
                        "operators": operators,
                        "faults": faults_v,
                    }
                )
    rows = _map(fly_critical, cells, args)
    lines = [
        "### Geometry: rooms with boxes at the critical gaps",
        "",
        f"{len(cells) * args.geometry_episodes} episodes of {args.seconds:g} s, each in its own room "
        "(`agents/critical_rooms.py`: boxes at 2 (r + margin), r + margin and 0 from the walls, the ceiling and "
        "each other; half with one gap to two walls and the ceiling, where the grown corners coincide); every "
        "reckless operator in turn; no faults and the four corners of the mild set in turn; three in four "
        "starts inside a margin layer. Shielded and unshielded on the same rooms and seeds.",
        "",
        "| vehicle | margin (m) | episodes | shielded collisions | 95% bound | least clearance (m) | "
        "unshielded collisions |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    groups = [(f"{v} | {m:g}", {"vehicle": v, "margin": m}) for v in VEHICLES for m in GEOMETRY_MARGINS]
    lines += _collision_rows(rows, groups, "**all** |") + [""]
    return lines, rows


def _wrapper(name: str, arg: int) -> Any:
    """``env -> wrapped env`` for a wrapper of the wrappers part (``arg``: ActionRepeat's k)."""
    from gymnasium import wrappers as gw

    from aca_gym.agents.wrappers import ActionRepeat

    return {
        "ActionRepeat": lambda e: ActionRepeat(e, arg),
        "StickyAction": lambda e: gw.StickyAction(e, 0.5, (1, 10)),
        "RepeatAction": lambda e: gw.RepeatAction(e, 4),
        "MaxAndSkipObservation": lambda e: gw.MaxAndSkipObservation(e, 4),
        "ClipAction": gw.ClipAction,
        "RescaleAction": lambda e: gw.RescaleAction(e, -2.0, 2.0),
        "TransformAction": lambda e: gw.TransformAction(e, lambda a: a[::-1].copy(), e.action_space),
        "Autoreset": gw.Autoreset,
        "TimeLimit": lambda e: gw.TimeLimit(e, 250),
        "RecordEpisodeStatistics": gw.RecordEpisodeStatistics,
    }[name]


#: The wrappers part: gymnasium's action and reset wrappers, and aca-gym's ActionRepeat for k = 1..25.
WRAPPERS = [("ActionRepeat", k) for k in range(1, 26)] + [
    (name, 0)
    for name in (
        "StickyAction",
        "RepeatAction",
        "MaxAndSkipObservation",
        "ClipAction",
        "RescaleAction",
        "TransformAction",
        "Autoreset",
        "TimeLimit",
        "RecordEpisodeStatistics",
    )
]
#: Operators of the wrappers part.
WRAPPER_OPERATORS = ("reckless-wall", "reckless-corner", "reckless-beeline", "reckless-random")


def fly_wrapped(cell: dict[str, Any]) -> dict[str, Any]:
    """Put one wrapper inside (between the shield and the env) or outside the shield and fly ``episodes``
    episodes of the wrappers part's operators in ``scenario`` (``cluttered``: a new room each reset).  Inside, a
    refusal is recorded as such; behind an Autoreset the run goes on through its resets."""
    import gymnasium as gym

    from aca_gym.shields import ACAShield

    out = dict(cell)
    wrap = _wrapper(cell["wrapper"], cell["arg"])
    steps = int(round(cell["seconds"] / 0.02))
    base_env = gym.make("ACARoom-v0", scenario=cell["scenario"], vehicle=cell["vehicle"], max_episode_steps=steps)
    try:
        env = ACAShield(wrap(base_env)) if cell["where"] == "inside" else wrap(ACAShield(base_env))
    except ValueError as exc:
        base_env.close()
        out.update(refused=str(exc).split(":")[0], episodes=0, collisions=0, min_clearance=float("nan"))
        return out
    autoreset = "Autoreset" in cell["wrapper"]
    base = env.unwrapped
    episodes = collisions = 0
    least = np.inf
    obs, info = env.reset(seed=cell["seed"])
    while episodes < cell["episodes"]:
        name = WRAPPER_OPERATORS[episodes % len(WRAPPER_OPERATORS)]
        operator = make_operator(name, base.room, base.command_limits, seed=cell["seed"] + episodes)
        hit, done = False, False
        while not done:
            action, _ = operator.predict(obs)  # the wrappers here leave the observation as it is
            obs, _, terminated, truncated, info = env.step(action)
            hit |= bool(info["collision"])
            least = min(least, float(info["clearance"]))
            done = terminated or truncated
        episodes += 1
        collisions += hit
        if autoreset:
            obs, _, _, _, info = env.step(np.zeros(3, dtype=np.float32))  # the reset step (action ignored)
        else:
            obs, info = env.reset(seed=cell["seed"] + episodes)
    env.close()
    out.update(refused=None, episodes=episodes, collisions=collisions, min_clearance=least)
    return out


def wrappers(args: argparse.Namespace, scenarios: list[str]) -> tuple[list[str], list[dict[str, Any]]]:
    """Each wrapper of :data:`WRAPPERS` inside and outside the shield: refused, or flown without collision."""
    cells = [
        {
            "wrapper": name,
            "arg": arg,
            "where": where,
            "scenario": "cluttered",
            "vehicle": v,
            "seed": args.seed,
            "episodes": args.wrapper_episodes,
            "seconds": args.seconds,
        }
        for name, arg in WRAPPERS
        for where in ("inside", "outside")
        for v in VEHICLES
    ]
    rows = _map(fly_wrapped, cells, args)
    lines = [
        "### Wrappers inside and outside the shield",
        "",
        f"`cluttered` (a new room each reset), {args.wrapper_episodes} episodes of {args.seconds:g} s per vehicle "
        f"and place ({', '.join(WRAPPER_OPERATORS)} in turn). Inside: `ACAShield(Wrapper(env))`; outside: "
        "`Wrapper(ACAShield(env))`.",
        "",
        "| wrapper | inside: AR.Drone | inside: Crazyflie | outside: AR.Drone | outside: Crazyflie |",
        "|---|---|---|---|---|",
    ]
    for name, arg in WRAPPERS:
        label = f"{name}(k={arg})" if name == "ActionRepeat" else name
        marks = []
        for where in ("inside", "outside"):
            for v in VEHICLES:
                r = next(r for r in rows if (r["wrapper"], r["arg"], r["where"], r["vehicle"]) == (name, arg, where, v))
                marks.append("refused" if r["refused"] else f"{r['collisions']} / {r['episodes']}")
        lines.append(f"| {label} | " + " | ".join(marks) + " |")
    lines.append("")
    return lines, rows


#: The dash: diagonal and straight full stick from a corner of a 40 x 40 x 12 m hall (m), where the vehicle
#: reaches its top speed (8-11 m/s) before the far walls: a short horizon sees the brake from there too late.
DASH_ROOM = {"size": [40.0, 40.0, 12.0]}
DASH_COMMANDS = ([0.0, -1.0, 1.0], [1.0, -1.0, 1.0], [-1.0, -1.0, 1.0], [0.0, 0.0, 1.0])


class _Constant:
    """A pilot that holds one normalised command (SB3 ``predict``)."""

    def __init__(self, command: list[float]) -> None:
        self.command = np.asarray(command, dtype=np.float32)

    def predict(self, observation: Any, **_: Any) -> tuple[Any, None]:
        return self.command, None


def fly_dash(cell: dict[str, Any]) -> dict[str, Any]:
    """The dash (:data:`DASH_ROOM`, each of :data:`DASH_COMMANDS`) under ``cell["disturbances"]``, shielded."""
    from aca_gym.agents.evaluation import run_episode

    out = dict(cell)
    records = []
    for command in DASH_COMMANDS:
        env = make_env(
            "default",
            shield=True,
            shield_config=cell["shield"],
            episode_seconds=cell["seconds"],
            room=DASH_ROOM,
            vehicle=cell["vehicle"],
            disturbances=cell["disturbances"],
        )
        try:
            start = {"position": [1.0, 1.0, 6.0], "goal": [38.0, 38.0, 6.0]}
            records.append(run_episode(env, _Constant(command), cell["seed"], options=start))
        finally:
            env.close()
    out["shielded"] = {
        "episodes": len(records),
        "collisions": sum(bool(r.collision) for r in records),
        "min_clearance": min(float(r.min_clearance) for r in records),
    }
    return out


def _refusal(vehicle: str, shield: dict[str, Any]) -> str | None:
    """The shield's ValueError for these settings on ``vehicle`` (None: accepted)."""
    try:
        make_env("default", shield=True, shield_config=shield, vehicle=vehicle).close()
    except ValueError as exc:
        return str(exc)
    return None


def settings(args: argparse.Namespace, scenarios: list[str]) -> tuple[list[str], list[dict[str, Any]]]:
    """The default method's tau and margin swept one at a time (the other at its default), shielded, on the
    reckless battery: which values keep 0 collisions (the safe ranges that validation enforces)."""
    values = [("tau", t) for t in args.settings_taus] + [("margin", m) for m in args.settings_margins]
    refused = {(field, value, v): _refusal(v, {field: value}) for field, value in values for v in VEHICLES}
    cells = [
        {
            "operator": op,
            "scenario": sc,
            "vehicle": v,
            "seed": args.seed,
            "episodes": args.episodes,
            "seconds": args.seconds,
            "shield": {field: value},
            "unshielded": False,
        }
        for field, value in values
        for v in VEHICLES
        if refused[field, value, v] is None
        for op in operator_names(reckless_only=True)
        for sc in scenarios
    ]
    dashes = [
        {
            "vehicle": v,
            "seed": args.seed + k,
            "seconds": 12.0,
            "shield": {field: value},
            "disturbances": faults,
            "dash": True,
        }
        for field, value in values
        for v in VEHICLES
        if refused[field, value, v] is None
        for k in range(args.dash_seeds)
        for faults in [{}, {"drag_scale": 0.75}] + [f for _, f in mild_faults(v)[-4:]]
    ]
    rows = _map(fly_cell, cells, args)
    dash_rows = _map(fly_dash, dashes, args)
    lines = [
        "### Settings: tau and margin of the default method",
        "",
        f"Each value on the reckless battery ({len(operator_names(reckless_only=True))} operators x "
        f"{len(scenarios)} scenarios, {args.episodes} episode(s) of {args.seconds:g} s per cell), the other field "
        "at its default, shielded; and the dash: full stick from a corner of a 40 x 40 x 12 m hall "
        f"({len(DASH_COMMANDS)} commands x {args.dash_seeds} seed(s) x no faults, drag -25 % and the four corners "
        "of the mild set), where the vehicle reaches top speed. A value the shield refuses "
        "(shields/safe_settings.py) is not flown.",
        "",
        "| field | value | vehicle | battery episodes | collisions | least clearance (m) | dashes | collisions | "
        "least clearance (m) |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    for field, value in values:
        for v in VEHICLES:
            if refused[field, value, v] is not None:
                lines.append(f"| {field} | {value:g} | {v} | refused | | | | | |")
                continue
            group = [r for r in rows if r["vehicle"] == v and r["shield"].get(field) == value]
            eps, coll, least = _sum(group, "shielded")
            dash = [r for r in dash_rows if r["vehicle"] == v and r["shield"].get(field) == value]
            deps, dcoll, dleast = _sum(dash, "shielded")
            lines.append(
                f"| {field} | {value:g} | {v} | {eps} | {coll} | {least:.3f} | {deps} | {dcoll} | {dleast:.3f} |"
            )
    lines.append("")
    return lines, rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, help="markdown file for the reliability section (written atomically)")
    p.add_argument("--json", default=None, help="also write the raw rows")
    p.add_argument(
        "--checkpoint",
        default=None,
        help="keep every finished unit in this JSON file as it ends; a rerun with it flies only the missing ones "
        "(refused if the code changed)",
    )
    p.add_argument("--plot", default=None, help="write the fault sweeps' plot (PNG) here (with the sweeps)")
    p.add_argument("--quick", action="store_true", help="every part at tiny counts (about 2 minutes)")
    add_progress_argument(p)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--parts", default="battery,attacks,faults", help="comma-separated parts to run")
    p.add_argument("--fault-sets", default="mild,sweeps", help="faults part: the mild set, the sweeps, or both")
    p.add_argument("--attack-methods", default="cma,ppo", help="attacks part: cma, ppo, or both (comma-separated)")
    p.add_argument("--settings-taus", default="0.5,1.0,1.25,5.0,6.0", help="settings part: tau values (s)")
    p.add_argument("--settings-margins", default="0.0,0.02,0.05,0.3,0.5", help="settings part: margin values (m)")
    for flag, kind, what in (
        ("--episodes", int, "battery episodes per cell"),
        ("--seconds", float, "episode length (s)"),
        ("--cma-budget", int, "CMA-ES rollouts per stress scenario and vehicle"),
        ("--ppo-budget", int, "PPO adversary env steps per stress scenario"),
        ("--fault-episodes", int, "episodes per fault cell"),
        ("--geometry-episodes", int, "geometry part: episodes per cell (vehicle x margin x block)"),
        ("--geometry-blocks", int, "geometry part: cells per vehicle and margin"),
        ("--wrapper-episodes", int, "wrappers part: episodes per wrapper, place and vehicle"),
        ("--dash-seeds", int, "settings part: seeds of the dash per value, vehicle and fault"),
    ):
        p.add_argument(flag, type=kind, default=None, help=f"{what} (overrides the full or --quick size)")
    add_backend_arguments(p)
    args = p.parse_args(argv)
    try:
        args.backend, args.address, args.jobs = backend_from_args(args)
    except ValueError as exc:
        p.error(str(exc))
    full = dict(
        episodes=70,
        seconds=20.0,
        cma_budget=2000,
        cma_segments=10,
        cma_segment_steps=50,
        ppo_budget=200_000,
        ppo_seconds=10.0,
        fault_episodes=10,
        fault_operators=FAULT_OPERATORS,
        margins=MARGINS,
        mild_limit=None,
        sweep_limit=None,
        sweep_sizes=None,
        stress_limit=None,
        battery_scenarios=all_scenarios(),
        geometry_episodes=44,
        geometry_blocks=8,
        wrapper_episodes=8,
        dash_seeds=2,
    )
    quick = dict(
        episodes=1,
        seconds=3.0,
        cma_budget=8,
        cma_segments=4,
        cma_segment_steps=25,
        ppo_budget=400,
        ppo_seconds=2.0,
        fault_episodes=1,
        fault_operators=FAULT_OPERATORS[:2],
        margins=MARGINS[1:3],
        mild_limit=2,
        sweep_limit=2,
        sweep_sizes=2,
        stress_limit=2,
        battery_scenarios=all_scenarios(),
        geometry_episodes=2,
        geometry_blocks=1,
        wrapper_episodes=1,
        dash_seeds=1,
    )
    for key, value in (quick if args.quick else full).items():
        if getattr(args, key, None) is None:
            setattr(args, key, value)
    parts_asked = [part for part in args.parts.split(",") if part]
    known_parts = ("battery", "attacks", "faults", "geometry", "settings", "wrappers")
    unknown = sorted(set(parts_asked) - set(known_parts))
    if unknown:
        p.error(f"--parts: unknown part {unknown[0]!r}; known: {', '.join(known_parts)}")
    args.settings_taus = [float(t) for t in args.settings_taus.split(",") if t]
    args.settings_margins = [float(m) for m in args.settings_margins.split(",") if m]
    args.attack_methods = [m for m in args.attack_methods.split(",") if m]
    unknown = sorted(set(args.attack_methods) - {"cma", "ppo"})
    if unknown:
        p.error(f"--attack-methods: unknown method {unknown[0]!r}; known: cma, ppo")
    stress = stress_scenarios()[: args.stress_limit]
    if not stress:
        raise SystemExit("no configs/scenarios/stress_*.yaml found")
    args.checkpoint = Checkpoint(args.checkpoint, code_fingerprint())
    resumed = len(args.checkpoint.units)
    if resumed:
        print(f"--checkpoint: {resumed} finished unit(s) taken from {args.checkpoint.path}", file=sys.stderr)
    started = time.perf_counter()
    parts, raw = [], {}
    with Executor(args.backend, args.address, args.jobs) as args.executor:  # one local Ray for every part
        for name, fn, scenarios in (
            ("battery", battery, args.battery_scenarios),
            ("attacks", attacks, stress),
            ("faults", faults, stress),
            ("geometry", geometry, []),
            ("settings", settings, args.battery_scenarios),
            ("wrappers", wrappers, []),
        ):
            if name not in parts_asked:
                continue
            t0 = time.perf_counter()
            lines, rows = fn(args, scenarios)
            parts += lines + [f"({name}: {time.perf_counter() - t0:.0f} s)", ""]
            raw[name] = rows
            print(f"{name}: {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    header = [
        "## Reliability",
        "",
        f"Measured {dt.date.today().isoformat()} with `python benchmarks/reliability.py"
        f" {' '.join(argv if argv is not None else sys.argv[1:])}` "
        f"({time.perf_counter() - started:.0f} s). Counts are collision episodes (rollouts for the attacks); "
        "the 95% bound is the one-sided Clopper-Pearson upper bound per episode.",
        "",
    ]
    header += [f"Code fingerprint {args.checkpoint.fingerprint} (`code_fingerprint()`).", ""]
    if resumed:
        header += [
            f"Resumed: {resumed} unit(s) were taken from the checkpoint {args.checkpoint.path.name}, flown by "
            "earlier runs of the same code; the times above are this run's only.",
            "",
        ]
    if args.quick:
        header += ["*Quick mode: tiny counts, a smoke run of every part; not evidence.*", ""]
    write_text_atomic(args.out, "\n".join(header + parts))
    if args.plot and any("size" in r for r in raw.get("faults", [])):
        plot_fault_sweeps(raw["faults"], args.plot)
    if args.json:
        write_json_atomic(args.json, raw)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
