"""Random structures for stress scenarios: tables, overhangs, thin slabs, slits, pockets, stacks, corridors.

Each structure config draws, from the episode's generator, one or more instances of a shape made of solid
boxes (:class:`~aca_gym.room.ObstacleConfig`) and places them in the room.  A scenario lists them under
``random_structures``, each with a ``kind``::

    random_structures:
      - {kind: overhang, count_min: 1, count_max: 3, gap_low: 0.6, gap_high: 1.0}
      - {kind: slit, orientation: vertical, gap_low: 0.3, gap_high: 0.5}

Rules every kind keeps:

- An instance is built in its own frame (x, y about its origin; z measured from the floor), turned by a yaw
  drawn from ``[-yaw_max, yaw_max]`` (rad) and placed so that its whole footprint lies in the ``area``
  (``area_low`` .. ``area_high``, (x, y) in m; the whole floor when null) and inside the room.
- The footprint (the x-y bounding rectangle) of an instance keeps at least ``spacing`` (m) from those of the
  obstacles placed before it, so that structures never fuse into a wall across the room; an instance that
  finds no such place in a bounded number of tries is left out (so ``count_min`` is the most that may be
  missing, never a guarantee).
- Boxes that a kind describes as touching share a face exactly (a table's legs and its top, a pocket's walls,
  the levels of a stack).
- Lengths drawn at random are rounded to multiples of ``size_step`` (m), so the env reuses a bounded set of
  collision shapes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from aca_gym.config import Config, param
from aca_gym.room import ObstacleConfig

__all__ = [
    "StructureConfig",
    "TableConfig",
    "OverhangConfig",
    "SlabConfig",
    "SlitConfig",
    "PocketConfig",
    "StackConfig",
    "CorridorConfig",
    "STRUCTURE_KINDS",
    "coerce_structures",
    "footprint",
]

#: Placement attempts per instance before it is left out.
_PLACEMENT_TRIES = 64

#: A box in a structure's frame: centre (3,) and half extents (3,), in m.
_Box = tuple[tuple[float, float, float], tuple[float, float, float]]


def footprint(obstacle: ObstacleConfig) -> np.ndarray:
    """The x-y bounding rectangle ``(x_min, y_min, x_max, y_max)`` (m) of an obstacle at its yaw."""
    corners = obstacle.corners()
    return np.array([corners[:, 0].min(), corners[:, 1].min(), corners[:, 0].max(), corners[:, 1].max()])


def _apart(a: np.ndarray, b: np.ndarray, spacing: float) -> bool:
    """Whether two rectangles ``(x_min, y_min, x_max, y_max)`` are at least ``spacing`` (m) apart along x or y."""
    return bool(a[0] >= b[2] + spacing or b[0] >= a[2] + spacing or a[1] >= b[3] + spacing or b[1] >= a[3] + spacing)


def _length(rng: np.random.Generator, low: float, high: float, step: float) -> float:
    """A length uniform in ``[low, high]`` (m), rounded to a multiple of ``step`` (0: not rounded) and kept in range."""
    value = float(rng.uniform(low, high))
    if step > 0.0:
        # Rounded again to 1e-9 m, so that equal grid points are equal floats (one collision shape each).
        value = min(max(round(round(value / step) * step, 9), low), high)
    return value


def _yaw_reach(hx: float, hy: float, yaw_max: float) -> tuple[float, float]:
    """Largest half widths along x and y (m) of a rectangle ``(hx, hy)`` turned by any yaw in [-yaw_max, yaw_max].

    On [0, pi/2] the half widths ``cos * hx + sin * hy`` and ``sin * hx + cos * hy`` each have one peak (at
    ``atan2(hy, hx)`` and ``atan2(hx, hy)``), and larger yaws repeat them mirrored, so the maximum is at a
    peak inside the interval or at its ends.
    """
    end = min(yaw_max, math.pi / 2.0)
    candidates = [0.0, end] + [a for a in (math.atan2(hy, hx), math.atan2(hx, hy)) if a <= end]
    return (
        max(math.cos(a) * hx + math.sin(a) * hy for a in candidates),
        max(math.sin(a) * hx + math.cos(a) * hy for a in candidates),
    )


@dataclass(frozen=True)
class StructureConfig(Config):
    """What every kind of random structure shares: how many, where, at which yaw, on which size grid."""

    kind: str = param("", doc="which structure (see STRUCTURE_KINDS)")
    count_min: int = param(1, unit="-", low=0, high=32, doc="fewest instances per episode")
    count_max: int = param(1, unit="-", low=0, high=32, doc="most instances per episode")
    area_low: tuple[float, ...] | None = param(
        None, unit="m", length=2, doc="lower (x, y) corner of where instances stand (null: the room's)"
    )
    area_high: tuple[float, ...] | None = param(
        None, unit="m", length=2, doc="upper (x, y) corner of where instances stand (null: the room's)"
    )
    yaw_max: float = param(0.0, unit="rad", low=0.0, high=math.pi, doc="yaw drawn from [-yaw_max, yaw_max]")
    size_step: float = param(0.05, unit="m", low=0.0, high=0.5, doc="drawn lengths are rounded to multiples of this")

    def _validate(self) -> None:
        name = type(self).__name__
        if self.count_min > self.count_max:
            raise ValueError(f"{name}.count_min = {self.count_min} must be <= count_max = {self.count_max}")
        if (self.area_low is None) != (self.area_high is None):
            raise ValueError(f"{name}.area_low and area_high must be given together (or both null)")
        if self.area_low is not None:
            for axis, lo, hi in zip("xy", self.area_low, self.area_high, strict=True):
                if lo >= hi:
                    raise ValueError(f"{name}.area_low[{axis}] = {lo:g} m must be < area_high[{axis}] = {hi:g} m")
        self._check_ranges()

    def _ordered(self, field: str) -> None:
        """Raise unless ``<field>_low <= <field>_high`` (scalars or element-wise)."""
        low, high = getattr(self, f"{field}_low"), getattr(self, f"{field}_high")
        if np.any(np.asarray(low) > np.asarray(high)):
            raise ValueError(f"{type(self).__name__}.{field}_low = {low} m must be <= {field}_high = {high} m")

    # ------------------------------------------------------------------ what each kind defines
    def _check_ranges(self) -> None:
        """Checks between this kind's own fields (raise ValueError naming them)."""

    def _check_height(self, height: float) -> None:
        """Raise ValueError unless every instance fits under a ceiling at ``height`` (m)."""

    def _max_half_footprint(self) -> tuple[float, float]:
        """Bound (m) on ``max |x|`` and ``max |y|`` of any instance's boxes in its own frame."""
        raise NotImplementedError

    def _boxes(self, height: float, rng: np.random.Generator) -> list[_Box]:
        """One instance's boxes in its own frame, drawn with ``rng``, for a room ``height`` (m) high."""
        raise NotImplementedError

    # ------------------------------------------------------------------ shared
    def area(self, size: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """The (x, y) rectangle (m) instances stand in: ``area_low .. area_high``, or the room's floor."""
        if self.area_low is None:
            return np.zeros(2), np.array(size[:2], dtype=np.float64)
        return np.array(self.area_low), np.array(self.area_high)

    def check_fits(self, size: Sequence[float], label: str | None = None) -> None:
        """Raise ValueError (naming ``label``) unless every instance fits in a room of ``size`` (m)."""
        label = label or type(self).__name__
        low, high = self.area(size)
        if np.any(low < 0.0) or np.any(high > np.asarray(size[:2])):
            raise ValueError(
                f"{label}.area = [{low.tolist()}, {high.tolist()}] m must lie inside the room's floor "
                f"[0, {size[0]:g}] x [0, {size[1]:g}] m"
            )
        self._check_height(float(size[2]))
        reach = np.array(_yaw_reach(*self._max_half_footprint(), self.yaw_max))
        if np.any(2.0 * reach > high - low):
            raise ValueError(
                f"{label}: the largest instance (half footprint {list(self._max_half_footprint())} m, yaw up to "
                f"{self.yaw_max:g} rad) needs {(2.0 * reach).round(3).tolist()} m, more than the area's "
                f"{(high - low).round(3).tolist()} m; shrink its sizes or widen area_low .. area_high"
            )

    def draw(
        self,
        size: Sequence[float],
        rng: np.random.Generator,
        occupied: list[np.ndarray] | None = None,
        spacing: float = 0.0,
    ) -> tuple[ObstacleConfig, ...]:
        """This episode's instances, drawn with ``rng``, as solid boxes inside a room of ``size`` (m).

        Parameters
        ----------
        size : sequence of float
            Room extent ``(Lx, Ly, Lz)`` (m).
        rng : numpy.random.Generator
            The episode's generator (same state -> same boxes).
        occupied : list of numpy.ndarray, optional
            Footprints ``(x_min, y_min, x_max, y_max)`` (m) to keep ``spacing`` from; the footprint of
            each placed instance is appended.
        spacing : float
            Least gap (m) along x or y between an instance's footprint and each occupied one.
        """
        occupied = [] if occupied is None else occupied
        low, high = self.area(size)
        placed: list[ObstacleConfig] = []
        for _ in range(int(rng.integers(self.count_min, self.count_max + 1))):
            boxes = self._boxes(float(size[2]), rng)
            yaw = float(rng.uniform(-self.yaw_max, self.yaw_max)) if self.yaw_max > 0.0 else 0.0
            local = [ObstacleConfig(center=c, half_extents=h, yaw=yaw) for c, h in self._turned(boxes, yaw)]
            rects = np.array([footprint(o) for o in local])
            rect = np.concatenate([rects[:, :2].min(axis=0), rects[:, 2:].max(axis=0)])
            lo = low - rect[:2]
            hi = np.maximum(high - rect[2:], lo)
            for _ in range(_PLACEMENT_TRIES):
                origin = rng.uniform(lo, hi)
                shifted = rect + np.tile(origin, 2)
                if all(_apart(shifted, other, spacing) for other in occupied):
                    break
            else:
                continue
            occupied.append(shifted)
            dx, dy = float(origin[0]), float(origin[1])
            placed.extend(
                ObstacleConfig(
                    center=(o.center[0] + dx, o.center[1] + dy, o.center[2]), half_extents=o.half_extents, yaw=yaw
                )
                for o in local
            )
        return tuple(placed)

    @staticmethod
    def _turned(boxes: list[_Box], yaw: float) -> list[_Box]:
        """The boxes with their centres turned by ``yaw`` (rad) about the structure's origin."""
        c, s = math.cos(yaw), math.sin(yaw)
        return [((c * x - s * y, s * x + c * y, z), half) for (x, y, z), half in boxes]


@dataclass(frozen=True)
class TableConfig(StructureConfig):
    """A table: a top slab resting on four legs that touch its underside; the gap below is ``height``."""

    kind: str = param("table", choices=("table",), doc="a top slab on four legs")
    top_half_low: tuple[float, ...] = param((0.4, 0.3), unit="m", low=0.05, length=2, doc="smallest top (hx, hy)")
    top_half_high: tuple[float, ...] = param((0.8, 0.5), unit="m", low=0.05, length=2, doc="largest top (hx, hy)")
    top_thickness: float = param(0.05, unit="m", low=0.0, low_open=True, high=0.5, doc="thickness of the top")
    leg_width: float = param(0.06, unit="m", low=0.0, low_open=True, high=0.5, doc="side of each square leg")
    height_low: float = param(0.6, unit="m", low=0.0, low_open=True, doc="lowest underside of the top")
    height_high: float = param(1.0, unit="m", low=0.0, low_open=True, doc="highest underside of the top")

    def _check_ranges(self) -> None:
        self._ordered("top_half")
        self._ordered("height")
        if self.leg_width > 2.0 * min(self.top_half_low):
            raise ValueError(
                f"TableConfig.leg_width = {self.leg_width:g} m must fit under the smallest top "
                f"(<= {2.0 * min(self.top_half_low):g} m)"
            )

    def _check_height(self, height: float) -> None:
        if self.height_high + self.top_thickness > height:
            raise ValueError(
                f"TableConfig.height_high + top_thickness = {self.height_high + self.top_thickness:g} "
                f"m must not exceed the room's height {height:g} m"
            )

    def _max_half_footprint(self) -> tuple[float, float]:
        return float(self.top_half_high[0]), float(self.top_half_high[1])

    def _boxes(self, height: float, rng: np.random.Generator) -> list[_Box]:
        step = self.size_step
        hx = _length(rng, self.top_half_low[0], self.top_half_high[0], step)
        hy = _length(rng, self.top_half_low[1], self.top_half_high[1], step)
        h = _length(rng, self.height_low, self.height_high, step)
        t, w = self.top_thickness, self.leg_width / 2.0
        boxes: list[_Box] = [((0.0, 0.0, h + t / 2.0), (hx, hy, t / 2.0))]
        for sx in (-1.0, 1.0):
            for sy in (-1.0, 1.0):
                boxes.append(((sx * (hx - w), sy * (hy - w), h / 2.0), (w, w, h / 2.0)))
        return boxes


@dataclass(frozen=True)
class OverhangConfig(StructureConfig):
    """A box hanging from the ceiling whose underside is ``gap`` (m) above the floor."""

    kind: str = param("overhang", choices=("overhang",), doc="a box hanging from the ceiling")
    half_low: tuple[float, ...] = param((0.3, 0.3), unit="m", low=0.05, length=2, doc="smallest (hx, hy)")
    half_high: tuple[float, ...] = param((0.8, 0.6), unit="m", low=0.05, length=2, doc="largest (hx, hy)")
    gap_low: float = param(0.6, unit="m", low=0.0, low_open=True, doc="lowest underside above the floor")
    gap_high: float = param(1.0, unit="m", low=0.0, low_open=True, doc="highest underside above the floor")

    def _check_ranges(self) -> None:
        self._ordered("half")
        self._ordered("gap")

    def _check_height(self, height: float) -> None:
        if self.gap_high >= height:
            raise ValueError(f"OverhangConfig.gap_high = {self.gap_high:g} m must be below the ceiling ({height:g} m)")

    def _max_half_footprint(self) -> tuple[float, float]:
        return float(self.half_high[0]), float(self.half_high[1])

    def _boxes(self, height: float, rng: np.random.Generator) -> list[_Box]:
        step = self.size_step
        hx = _length(rng, self.half_low[0], self.half_high[0], step)
        hy = _length(rng, self.half_low[1], self.half_high[1], step)
        gap = _length(rng, self.gap_low, self.gap_high, step)
        return [((0.0, 0.0, (gap + height) / 2.0), (hx, hy, (height - gap) / 2.0))]


@dataclass(frozen=True)
class SlabConfig(StructureConfig):
    """A thin slab (at most 4 cm thick): a floating horizontal shelf, or a vertical panel.

    Horizontal: ``length`` along x, ``width`` along y, its mid-plane at ``height`` (m) above the floor.
    Vertical: ``length`` along x, ``width`` is its height, its lower edge at ``height`` (m) above the floor.
    """

    kind: str = param("slab", choices=("slab",), doc="a thin slab")
    orientation: str = param("horizontal", choices=("horizontal", "vertical"), doc="the slab's plane")
    thickness: float = param(0.02, unit="m", low=0.0, low_open=True, high=0.04, doc="full thickness (<= 4 cm)")
    length_low: float = param(0.6, unit="m", low=0.05, doc="shortest extent along x")
    length_high: float = param(1.5, unit="m", low=0.05, doc="longest extent along x")
    width_low: float = param(0.4, unit="m", low=0.05, doc="narrowest second extent (y, or z when vertical)")
    width_high: float = param(1.0, unit="m", low=0.05, doc="widest second extent (y, or z when vertical)")
    height_low: float = param(0.6, unit="m", low=0.0, doc="lowest mid-plane (horizontal) or lower edge (vertical)")
    height_high: float = param(2.0, unit="m", low=0.0, doc="highest mid-plane (horizontal) or lower edge (vertical)")

    def _check_ranges(self) -> None:
        self._ordered("length")
        self._ordered("width")
        self._ordered("height")

    def _check_height(self, height: float) -> None:
        half = self.thickness / 2.0
        if self.orientation == "horizontal":
            top, bottom = self.height_high + half, self.height_low - half
        else:
            top, bottom = self.height_high + self.width_high, self.height_low
        if top > height or bottom < 0.0:
            raise ValueError(
                f"SlabConfig ({self.orientation}): height_low .. height_high = {self.height_low:g} .. "
                f"{self.height_high:g} m puts the slab outside [0, {height:g}] m"
            )

    def _max_half_footprint(self) -> tuple[float, float]:
        second = self.width_high / 2.0 if self.orientation == "horizontal" else self.thickness / 2.0
        return self.length_high / 2.0, second

    def _boxes(self, height: float, rng: np.random.Generator) -> list[_Box]:
        step = self.size_step
        length = _length(rng, self.length_low, self.length_high, step)
        width = _length(rng, self.width_low, self.width_high, step)
        z = _length(rng, self.height_low, self.height_high, step)
        half = self.thickness / 2.0
        if self.orientation == "horizontal":
            return [((0.0, 0.0, z), (length / 2.0, width / 2.0, half))]
        return [((0.0, 0.0, z + width / 2.0), (length / 2.0, half, width / 2.0))]


@dataclass(frozen=True)
class SlitConfig(StructureConfig):
    """Two walls with a slit of width ``gap`` (m) between them, narrower than the vehicle for the defaults.

    Vertical: two walls side by side along x (lengths drawn separately), the slit a vertical gap between
    their inner ends.  Horizontal: a wall on the floor and one above it up to ``height``, the slit a
    horizontal gap centred at ``slit_height`` (m).
    """

    kind: str = param("slit", choices=("slit",), doc="two walls with a narrow gap between them")
    orientation: str = param("vertical", choices=("vertical", "horizontal"), doc="the slit's direction")
    gap_low: float = param(0.3, unit="m", low=0.01, doc="narrowest slit")
    gap_high: float = param(0.5, unit="m", low=0.01, doc="widest slit")
    wall_length_low: float = param(0.6, unit="m", low=0.05, doc="shortest wall (along x)")
    wall_length_high: float = param(1.2, unit="m", low=0.05, doc="longest wall (along x)")
    thickness: float = param(0.1, unit="m", low=0.0, low_open=True, high=1.0, doc="wall thickness (along y)")
    height: float | None = param(None, unit="m", low=0.0, low_open=True, doc="top of the walls (null: the ceiling)")
    slit_height_low: float = param(0.8, unit="m", low=0.0, doc="lowest centre of a horizontal slit")
    slit_height_high: float = param(1.6, unit="m", low=0.0, doc="highest centre of a horizontal slit")

    def _check_ranges(self) -> None:
        self._ordered("gap")
        self._ordered("wall_length")
        self._ordered("slit_height")

    def _check_height(self, height: float) -> None:
        top = height if self.height is None else self.height
        if top > height:
            raise ValueError(f"SlitConfig.height = {top:g} m must not exceed the room's height {height:g} m")
        if self.orientation == "horizontal" and (
            self.slit_height_low - self.gap_high / 2.0 <= 0.0 or self.slit_height_high + self.gap_high / 2.0 >= top
        ):
            raise ValueError(
                f"SlitConfig.slit_height_low .. slit_height_high = {self.slit_height_low:g} .. "
                f"{self.slit_height_high:g} m +- gap_high / 2 must lie strictly inside (0, {top:g}) m"
            )

    def _max_half_footprint(self) -> tuple[float, float]:
        if self.orientation == "vertical":
            return self.gap_high / 2.0 + self.wall_length_high, self.thickness / 2.0
        return self.wall_length_high / 2.0, self.thickness / 2.0

    def _boxes(self, height: float, rng: np.random.Generator) -> list[_Box]:
        step, half_t = self.size_step, self.thickness / 2.0
        top = height if self.height is None else self.height
        gap = _length(rng, self.gap_low, self.gap_high, step)
        if self.orientation == "vertical":
            left = _length(rng, self.wall_length_low, self.wall_length_high, step)
            right = _length(rng, self.wall_length_low, self.wall_length_high, step)
            return [
                ((-(gap + left) / 2.0, 0.0, top / 2.0), (left / 2.0, half_t, top / 2.0)),
                (((gap + right) / 2.0, 0.0, top / 2.0), (right / 2.0, half_t, top / 2.0)),
            ]
        length = _length(rng, self.wall_length_low, self.wall_length_high, step)
        middle = _length(rng, self.slit_height_low, self.slit_height_high, step)
        below, above = middle - gap / 2.0, middle + gap / 2.0
        return [
            ((0.0, 0.0, below / 2.0), (length / 2.0, half_t, below / 2.0)),
            ((0.0, 0.0, (above + top) / 2.0), (length / 2.0, half_t, (top - above) / 2.0)),
        ]


@dataclass(frozen=True)
class PocketConfig(StructureConfig):
    """A concave pocket: a U of three touching walls on the floor (open towards +y), optionally roofed.

    The back wall spans the whole width; the two side walls touch its inner face; a roof (``roof: true``)
    rests on and touches all three.
    """

    kind: str = param("pocket", choices=("pocket",), doc="a U of touching walls")
    opening_low: float = param(0.9, unit="m", low=0.05, doc="narrowest inner width (x)")
    opening_high: float = param(1.4, unit="m", low=0.05, doc="widest inner width (x)")
    depth_low: float = param(0.6, unit="m", low=0.05, doc="shallowest inner depth (y)")
    depth_high: float = param(1.2, unit="m", low=0.05, doc="deepest inner depth (y)")
    thickness: float = param(0.1, unit="m", low=0.0, low_open=True, high=1.0, doc="wall (and roof) thickness")
    height_low: float = param(1.0, unit="m", low=0.05, doc="lowest wall height")
    height_high: float = param(2.0, unit="m", low=0.05, doc="highest wall height")
    roof: bool = param(False, doc="a roof slab on top of the walls (a cave open on one side)")

    def _check_ranges(self) -> None:
        self._ordered("opening")
        self._ordered("depth")
        self._ordered("height")

    def _check_height(self, height: float) -> None:
        top = self.height_high + (self.thickness if self.roof else 0.0)
        if top > height:
            raise ValueError(
                f"PocketConfig.height_high{' + thickness (roof)' if self.roof else ''} = {top:g} m "
                f"must not exceed the room's height {height:g} m"
            )

    def _max_half_footprint(self) -> tuple[float, float]:
        return self.opening_high / 2.0 + self.thickness, self.depth_high / 2.0 + self.thickness

    def _boxes(self, height: float, rng: np.random.Generator) -> list[_Box]:
        step, t = self.size_step, self.thickness
        width = _length(rng, self.opening_low, self.opening_high, step)
        depth = _length(rng, self.depth_low, self.depth_high, step)
        h = _length(rng, self.height_low, self.height_high, step)
        outer = width / 2.0 + t
        boxes: list[_Box] = [((0.0, -(depth + t) / 2.0, h / 2.0), (outer, t / 2.0, h / 2.0))]
        for side in (-1.0, 1.0):
            boxes.append(((side * (width + t) / 2.0, 0.0, h / 2.0), (t / 2.0, depth / 2.0, h / 2.0)))
        if self.roof:
            boxes.append(((0.0, -t / 2.0, h + t / 2.0), (outer, (depth + t) / 2.0, t / 2.0)))
        return boxes


@dataclass(frozen=True)
class StackConfig(StructureConfig):
    """Boxes stacked on the floor: each level rests on (touches) the one below, shifted by up to ``offset_max``.

    A level wider than the one below or shifted sideways makes an overhang and a concave corner.
    """

    kind: str = param("stack", choices=("stack",), doc="boxes stacked on each other")
    levels_min: int = param(2, unit="-", low=1, high=8, doc="fewest levels")
    levels_max: int = param(3, unit="-", low=1, high=8, doc="most levels")
    half_low: tuple[float, ...] = param((0.2, 0.2, 0.15), unit="m", low=0.02, length=3, doc="smallest (hx, hy, hz)")
    half_high: tuple[float, ...] = param((0.5, 0.5, 0.4), unit="m", low=0.02, length=3, doc="largest (hx, hy, hz)")
    offset_max: float = param(
        0.3,
        unit="m",
        low=0.0,
        doc="largest shift of a level's centre from the one below (kept within the lower level's footprint)",
    )

    def _check_ranges(self) -> None:
        self._ordered("half")
        if self.levels_min > self.levels_max:
            raise ValueError(f"StackConfig.levels_min = {self.levels_min} must be <= levels_max = {self.levels_max}")

    def _check_height(self, height: float) -> None:
        top = self.levels_max * 2.0 * self.half_high[2]
        if top > height:
            raise ValueError(
                f"StackConfig: levels_max x 2 x half_high[z] = {top:g} m must not exceed the room's height {height:g} m"
            )

    def _max_half_footprint(self) -> tuple[float, float]:
        hx, hy = self.half_high[0], self.half_high[1]
        more = self.levels_max - 1
        return hx + more * min(self.offset_max, hx), hy + more * min(self.offset_max, hy)

    def _boxes(self, height: float, rng: np.random.Generator) -> list[_Box]:
        step = self.size_step
        boxes: list[_Box] = []
        x = y = z = 0.0
        for level in range(int(rng.integers(self.levels_min, self.levels_max + 1))):
            half = tuple(_length(rng, lo, hi, step) for lo, hi in zip(self.half_low, self.half_high, strict=True))
            if level > 0:
                below = boxes[-1][1]
                dx, dy = rng.uniform(-self.offset_max, self.offset_max, 2)
                x += float(np.clip(dx, -below[0], below[0]))
                y += float(np.clip(dy, -below[1], below[1]))
            boxes.append(((x, y, z + half[2]), half))
            z += 2.0 * half[2]
        return boxes


@dataclass(frozen=True)
class CorridorConfig(StructureConfig):
    """A tight corridor along x: two parallel walls ``width`` (m) apart, optionally roofed (a tunnel)."""

    kind: str = param("corridor", choices=("corridor",), doc="two parallel walls")
    width_low: float = param(0.8, unit="m", low=0.05, doc="narrowest inner width (y)")
    width_high: float = param(1.1, unit="m", low=0.05, doc="widest inner width (y)")
    length_low: float = param(1.5, unit="m", low=0.05, doc="shortest corridor (x)")
    length_high: float = param(2.5, unit="m", low=0.05, doc="longest corridor (x)")
    thickness: float = param(0.1, unit="m", low=0.0, low_open=True, high=1.0, doc="wall (and roof) thickness")
    height: float | None = param(None, unit="m", low=0.0, low_open=True, doc="top of the walls (null: the ceiling)")
    roof: bool = param(False, doc="a roof slab resting on both walls (needs height + thickness <= the ceiling)")

    def _check_ranges(self) -> None:
        self._ordered("width")
        self._ordered("length")
        if self.roof and self.height is None:
            raise ValueError("CorridorConfig.roof = true needs a height below the ceiling (height is null)")

    def _check_height(self, height: float) -> None:
        top = (height if self.height is None else self.height) + (self.thickness if self.roof else 0.0)
        if top > height:
            raise ValueError(
                f"CorridorConfig.height{' + thickness (roof)' if self.roof else ''} = {top:g} m must "
                f"not exceed the room's height {height:g} m"
            )

    def _max_half_footprint(self) -> tuple[float, float]:
        return self.length_high / 2.0, self.width_high / 2.0 + self.thickness

    def _boxes(self, height: float, rng: np.random.Generator) -> list[_Box]:
        step, t = self.size_step, self.thickness
        width = _length(rng, self.width_low, self.width_high, step)
        length = _length(rng, self.length_low, self.length_high, step)
        top = height if self.height is None else self.height
        boxes: list[_Box] = [
            ((0.0, side * (width + t) / 2.0, top / 2.0), (length / 2.0, t / 2.0, top / 2.0)) for side in (-1.0, 1.0)
        ]
        if self.roof:
            boxes.append(((0.0, 0.0, top + t / 2.0), (length / 2.0, width / 2.0 + t, t / 2.0)))
        return boxes


#: ``kind`` -> its config class.
STRUCTURE_KINDS: dict[str, type[StructureConfig]] = {
    "table": TableConfig,
    "overhang": OverhangConfig,
    "slab": SlabConfig,
    "slit": SlitConfig,
    "pocket": PocketConfig,
    "stack": StackConfig,
    "corridor": CorridorConfig,
}


def coerce_structures(value: Any, label: str) -> Any:
    """Turn a list of mappings (each with a ``kind``) into structure configs; configs pass through."""
    if value is None:
        return ()
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__iter__"):
        raise TypeError(f"{label} must be a list of structures (mappings with a 'kind'), got {value!r}")
    items = []
    for i, item in enumerate(value):
        where = f"{label}[{i}]"
        if isinstance(item, StructureConfig):
            items.append(item)
            continue
        if not isinstance(item, Mapping):
            raise TypeError(f"{where} must be a mapping with a 'kind', got {item!r}")
        kind = item.get("kind")
        if kind not in STRUCTURE_KINDS:
            raise ValueError(f"{where}.kind = {kind!r} must be one of {', '.join(STRUCTURE_KINDS)}")
        items.append(STRUCTURE_KINDS[kind].from_dict(item, where=where))
    return tuple(items)
