"""Figures of evaluation runs and experiments (matplotlib, Agg backend, written atomically).

- :func:`plot_episodes`: trajectories over the room (top view x-y, side view x-z, obstacles drawn) and
  |du| over time, one colour per run (shielded / unshielded); with a sensed shield also one picture per
  episode of its map (:mod:`aca_gym.agents.belief_plot`).
- :func:`plot_commands`: the operator's command against the shielded command over time, per axis.
- :func:`plot_tau_sweep`: position along the wall normal over time for each tau (the paper's Fig. 4).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from aca_gym.atomic import atomic_path, check_output_path
from aca_gym.constants import CONTROL_DT

__all__ = [
    "plot_episodes",
    "plot_commands",
    "plot_tau_sweep",
    "plot_compare_charts",
    "compare_chart",
    "COMPARE_CHARTS",
    "check_plot_path",
    "obstacle_footprint",
]

PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def check_plot_path(path: str | Path) -> Path:
    """Validate a plot target before anything runs: its suffix, and that it can be written."""
    path = Path(path)
    if path.suffix.lower() not in PLOT_SUFFIXES:
        raise ValueError(f"{path}: a plot file must end in {', '.join(PLOT_SUFFIXES)}")
    return check_output_path(path)


def _figure(nrows: int, ncols: int, size: tuple[float, float]) -> tuple[Any, Any]:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt.subplots(nrows, ncols, figsize=size, squeeze=False)


def _save(fig: Any, path: str | Path) -> Path:
    import matplotlib.pyplot as plt

    path = check_plot_path(path)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def obstacle_footprint(obstacle: Any) -> np.ndarray:
    """The top view (4, 2) (m) of a (yawed) box obstacle: its bottom corners' x-y, in order around it."""
    corners = obstacle.corners()
    bottom = corners[corners[:, 2] <= obstacle.center[2]][:, :2]
    order = np.argsort(np.arctan2(bottom[:, 1] - obstacle.center[1], bottom[:, 0] - obstacle.center[0]))
    return bottom[order]


def _draw_room(ax_top: Any, ax_side: Any, room: Any) -> None:
    """Room outline and obstacles: top view (x-y, yawed boxes exact), side view (x-z, box extents)."""
    from matplotlib.patches import Polygon, Rectangle

    lx, ly, lz = room.size
    ax_top.add_patch(Rectangle((0, 0), lx, ly, fill=False, lw=1.5, color="k"))
    ax_side.add_patch(Rectangle((0, 0), lx, lz, fill=False, lw=1.5, color="k"))
    for ob in room.obstacles:
        corners = ob.corners()
        ax_top.add_patch(Polygon(obstacle_footprint(ob), closed=True, color="0.6"))
        x0, x1 = corners[:, 0].min(), corners[:, 0].max()
        z0, z1 = corners[:, 2].min(), corners[:, 2].max()
        ax_side.add_patch(Rectangle((x0, z0), x1 - x0, z1 - z0, color="0.6"))
    for ax, (w, h), labels in ((ax_top, (lx, ly), ("x (m)", "y (m)")), (ax_side, (lx, lz), ("x (m)", "z (m)"))):
        ax.set_xlim(-0.2, w + 0.2)
        ax.set_ylim(-0.2, h + 0.2)
        ax.set_aspect("equal")
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])


def plot_episodes(
    runs: Sequence[tuple[str, Sequence[Any]]], path: str | Path, *, title: str = "", max_episodes: int = 10
) -> Path:
    """Trajectories (top and side views over the room) and |du| over time.

    Parameters
    ----------
    runs : sequence of (label, records)
        Each run's label (e.g. ``"shield on"``) and its :class:`~aca_gym.agents.evaluation.EpisodeRecord`
        list; the room of the first episode of the first run is drawn.
    path : str or Path
        ``.png``, ``.pdf`` or ``.svg``.
    max_episodes : int
        Draw at most this many episodes per run.

    Episodes flown behind a sensed shield (``record.belief`` set) also get one picture each of what the
    shield believed (:func:`aca_gym.agents.belief_plot.plot_beliefs`): ``<stem>_map_ep<k><suffix>`` next to
    ``path``, episode k of the run (every episode, not only the first ``max_episodes``).
    """
    fig, axes = _figure(1, 3, (16, 4.8))
    ax_top, ax_side, ax_du = axes[0]
    _draw_room(ax_top, ax_side, runs[0][1][0].room)
    colours = ("tab:blue", "tab:red", "tab:green", "tab:purple")
    for k, (label, records) in enumerate(runs):
        c = colours[k % len(colours)]
        for i, rec in enumerate(records[:max_episodes]):
            p = rec.positions
            kw = {"label": label} if i == 0 else {}
            ax_top.plot(p[:, 0], p[:, 1], color=c, lw=0.9, alpha=0.8, **kw)
            ax_side.plot(p[:, 0], p[:, 2], color=c, lw=0.9, alpha=0.8)
            for ax, j in ((ax_top, 1), (ax_side, 2)):
                ax.plot(p[0, 0], p[0, j], "o", color=c, ms=3)
                if rec.collision:
                    ax.plot(p[-1, 0], p[-1, j], "x", color="k", ms=7, mew=2)
            t = np.arange(1, rec.steps + 1) * CONTROL_DT
            ax_du.plot(t, rec.delta_u_norms, color=c, lw=0.8, alpha=0.8, **kw)
    ax_top.set_title("top view (x = collision)")
    ax_side.set_title("side view")
    ax_du.set_title("|du| per step (physical units)")
    ax_du.set_xlabel("t (s)")
    ax_du.set_ylabel("|du|")
    ax_top.legend(loc="upper right", fontsize=8)
    if title:
        fig.suptitle(title)
    saved = _save(fig, path)
    from aca_gym.agents.belief_plot import plot_beliefs

    plot_beliefs(runs, path, title=title)
    return saved


def plot_commands(record: Any, command_limits: Sequence[float], path: str | Path, *, title: str = "") -> Path:
    """Operator vs shielded command (physical units) per axis over time, and the path (top and side)."""
    fig, axes = _figure(2, 3, (15, 7.5))
    t = np.arange(record.steps) * CONTROL_DT
    names = ("u1 = vz (m/s)", "u2 = roll (rad)", "u3 = pitch (rad)")
    limits = np.asarray(command_limits, dtype=np.float64)
    for j in range(3):
        ax = axes[0][j]
        ax.plot(t, record.commands[:, j] * limits[j], label="operator", color="tab:gray")
        ax.plot(t, record.applied[:, j] * limits[j], label="shielded", color="tab:blue")
        ax.set_title(names[j])
        ax.set_xlabel("t (s)")
    axes[0][0].legend(fontsize=8)
    ax_top, ax_side, ax_du = axes[1]
    _draw_room(ax_top, ax_side, record.room)
    p = record.positions
    ax_top.plot(p[:, 0], p[:, 1], color="tab:blue")
    ax_side.plot(p[:, 0], p[:, 2], color="tab:blue")
    ax_du.plot(t, record.delta_u_norms, color="tab:blue")
    ax_du.set_title("|du| per step")
    ax_du.set_xlabel("t (s)")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_tau_sweep(results: Sequence[dict[str, Any]], path: str | Path, *, wall_offset: float) -> Path:
    """Distance travelled along the wall normal over time for each tau, with the wall's position.

    Parameters
    ----------
    results : sequence of dict
        Each with ``tau`` (s), ``t`` (s, array) and ``x`` (m, array: position along the normal,
        measured from the start).
    wall_offset : float
        Where the virtual wall is along the normal (m from the start), drawn as a line.
    """
    fig, axes = _figure(1, 1, (8, 4.8))
    ax = axes[0][0]
    for res in results:
        ax.plot(res["t"], res["x"], label=f"tau = {res['tau']:g} s")
    ax.axhline(wall_offset, color="k", ls="--", lw=1, label="virtual wall")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("position along the wall normal (m)")
    ax.set_title("Head-on into a virtual wall (Fig. 4)")
    ax.legend(fontsize=8)
    return _save(fig, path)


#: The charts of :func:`plot_compare_charts`: file stem -> title.
COMPARE_CHARTS = {
    "collisions": "collisions over the battery's episodes",
    "delta_u": "shield correction |du| per control step, per component",
    "beeline": "reckless-beeline: goal reached",
    "slide": "oblique approach (Fig. 5): sliding along the wall",
    "decision_time": "filter decision time per control step (this host, its load)",
}
#: The components of |du| (``du_<name>_mean`` / ``du_<name>_p95`` in compare's rows) and their axis labels.
_DU_AXES = (("vz", "|du_vz| (m/s)"), ("roll", "|du_roll| (rad)"), ("pitch", "|du_pitch| (rad)"))


def _rate_bars(ax: Any, x: np.ndarray, counts: Sequence[tuple[int, int]], colour: str) -> None:
    """Bars of ``k / n`` with two-sided 95 % Clopper-Pearson intervals as error bars, ``k/n`` written above."""
    from aca_gym.metrics import clopper_pearson_interval

    rates, low, high = [], [], []
    for k, n in counts:
        lo, hi = clopper_pearson_interval(int(k), int(n))
        rates.append(k / n)
        low.append(k / n - lo)
        high.append(hi - k / n)
    ax.bar(x, rates, 0.6, color=colour, yerr=[low, high], capsize=4, ecolor="black", label="k / n")
    for xi, (k, n), top in zip(x, counts, np.add(rates, high), strict=True):
        ax.annotate(f"{k}/{n}", (xi, top), textcoords="offset points", xytext=(0, 3), ha="center", fontsize=8)
    ax.set_ylim(0.0, min(1.15, max(np.add(rates, high)) * 1.25) or 1.0)


def plot_compare_charts(result: dict[str, Any], folder: str | Path) -> list[Path]:
    """The charts of an ``aca-gym compare`` result (PNG, written atomically) in ``folder``; their paths.

    ``compare_collisions.png``: collision episodes as a rate ``k / n`` with the two-sided 95 %
    Clopper-Pearson interval as error bars (a shield with 0 collisions shows no bar, only the interval's
    upper end); ``compare_delta_u.png``: mean and 95th percentile of the correction's magnitude per
    component, one panel each with its own unit: |du_vz| (m/s), |du_roll| and |du_pitch| (rad), over every
    control step (0 on pass-through); ``compare_beeline.png``: goal successes of reckless-beeline, with intervals as
    for collisions; ``compare_slide.png``: the tangential speed while sliding (m/s); and
    ``compare_decision_time.png``: median and 95th percentile of the filter's decision time (us, markers on
    a log scale; none for ``none``).  Every axis is labelled with its unit.

    Parameters
    ----------
    result : dict
        :func:`aca_gym.agents.compare.compare`'s result (``rows`` and ``results``).
    folder : str or Path
        Created if missing.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    return [_save(compare_chart(result, stem), folder / f"compare_{stem}.png") for stem in COMPARE_CHARTS]


def compare_chart(result: dict[str, Any], stem: str) -> Any:
    """One chart of :func:`plot_compare_charts` (``stem`` a key of :data:`COMPARE_CHARTS`): the Figure."""
    if stem not in COMPARE_CHARTS:
        raise ValueError(f"stem = {stem!r}: must be one of {sorted(COMPARE_CHARTS)}")
    rows = result["rows"]
    names = [row["shield"] for row in rows]
    x = np.arange(len(names))
    interval = "bar: k / n; error bar: 95 % Clopper-Pearson interval"
    title = COMPARE_CHARTS[stem]
    if stem == "delta_u":
        return _delta_u_chart(rows, x, names, title)
    fig, axes = _figure(1, 1, (6.4, 3.6))
    ax = axes[0, 0]
    if stem == "collisions":
        _rate_bars(ax, x, [(row["collisions"], row["episodes"]) for row in rows], "tab:red")
        ax.set_ylabel("collision rate (episodes with\na collision / episodes)")
        title = f"{title}\n{interval}"
    elif stem == "beeline":
        beeline = [result["results"][name]["beeline"] for name in names]
        if all(b["episodes"] for b in beeline):
            _rate_bars(ax, x, [(b["successes"], b["episodes"]) for b in beeline], "tab:green")
        ax.set_ylabel("goal success rate\n(successes / episodes)")
        title = f"{title}\n{interval}"
    elif stem == "slide":
        ax.bar(x, [row["slide_speed"] for row in rows], 0.6, color="tab:blue")
        ax.set_ylabel("tangential speed while\nsliding (m/s)")
    else:
        for column, label, marker in (("decision_us_median", "median", "o"), ("decision_us_p95", "p95", "^")):
            values = [np.nan if row[column] is None else row[column] for row in rows]
            ax.plot(x, values, marker, markersize=8, linestyle="none", label=label)
        for xi in x[[row["decision_us_median"] is None for row in rows]]:
            ax.annotate("no filter", (xi, 0.5), xycoords=("data", "axes fraction"), ha="center", fontsize=8)
        ax.set_yscale("log")
        ax.set_xlim(-0.5, len(names) - 0.5)
        ax.grid(True, which="both", axis="y", alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_ylabel("decision time (us, log scale)")
    ax.set_title(title, fontsize=10)
    ax.set_xticks(x, names)
    ax.set_xlabel("shield")
    return fig


def _delta_u_chart(rows: Sequence[dict[str, Any]], x: np.ndarray, names: Sequence[str], title: str) -> Any:
    """Mean and p95 of |du| per component, one panel per component (m/s for vz, rad for roll and pitch)."""
    fig, axes = _figure(1, len(_DU_AXES), (12.8, 3.6))
    for ax, (component, label) in zip(axes[0], _DU_AXES, strict=True):
        _paired_bars(ax, x, rows, ((f"du_{component}_mean", "mean"), (f"du_{component}_p95", "p95")))
        ax.set_ylabel(label)
        ax.set_xticks(x, names)
        ax.set_xlabel("shield")
    fig.suptitle(title, fontsize=10)
    return fig


def _paired_bars(ax: Any, x: np.ndarray, rows: Sequence[dict[str, Any]], series: Sequence[tuple[str, str]]) -> None:
    """Side-by-side bars of ``(row column, legend label)`` pairs; a None value (no shield) draws no bar."""
    width = 0.8 / len(series)
    for i, (column, label) in enumerate(series):
        values = [np.nan if row[column] is None else row[column] for row in rows]
        ax.bar(x + (i - (len(series) - 1) / 2) * width, values, width, label=label)
    ax.legend(fontsize=8)
