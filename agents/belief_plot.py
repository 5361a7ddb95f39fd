"""What a sensed shield believed: a top-down slice of its voxel map, kept per episode, drawn and overlaid.

A shield with ``perception="sensed"`` keeps its own map of the room (:mod:`aca_gym.shields.perception`); its
obstacle set O is everything it has not seen free.  At the end of each episode :func:`take_belief` copies one
horizontal layer of that map into a :class:`BeliefSlice` (a small uint8 array, cropped to the part of the
layer the shield has seen, so it travels cheaply from a process or Ray worker), at the flown path's median
altitude.  Three classes:

=============  ===========================================================================================
``FREE``       known free: observed free, or filled by the map's closing between free rays (not O)
``SHADOW``     unknown: never seen, or occluded (the paper's occlusion shadows; O)
``OCCUPIED``   observed occupied (a return lies in the voxel; O)
=============  ===========================================================================================

:func:`plot_belief` draws a slice with the flown path over it and the room's true outlines for reference;
:func:`belief_paths` names the files (``PATH`` stem + ``_map_ep<k>`` + suffix); :func:`overlay_belief`
puts a slice as an inset into an ``rgb_array`` frame (the video of a sensed episode).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "BeliefSlice",
    "FREE",
    "SHADOW",
    "OCCUPIED",
    "BELIEF_COLOURS",
    "find_sensed_map",
    "take_belief",
    "plot_belief",
    "plot_beliefs",
    "belief_paths",
    "overlay_belief",
]

#: Labels of :attr:`BeliefSlice.labels`.
FREE, SHADOW, OCCUPIED = 0, 1, 2
#: RGB (0-255) of each label, in the plots and the video inset: pale green, dark grey, red.
BELIEF_COLOURS = np.array([[214, 239, 208], [77, 77, 77], [214, 39, 40]], dtype=np.uint8)
_NAMES = ("known free", "unknown (shadow): O", "occupied: O")
#: Voxels kept around the seen part of a layer when it is cropped.
_CROP_MARGIN = 6


@dataclass(frozen=True)
class BeliefSlice:
    """One horizontal layer of a sensed shield's voxel map.

    Attributes
    ----------
    labels : ndarray
        uint8 (ny, nx), rows = y: :data:`FREE`, :data:`SHADOW` or :data:`OCCUPIED`.
    extent : tuple of float
        ``(x0, x1, y0, y1)`` (m): the outer edges of the cropped voxels, for ``imshow(origin="lower")``.
    z : float
        Height (m) of the layer's voxel centres.
    resolution : float
        Voxel edge (m).
    frames : int
        Sensor frames the map held.
    """

    labels: np.ndarray
    extent: tuple[float, float, float, float]
    z: float
    resolution: float
    frames: int

    def share(self, label: int) -> float:
        """Fraction of the slice's voxels with ``label``."""
        return float(np.mean(self.labels == label))


def find_sensed_map(env: Any) -> Any:
    """The :class:`~aca_gym.shields.perception.SensedMap` of the first sensed shield in ``env``'s wrapper
    chain (None: no sensed shield, or not reset yet).  Reads the wrappers' own attributes (``sensed``,
    ``sensed_map`` of :class:`~aca_gym.shields.ACAShield`), so an unshielded run imports no shield code."""
    layer = env
    while layer is not None:
        attrs = getattr(layer, "__dict__", {})
        if "sensed_map" in attrs and "sensed" in attrs:
            return attrs["sensed_map"] if attrs["sensed"] else None
        layer = getattr(layer, "env", None)
    return None


def _layer(voxel_map: Any, z: float) -> tuple[np.ndarray, int]:
    """Labels (nx, ny) of the layer containing height ``z`` (m; clipped into the grid) and its index."""
    res = voxel_map.resolution
    k = int(np.clip(math.floor((z - voxel_map.corner[2]) / res), 0, voxel_map.shape[2] - 1))
    closed = voxel_map.grid[0]  # the known-free bitset (nx, ny, words): what the shield's queries read
    known = ((closed[:, :, k >> 6] >> np.uint64(k & 63)) & np.uint64(1)).astype(bool)
    labels = np.full(known.shape, SHADOW, dtype=np.uint8)
    labels[known] = FREE
    labels[voxel_map.logodds[:, :, k] > 0.0] = OCCUPIED
    return labels, k


def take_belief(env: Any, z: float, *, crop: bool = True, window: Sequence[float] | None = None) -> BeliefSlice | None:
    """The layer at height ``z`` (m) of the sensed shield's map in ``env``, or None without one.

    Parameters
    ----------
    env : gymnasium.Env
        An env with an :class:`~aca_gym.shields.ACAShield` (``perception="sensed"``) somewhere in its chain.
    z : float
        Height (m), finite; a height outside the map is clipped to its top or bottom layer.
    crop : bool
        Keep only the box of seen voxels (free or occupied) grown by a few voxels; False: the whole layer.
    window : sequence of 4 floats, optional
        ``(x0, x1, y0, y1)`` (m): keep the voxels overlapping this box instead (a fixed frame, e.g. the
        room's, for a video inset); overrides ``crop``.
    """
    if not math.isfinite(z):
        raise ValueError(f"z = {z!r} m must be finite")
    sensed = find_sensed_map(env)
    if sensed is None or sensed.map is None:
        return None
    vm = sensed.map
    labels, k = _layer(vm, float(z))
    res = vm.resolution
    i0, j0, i1, j1 = 0, 0, labels.shape[0], labels.shape[1]
    if window is not None:
        wx0, wx1, wy0, wy1 = (float(v) for v in window)
        if not (wx0 < wx1 and wy0 < wy1):
            raise ValueError(f"window = {list(window)} m must be (x0, x1, y0, y1) with x0 < x1 and y0 < y1")
        i0 = int(np.clip(math.floor((wx0 - vm.corner[0]) / res), 0, labels.shape[0] - 1))
        i1 = int(np.clip(math.ceil((wx1 - vm.corner[0]) / res), i0 + 1, labels.shape[0]))
        j0 = int(np.clip(math.floor((wy0 - vm.corner[1]) / res), 0, labels.shape[1] - 1))
        j1 = int(np.clip(math.ceil((wy1 - vm.corner[1]) / res), j0 + 1, labels.shape[1]))
    elif crop:
        seen = np.argwhere(labels != SHADOW)
        if len(seen):
            i0, j0 = np.maximum(seen.min(axis=0) - _CROP_MARGIN, 0)
            i1, j1 = np.minimum(seen.max(axis=0) + 1 + _CROP_MARGIN, labels.shape)
    x0, y0 = vm.corner[0] + i0 * res, vm.corner[1] + j0 * res
    return BeliefSlice(
        labels=np.ascontiguousarray(labels[i0:i1, j0:j1].T),
        extent=(float(x0), float(x0 + (i1 - i0) * res), float(y0), float(y0 + (j1 - j0) * res)),
        z=float(vm.corner[2] + (k + 0.5) * res),
        resolution=float(res),
        frames=int(sensed.frames),
    )


def belief_paths(path: str | Path, count: int, run: int | None = None) -> list[Path]:
    """The file of each episode's map next to ``path``: ``<stem>_map_ep<k><suffix>`` (k = 0, 1, ...), or
    ``<stem>_map_run<r>_ep<k><suffix>`` when ``run`` is given."""
    path = Path(path)
    tag = "" if run is None else f"run{run}_"
    return [path.with_name(f"{path.stem}_map_{tag}ep{k}{path.suffix}") for k in range(count)]


def _outlines(ax: Any, room: Any, z: float) -> None:
    """The room's walls and every obstacle's footprint: solid where the box spans height ``z``, else dotted."""
    from matplotlib.patches import Polygon, Rectangle

    from aca_gym.agents.plots import obstacle_footprint

    lx, ly, _ = room.size
    ax.add_patch(Rectangle((0, 0), lx, ly, fill=False, lw=1.6, color="k", zorder=3))
    for ob in room.obstacles:
        corners = ob.corners()
        spans = corners[:, 2].min() <= z <= corners[:, 2].max()
        ax.add_patch(
            Polygon(
                obstacle_footprint(ob),
                closed=True,
                fill=False,
                lw=1.4 if spans else 0.9,
                ls="-" if spans else ":",
                color="k",
                zorder=3,
            )
        )


def plot_belief(record: Any, path: str | Path, *, title: str = "") -> Path:
    """The shield's map at an episode's end (``record.belief``), the flown path and the room's true outlines.

    Parameters
    ----------
    record : EpisodeRecord
        An episode of a sensed shield (:attr:`~aca_gym.agents.evaluation.EpisodeRecord.belief` set).
    path : str or Path
        ``.png``, ``.pdf`` or ``.svg``, written atomically.
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from aca_gym.agents.plots import _figure, _save

    belief = record.belief
    if belief is None:
        raise ValueError("record.belief is None: the episode was not flown behind a sensed shield")
    fig, axes = _figure(1, 1, (9.6, 5.6))
    ax = axes[0][0]
    ax.set_facecolor(BELIEF_COLOURS[SHADOW] / 255.0)  # beyond the slice nothing was seen: O as well
    cmap = ListedColormap(BELIEF_COLOURS / 255.0)
    ax.imshow(belief.labels, origin="lower", extent=belief.extent, cmap=cmap, vmin=0, vmax=2, interpolation="nearest")
    if record.room is not None:
        _outlines(ax, record.room, belief.z)
    p = record.positions
    ax.plot(p[:, 0], p[:, 1], color="tab:blue", lw=1.4, zorder=4)
    ax.plot(p[0, 0], p[0, 1], "o", color="tab:blue", ms=5, zorder=5)
    if record.collision:
        ax.plot(p[-1, 0], p[-1, 1], "x", color="yellow", ms=9, mew=2.5, zorder=5)
    size = record.room.size if record.room is not None else None
    x0, x1, y0, y1 = belief.extent
    if size is not None:
        x0, x1, y0, y1 = min(x0, -0.2), max(x1, size[0] + 0.2), min(y0, -0.2), max(y1, size[1] + 0.2)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    handles = [Patch(facecolor=BELIEF_COLOURS[i] / 255.0, edgecolor="0.3", label=_NAMES[i]) for i in range(3)]
    handles += [
        Line2D([], [], color="tab:blue", lw=1.4, marker="o", ms=4, label="flown path (o = start)"),
        Line2D([], [], color="k", lw=1.4, label="true outline (spans this height)"),
        Line2D([], [], color="k", lw=0.9, ls=":", label="true outline (above/below)"),
    ]
    if record.collision:
        handles.append(Line2D([], [], color="yellow", marker="x", ls="", mew=2.5, label="collision"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    ax.set_title(
        (f"{title}\n" if title else f"episode of seed {record.seed}\n")
        + f"the shield's map at the episode's end: layer z = {belief.z:.2f} m, {belief.frames} sensor frames",
        fontsize=9,
    )
    return _save(fig, path)


def plot_beliefs(runs: Sequence[tuple[str, Sequence[Any]]], path: str | Path, *, title: str = "") -> list[Path]:
    """:func:`plot_belief` of every episode that has a map, named by :func:`belief_paths`; the files."""
    with_maps = [(label, recs) for label, recs in runs if any(r.belief is not None for r in recs)]
    written: list[Path] = []
    for r, (label, records) in enumerate(with_maps):
        names = belief_paths(path, len(records), run=r if len(with_maps) > 1 else None)
        for k, (rec, name) in enumerate(zip(records, names, strict=True)):
            if rec.belief is None:
                continue
            head = f"{title}, " if title else ""
            written.append(plot_belief(rec, name, title=f"{head}{label}, episode {k} (seed {rec.seed})"))
    return written


def overlay_belief(
    frame: np.ndarray, belief: BeliefSlice, position: Sequence[float], *, scale: float = 0.38
) -> np.ndarray:
    """``frame`` (H, W, 3) uint8 with ``belief`` as an inset in its top-left corner (nearest neighbour, its
    height ``scale`` of the frame's, its width at most half the frame's, the slice's aspect kept) and the
    vehicle's ``position`` (m) as a blue dot; a new array."""
    out = np.array(frame, dtype=np.uint8, copy=True)
    h_img, w_img = out.shape[:2]
    ny, nx = belief.labels.shape
    height = max(8, int(round(scale * h_img)))
    width = int(round(height * nx / ny))
    if width > w_img // 2:  # a wide slice: at most half the frame's width, aspect kept
        width = w_img // 2
        height = max(8, int(round(width * ny / nx)))
    width = max(8, width)
    rows = (np.arange(height)[::-1] * ny // height).clip(0, ny - 1)  # image rows run down, y runs up
    cols = (np.arange(width) * nx // width).clip(0, nx - 1)
    inset = BELIEF_COLOURS[belief.labels[np.ix_(rows, cols)]]
    x0, x1, y0, y1 = belief.extent
    u = int((position[0] - x0) / (x1 - x0) * width)
    v = int((y1 - position[1]) / (y1 - y0) * height)
    if 0 <= u < width and 0 <= v < height:
        inset[max(v - 2, 0) : v + 3, max(u - 2, 0) : u + 3] = (31, 119, 180)
    pad = 4
    h = min(height, h_img - pad - 1)
    w = min(width, w_img - pad - 1)
    out[pad - 1 : pad + h + 1, pad - 1 : pad + w + 1] = 255  # a white frame around the inset
    out[pad : pad + h, pad : pad + w] = inset[:h, :w]
    return out
