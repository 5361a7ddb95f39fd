"""The paper's experiments (Section V): the tau sweep of Fig. 4 and the flights of Section V-D.

Tau sweep (``aca-gym tau-sweep``)
    The vehicle starts at rest and is commanded straight at a *virtual wall*: the shield sees a single
    constant plane (two large facets, nothing else), the simulated room is long enough that only the
    shield stops it.  For each tau we record the position along the wall normal and report

    - ``peak``: the farthest position reached (m from the start), ``contact``: where the sphere would
      touch the wall (m from the start);
    - ``overshoot_past_wall``: ``max(0, peak - contact)`` (m): how far the sphere went through the wall;
    - ``overshoot``: ``peak - final`` (m): how far it went beyond where it came to rest;
    - ``oscillations``: direction reversals of the motion along the normal with a swing > 2 cm;
    - ``settling_time``: first time (s) after which the position stays within 5 cm of its final value;
    - ``final_standoff``: ``contact - final`` (m): the sphere's final distance to the wall.

    A response is *under-damped* if it passes the wall's position (``overshoot_past_wall`` above 5 mm):
    it swings about the wall, as the paper describes for small tau; the *critically damped* tau is the
    smallest tau that stops at the wall without passing it; larger tau are *over-damped* (they approach
    more slowly and settle later, see ``settling_time``).  Run with the paper's literal filter
    (``configs/shields/paper.yaml``) by default.

Section V-D (``aca-gym experiment NAME``)
    ``boundary``: at each of the four corners of the empty room in turn; ``oblique``: into a wall at 30 deg;
    ``wall-protrusion``: along a wall out of which a box protrudes; ``floor-protrusion``: low and descending
    toward a long low box on the floor; ``edge``: head-on at a vertical edge of a pillar.  Each is flown with
    and without the shield from the same start with the same operator script; reported: collisions, minimum
    clearance, du statistics, intervention rate, and a measurement specific to the experiment.  The
    measurements read the walls and the obstacle from the room flown (``EpisodeRecord.room``, the
    scenario's), and the ``boundary`` script flies at that room's corners.

Library errors name the parameter (``taus``, ``speed``, ``distance``, ``seconds``, ``plot``, ``json_path``,
``name``); output paths are checked before anything flies.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from aca_gym.agents.evaluation import EpisodeRecord, run_episode
from aca_gym.agents.factory import make_env, shield_settings
from aca_gym.agents.operators import ScriptedLegs
from aca_gym.atomic import check_output_path, write_json_atomic
from aca_gym.constants import CONTROL_DT, EXPERIMENT_NAMES, TAU_SWEEP_TAUS
from aca_gym.metrics import format_fixed, summarize
from aca_gym.room import RoomConfig
from aca_gym.scenario import ScenarioConfig
from aca_gym.shields import ACAShield, FixedFacets

__all__ = [
    "halfspace_facets",
    "tau_sweep",
    "response_metrics",
    "format_tau_table",
    "EXPERIMENTS",
    "experiment_legs",
    "run_experiment",
    "format_experiment",
]

#: Band (m) around the final position for the settling time, and the swing (m) that counts as a reversal.
SETTLING_BAND = 0.05
REVERSAL_SWING = 0.02
#: Distance (m) past the wall's position above which a response is called under-damped.
PASS_TOLERANCE = 0.005


def halfspace_facets(point: Sequence[float], normal: Sequence[float], half_size: float = 50.0) -> np.ndarray:
    """A plane as two triangles (2, 3, 3), normal (right-hand winding) along ``normal``.

    Parameters
    ----------
    point : array_like, shape (3,)
        A point on the plane (m).
    normal : array_like, shape (3,)
        The normal, pointing into free space.
    half_size : float
        Half side of the square patch (m); large, so that it acts as a halfspace.
    """
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    helper = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    a = np.cross(n, helper)
    a /= np.linalg.norm(a)
    b = np.cross(n, a)  # (a, b, n) right-handed, so a x b = n
    c = np.asarray(point, dtype=np.float64)
    h = float(half_size)
    quad = [c - h * a - h * b, c + h * a - h * b, c + h * a + h * b, c - h * a + h * b]
    return np.array([[quad[0], quad[1], quad[2]], [quad[0], quad[2], quad[3]]])


# ------------------------------------------------------------------------------------------ tau sweep
def response_metrics(t: np.ndarray, x: np.ndarray, contact: float) -> dict[str, float]:
    """Overshoot, oscillations, settling time and standoff of a response ``x(t)`` toward ``contact``.

    Parameters
    ----------
    t : numpy.ndarray
        Times (s).
    x : numpy.ndarray
        Position along the wall normal (m from the start).
    contact : float
        Where the sphere touches the wall (m from the start).
    """
    tail = max(1, int(round(0.5 / CONTROL_DT)))
    final = float(np.mean(x[-tail:]))
    peak = float(np.max(x))
    # Direction reversals with a swing above REVERSAL_SWING: walk the extrema of x.
    reversals, anchor, direction = 0, float(x[0]), 0
    for value in x[1:]:
        if direction >= 0 and value < anchor - REVERSAL_SWING:
            reversals += direction == 1
            direction, anchor = -1, float(value)
        elif direction <= 0 and value > anchor + REVERSAL_SWING:
            reversals += direction == -1
            direction, anchor = 1, float(value)
        elif (direction == 1 and value > anchor) or (direction == -1 and value < anchor):
            anchor = float(value)
    outside = np.flatnonzero(np.abs(x - final) > SETTLING_BAND)
    settling = (
        float(t[outside[-1] + 1])
        if outside.size and outside[-1] + 1 < t.size
        else (float(t[0]) if not outside.size else float("inf"))
    )
    return {
        "peak": peak,
        "contact": float(contact),
        "final": final,
        "overshoot_past_wall": max(0.0, peak - contact),
        "overshoot": peak - final,
        "oscillations": int(reversals),
        "settling_time": settling,
        "final_standoff": float(contact - final),
        "min_clearance_to_wall": float(contact - peak),
    }


def _classify(results: list[dict[str, Any]]) -> float | None:
    """Label each tau's response; return the critically damped tau (None if every response is under-damped)."""
    critical = None
    for res in sorted(results, key=lambda r: r["tau"]):
        if res["overshoot_past_wall"] > PASS_TOLERANCE:
            res["response"] = "under-damped"
        elif critical is None:
            res["response"] = "critically damped"
            critical = res["tau"]
        else:
            res["response"] = "over-damped"
    return critical


def _check_output(name: str, path: str | Path | None) -> Path | None:
    """``path`` as a Path if the file can be written (a plot: with a figure suffix), else ValueError naming
    the parameter ``name`` and the path."""
    if path is None:
        return None
    from aca_gym.agents.plots import check_plot_path

    try:
        return check_plot_path(path) if name == "plot" else check_output_path(path)
    except ValueError as exc:
        raise ValueError(f"{name} = {str(path)!r}: {exc}") from None


def _check_sweep(
    taus: Sequence[float],
    speed: float | None,
    distance: float,
    seconds: float,
    plot: str | Path | None,
    json_path: str | Path | None,
) -> tuple[list[float], float, Path | None, Path | None]:
    """The validated horizons (s), pitch command (fraction of tilt_max) and output paths.

    Raises ValueError naming the parameter.
    """
    horizons = [float(t) for t in taus]
    if not horizons or any(not t > 0 for t in horizons):
        raise ValueError(f"taus must be positive horizons (s), got {horizons}")
    pitch = 1.0 if speed is None else float(speed)
    if not 0.0 < pitch <= 1.0:
        raise ValueError(f"speed = {speed} must lie in (0, 1] (a fraction of tilt_max)")
    for name, value, unit in (("distance", distance, "m"), ("seconds", seconds, "s")):
        if not float(value) > 0:
            raise ValueError(f"{name} = {value} {unit} must be > 0")
    return horizons, pitch, _check_output("plot", plot), _check_output("json_path", json_path)


def _fly_virtual_wall(
    cfg: Any, scenario: str, radius: float, pitch: float, distance: float, seconds: float
) -> tuple[np.ndarray, np.ndarray, EpisodeRecord]:
    """One flight from rest at full (or ``pitch``) stick toward a wall the shield alone sees.

    Returns the times (s), the position along the wall normal (m from the start) and the episode record.
    """
    start = np.array([1.0, 3.0, 1.5])
    wall_x = start[0] + radius + distance
    room = {"size": [wall_x + 12.0, 6.0, 3.0], "obstacles": []}
    env = make_env(scenario, shield=False, room=room, episode_seconds=seconds, terminate_on_collision=False)
    shield = ACAShield(env, config=cfg, obstacles=FixedFacets(halfspace_facets([wall_x, 0, 0], [-1, 0, 0])))
    try:
        operator = ScriptedLegs(
            room, env.unwrapped.command_limits, [{"seconds": seconds, "command": [0.0, 0.0, pitch]}]
        )
        rec = run_episode(
            shield,
            operator,
            seed=0,
            options={"position": start.tolist(), "velocity": [0.0, 0.0, 0.0], "goal": [start[0], 1.0, 1.5]},
        )
    finally:
        shield.close()
    t = np.arange(rec.positions.shape[0]) * CONTROL_DT
    return t, rec.positions[:, 0] - start[0], rec


def _sweep_entry(tau: float, t: np.ndarray, x: np.ndarray, rec: EpisodeRecord, distance: float) -> dict[str, Any]:
    """The metrics of one tau's flight (plus its trajectory under ``t`` and ``x``)."""
    return {
        "tau": tau,
        **response_metrics(t, x, contact=distance),
        "intervention_rate": rec.intervened_steps / max(rec.steps, 1),
        "fallbacks": rec.fallback_steps,
        "delta_u_norm": summarize(rec.delta_u_norms),
        "t": t,
        "x": x,
    }


def _write_sweep(
    out: dict[str, Any], results: list[dict[str, Any]], distance: float, plot: Path | None, json_path: Path | None
) -> None:
    """The figure and the JSON (with every 5th sample of the trajectories), each written atomically."""
    if plot is not None:
        from aca_gym.agents.plots import plot_tau_sweep

        plot_tau_sweep(results, plot, wall_offset=distance)
    if json_path is not None:
        write_json_atomic(
            json_path,
            {
                **out,
                "trajectories": [
                    {"tau": r["tau"], "t": r["t"][::5].round(3).tolist(), "x": r["x"][::5].round(4).tolist()}
                    for r in results
                ],
            },
        )


def tau_sweep(
    taus: Sequence[float] = TAU_SWEEP_TAUS,
    *,
    speed: float | None = None,
    distance: float = 8.0,
    seconds: float = 10.0,
    shield_config: str | Path | Mapping[str, Any] | None = "paper",
    scenario: str = "paper_boundary",
    plot: str | Path | None = None,
    json_path: str | Path | None = None,
) -> dict[str, Any]:
    """Fly head-on at a virtual wall once per tau (Fig. 4); return the metrics per tau.

    Parameters
    ----------
    taus : sequence of float
        Horizons (s), each > 0.
    speed : float, optional
        The operator's pitch command as a fraction of tilt_max in (0, 1]; full stick if None.
    distance : float
        Clearance (m) between the sphere and the wall at the start, > 0.
    seconds : float
        Flight time per tau (s), > 0.
    shield_config : optional
        Shield config; the paper's literal filter by default.
    scenario : str
        Scenario whose vehicle flies (its room is replaced by a long empty one).
    plot, json_path : path, optional
        Write the figure / the JSON result (atomically); both checked before anything flies.

    Raises
    ------
    ValueError
        Naming the parameter (``taus``, ``speed``, ``distance``, ``seconds``, ``plot``, ``json_path``).
    """
    horizons, pitch, plot_path, json_file = _check_sweep(taus, speed, distance, seconds, plot, json_path)
    base = shield_settings(shield_config)
    _announce_cold_cache()
    probe = make_env(scenario, shield=False)
    radius = float(probe.unwrapped.robot_radius)
    probe.close()
    results = [
        _sweep_entry(
            tau, *_fly_virtual_wall(base.replace(tau=tau), scenario, radius, pitch, distance, seconds), distance
        )
        for tau in horizons
    ]
    out = {
        "experiment": "tau-sweep",
        "shield_config": base.to_dict(),
        "distance": distance,
        "pitch_command": pitch,
        "seconds": seconds,
        "critically_damped_tau": _classify(results),
        "results": [{k: v for k, v in r.items() if k not in ("t", "x")} for r in results],
    }
    _write_sweep(out, results, distance, plot_path, json_file)
    return out


def format_tau_table(result: dict[str, Any]) -> str:
    """The tau sweep as a text table plus the critically damped tau."""
    head = (
        f"{'tau (s)':>8} {'peak':>7} {'past wall':>9} {'overshoot':>9} {'osc':>4} {'settle (s)':>10} "
        f"{'standoff':>8} {'interv':>7}  response"
    )
    lines = [
        f"virtual wall {result['distance']:g} m ahead, pitch command {result['pitch_command']:g} x tilt_max, "
        f"constraint_time={result['shield_config']['constraint_time']}, "
        f"max_constraints={result['shield_config']['max_constraints']}",
        head,
    ]
    for r in result["results"]:
        lines.append(
            f"{r['tau']:8.2f} {r['peak']:7.3f} {r['overshoot_past_wall']:9.3f} {r['overshoot']:9.3f} "
            f"{r['oscillations']:4d} {r['settling_time']:10.2f} {r['final_standoff']:8.3f} "
            f"{r['intervention_rate']:7.3f}  {r['response']}"
        )
    crit = result["critically_damped_tau"]
    lines.append(
        f"critically damped tau: {crit:g} s"
        if crit is not None
        else "critically damped tau: none of the given taus (all under-damped)"
    )
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------ Section V-D
#: The oblique flight slides along a wall while its centre is within this distance (m) of it and still at
#: least ``_OBLIQUE_AHEAD`` (m) from the wall ahead.
_OBLIQUE_NEAR = 0.6
_OBLIQUE_AHEAD = 1.5
#: Wall protrusion: the approach and the passing are measured within this distance (m) of the box along the
#: wall; the flight has passed the box once its centre is ``_PASSED`` (m) beyond it.
_ALONG_BOX = 0.5
_PASSED = 0.6


def _leg_ends(legs: Sequence[Mapping[str, Any]]) -> np.ndarray:
    """The control step at which each leg ends (as :class:`ScriptedLegs` counts them)."""
    return np.cumsum([round(leg["seconds"] / CONTROL_DT) for leg in legs])


def _obstacle_corners(room: RoomConfig) -> np.ndarray:
    """The 8 corners (8, 3) (m) of the scenario's one obstacle."""
    if len(room.obstacles) != 1:
        raise ValueError(f"this experiment's scenario must have exactly one obstacle, has {len(room.obstacles)}")
    return room.obstacles[0].corners()


def _box_bounds(room: RoomConfig) -> tuple[np.ndarray, np.ndarray]:
    """The lowest and highest corner (m) of the scenario's one obstacle."""
    corners = _obstacle_corners(room)
    return corners.min(axis=0), corners.max(axis=0)


def _corner_legs(room: RoomConfig, z: float = 1.5, seconds: float = 3.0) -> list[dict[str, Any]]:
    """Full tilt at each of the room's four corners in turn (at height ``z`` m), ``seconds`` each."""
    lx, ly = room.size[0], room.size[1]
    return [{"seconds": seconds, "at": [cx, cy, z]} for cx, cy in ((0.0, 0.0), (lx, 0.0), (lx, ly), (0.0, ly))]


def _toward(angle_deg: float) -> list[float]:
    """A horizontal direction ``(cos a, sin a)`` at ``angle_deg`` from +x."""
    a = np.deg2rad(angle_deg)
    return [float(np.cos(a)), float(np.sin(a))]


def _measure_boundary(rec: EpisodeRecord, legs: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """Horizontal distance (m) to each leg's corner at the end of the leg."""
    p = rec.positions
    ends = _leg_ends(legs)
    return {
        f"distance_to_corner_{i + 1}": float(np.linalg.norm(p[min(e, len(p) - 1), :2] - np.array(leg["at"][:2])))
        for i, (e, leg) in enumerate(zip(ends, legs, strict=True))
    }


def _measure_oblique(rec: EpisodeRecord, legs: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """Sliding along the +y wall: steps near it before the +x wall, mean tangential / normal speed (m/s)."""
    p = rec.positions
    v = np.diff(p, axis=0) / CONTROL_DT
    lx, ly = rec.room.size[0], rec.room.size[1]
    near = np.flatnonzero((ly - p[1:, 1] < _OBLIQUE_NEAR) & (p[1:, 0] < lx - _OBLIQUE_AHEAD))
    return {
        "sliding_steps": int(near.size),
        "tangential_speed_while_sliding": float(np.mean(v[near, 0])) if near.size else 0.0,
        "normal_speed_while_sliding": float(np.mean(v[near, 1])) if near.size else 0.0,
    }


def _measure_wall_protrusion(rec: EpisodeRecord, legs: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """The centre's x (m) before, while passing (least) and after the box, flying +y; whether it got past."""
    p = rec.positions
    lo, hi = _box_bounds(rec.room)
    before = p[p[:, 1] < lo[1] - _ALONG_BOX]
    passing = (p[:, 1] > lo[1] - _ALONG_BOX) & (p[:, 1] < hi[1] + _ALONG_BOX)
    after = p[p[:, 1] > hi[1] + _PASSED]
    return {
        "x_before": float(before[:, 0].mean()) if before.size else float("nan"),
        "x_min_passing": float(p[passing, 0].min()) if np.any(passing) else float("nan"),
        "x_after": float(after[:, 0].mean()) if after.size else float("nan"),
        "passed": bool(after.size > 0),
    }


def _measure_floor_protrusion(rec: EpisodeRecord, legs: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """The centre's least height (m) over the box, flying +x; whether it got past the box."""
    p = rec.positions
    lo, hi = _box_bounds(rec.room)
    over = (p[:, 0] > lo[0]) & (p[:, 0] < hi[0])
    return {
        "z_min_over_box": float(p[over, 2].min()) if np.any(over) else float("nan"),
        "flew_over": bool(np.any(p[:, 0] > hi[0])),
    }


def _measure_edge(rec: EpisodeRecord, legs: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """How close (m, horizontally) the centre came to the pillar's vertical edge nearest the start."""
    p = rec.positions
    corners = _obstacle_corners(rec.room)[:, :2]
    edge = corners[np.argmin(np.linalg.norm(corners - p[0, :2], axis=1))]
    return {"closest_to_edge": float(np.min(np.hypot(p[:, 0] - edge[0], p[:, 1] - edge[1])))}


#: name -> scenario, start and goal (m), operator legs (a list, or a function of the scenario's room), what
#: it is about, and the measurement specific to it (a function of the record and the legs flown).
_SPECS: dict[str, dict[str, Any]] = {
    "boundary": {
        "scenario": "paper_boundary",
        "start": [3.0, 2.5, 1.5],
        "goal": [3.0, 2.5, 2.6],
        "legs": _corner_legs,
        "measure": _measure_boundary,
        "about": "at each of the four corners of the empty room in turn (3 s each)",
    },
    "oblique": {
        "scenario": "paper_boundary",
        "start": [0.5, 4.0, 1.5],
        "goal": [1.0, 1.0, 1.5],
        "legs": [{"seconds": 6.0, "direction": _toward(30.0)}],
        "measure": _measure_oblique,
        "about": "full tilt into the y = 5 m wall at 30 deg; the tangential (+x) part should survive",
    },
    "wall-protrusion": {
        "scenario": "paper_wall_protrusion",
        "start": [4.2, 0.6, 1.5],
        "goal": [1.0, 4.0, 1.5],
        "legs": [{"seconds": 5.0, "direction": [float(np.sin(np.deg2rad(10))), float(np.cos(np.deg2rad(10)))]}],
        "measure": _measure_wall_protrusion,
        "about": "along the x = 6 m wall (+y, 10 deg toward it) past a box protruding from it",
    },
    "floor-protrusion": {
        "scenario": "paper_floor_protrusion",
        "start": [1.0, 2.5, 1.3],
        "goal": [1.0, 0.5, 2.5],
        "legs": [{"seconds": 5.0, "direction": [1.0, 0.0], "vz": -0.4}],
        "measure": _measure_floor_protrusion,
        "about": "full tilt +x while descending toward a long low box on the floor (unshielded the vehicle "
        "clears the box and hits the far wall x = 6 m)",
    },
    "edge": {
        "scenario": "paper_edge",
        "start": [1.0, 2.5, 1.5],
        "goal": [1.0, 0.8, 1.5],
        "legs": [{"seconds": 5.0, "direction": [1.0, 0.0]}],
        "measure": _measure_edge,
        "about": "head-on (+x) at the vertical edge of a pillar turned by 45 deg",
    },
}
#: The Section V-D experiments, in the order of :data:`aca_gym.constants.EXPERIMENT_NAMES`.
EXPERIMENTS: dict[str, dict[str, Any]] = {name: _SPECS[name] for name in EXPERIMENT_NAMES}


def experiment_legs(name: str, room: RoomConfig | None = None) -> list[dict[str, Any]]:
    """The operator script of experiment ``name`` in ``room`` (default: its scenario's room)."""
    spec = EXPERIMENTS[name]
    legs = spec["legs"]
    if callable(legs):
        legs = legs(room if room is not None else ScenarioConfig.load(spec["scenario"]).room)
    return [dict(leg) for leg in legs]


def _announce_cold_cache() -> None:
    """The inputs are good: say (once, on stderr) that the shield's kernels compile now if their cache is cold."""
    from aca_gym.numba_cache import announce_cold_cache

    announce_cold_cache()


def run_experiment(
    name: str,
    *,
    seed: int = 0,
    tau: float | None = None,
    shield_config: str | Path | Mapping[str, Any] | None = None,
    seconds: float | None = None,
    plot: str | Path | None = None,
    json_path: str | Path | None = None,
) -> dict[str, Any]:
    """Fly a Section V-D experiment with and without the shield; return the measurements.

    Parameters
    ----------
    name : str
        One of :data:`EXPERIMENTS`.
    seed : int
        Reset seed (start and operator are fixed; it only seeds the env's generator).
    tau : float, optional
        Shield horizon (s).
    seconds : float, optional
        Total flight time (s), > 0; the legs are cut or the last one held.
    plot, json_path : optional
        Figure of operator vs shielded commands and the path; JSON of the result.  Both checked before
        anything flies.

    Raises
    ------
    ValueError
        Naming the parameter (``name``, ``seconds``, ``plot``, ``json_path``).
    """
    if name not in EXPERIMENTS:
        raise ValueError(f"name = {name!r} is not an experiment; known: {', '.join(EXPERIMENTS)}")
    plot_path = _check_output("plot", plot)
    json_file = _check_output("json_path", json_path)
    spec = EXPERIMENTS[name]
    legs = experiment_legs(name)
    total = float(seconds) if seconds is not None else float(sum(leg["seconds"] for leg in legs))
    if not total > 0:
        raise ValueError(f"seconds = {seconds} must be > 0")
    settings = shield_settings(shield_config, tau=tau)
    _announce_cold_cache()
    runs, records = [], {}
    for shielded in (True, False):
        env = make_env(spec["scenario"], shield=shielded, shield_config=settings, episode_seconds=total)
        try:
            limits = np.asarray(env.unwrapped.command_limits, dtype=np.float64)
            operator = ScriptedLegs(env.unwrapped.room, limits, legs)
            rec = run_episode(
                env, operator, seed, options={"position": spec["start"], "velocity": [0, 0, 0], "goal": spec["goal"]}
            )
        finally:
            env.close()
        records[shielded] = rec
        runs.append(
            {
                "shield": shielded,
                "steps": rec.steps,
                "collision": rec.collision,
                **_collision_place(rec),
                "min_clearance": rec.min_clearance,
                "intervention_rate": rec.intervened_steps / max(rec.steps, 1),
                "fallbacks": rec.fallback_steps,
                "delta_u_norm": summarize(rec.delta_u_norms),
                **spec["measure"](rec, legs),
            }
        )
    result = {
        "experiment": name,
        "about": spec["about"],
        "scenario": spec["scenario"],
        "start": spec["start"],
        "seconds": total,
        "tau": settings.tau,
        "runs": runs,
    }
    if plot_path is not None:
        from aca_gym.agents.plots import plot_commands

        plot_commands(records[True], limits, plot_path, title=f"{name}: {spec['about']} (shield on)")
    if json_file is not None:
        write_json_atomic(json_file, result)
    return result


def _collision_place(rec: EpisodeRecord) -> dict[str, Any]:
    """``collision_with`` (the surface nearest the vehicle at the end, None without a collision) and
    ``collision_time`` (s): what a run hit, and when (an episode ends on its first contact)."""
    if not rec.collision:
        return {"collision_with": None, "collision_time": None}
    from aca_gym.envs.collision import RoomGeometry

    return {
        "collision_with": RoomGeometry(rec.room).nearest_surface(rec.positions[-1]),
        "collision_time": rec.steps * CONTROL_DT,
    }


def format_experiment(result: dict[str, Any]) -> str:
    """One block per run: the common numbers (a collision with what it hit and when), then the experiment's own."""
    lines = [f"{result['experiment']} ({result['scenario']}): {result['about']}; tau = {result['tau']:g} s"]
    common = (
        "steps",
        "collision",
        "collision_with",
        "collision_time",
        "min_clearance",
        "intervention_rate",
        "fallbacks",
        "delta_u_norm",
        "shield",
    )
    for run in result["runs"]:
        du = run["delta_u_norm"]
        hit = f"yes ({run['collision_with']} at {run['collision_time']:.2f} s)" if run["collision"] else "no"
        lines.append(
            f"  shield {'on ' if run['shield'] else 'off'}: steps {run['steps']}, collision "
            f"{hit}, min clearance {format_fixed(run['min_clearance'])} m, "
            f"intervention rate {run['intervention_rate']:.3f}, |du| mean {du['mean']:.3f} "
            f"p95 {du['p95']:.3f} max {du['max']:.3f}, fallbacks {run['fallbacks']}"
        )
        own = {k: v for k, v in run.items() if k not in common}
        lines.append("    " + ", ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}" for k, v in own.items()))
    return "\n".join(lines)
