"""Scenarios: the room, where episodes start and end, random obstacles, sensing range and reward weights.

Loaded from ``configs/scenarios/<name>.yaml`` (keys equal the fields of :class:`ScenarioConfig`)::

    ScenarioConfig.load("default")           # bundled name
    ScenarioConfig.load("my_room.yaml")      # or a path

Start positions and goals are drawn uniformly from ``start_region`` / ``goal_region`` (the whole room when
omitted), rejecting points whose bounding sphere would lie within ``spawn_margin`` of any surface.  With
``random_obstacles`` set (the ``cluttered`` scenario) boxes are redrawn on every reset and added to the
``room``'s fixed obstacles; ``random_structures`` (the ``stress_*`` scenarios; :mod:`aca_gym.structures`)
add tables, overhangs, thin slabs, slits, pockets, stacks and corridors the same way.  The env takes each
episode's room from :meth:`ScenarioConfig.draw_room` whenever :attr:`ScenarioConfig.redrawn` is true.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from aca_gym.config import Config, param
from aca_gym.disturbances import DisturbanceConfig
from aca_gym.room import ObstacleConfig, RoomConfig
from aca_gym.sensor_config import SensorConfig, coerce_sensor
from aca_gym.structures import StructureConfig, coerce_structures, footprint

__all__ = ["RegionConfig", "RandomObstaclesConfig", "ScenarioConfig"]


@dataclass(frozen=True)
class RegionConfig(Config):
    """An axis-aligned box of points ``low <= p <= high`` (m) in the room frame."""

    low: tuple[float, ...] = param(unit="m", length=3, doc="lower corner (x, y, z)")
    high: tuple[float, ...] = param(unit="m", length=3, doc="upper corner (x, y, z)")

    def _validate(self) -> None:
        for axis, lo, hi in zip("xyz", self.low, self.high, strict=True):
            if lo > hi:
                raise ValueError(f"RegionConfig.low[{axis}] = {lo:g} m must be <= high[{axis}] = {hi:g} m")

    def check_inside(self, size: tuple[float, ...], label: str) -> None:
        """Raise ValueError naming ``label`` unless the region lies inside a room of ``size`` (m)."""
        for axis, lo, hi, length in zip("xyz", self.low, self.high, size, strict=True):
            if lo < 0.0 or hi > length:
                raise ValueError(
                    f"{label} = [{lo:g}, {hi:g}] m along {axis} must lie inside the room's [0, {length:g}] m"
                )


@dataclass(frozen=True)
class RandomObstaclesConfig(Config):
    """Boxes drawn afresh on every reset: count, sizes and yaws uniform in the given ranges."""

    count_min: int = param(3, unit="-", low=0, high=64, doc="fewest obstacles")
    count_max: int = param(8, unit="-", low=0, high=64, doc="most obstacles")
    half_extent_low: tuple[float, ...] = param(
        (0.15, 0.15, 0.3), unit="m", low=0.01, length=3, doc="smallest half extents (hx, hy, hz)"
    )
    half_extent_high: tuple[float, ...] = param(
        (0.5, 0.5, 1.5), unit="m", low=0.01, length=3, doc="largest half extents (hx, hy, hz)"
    )
    yaw_max: float = param(math.pi / 2, unit="rad", low=0.0, high=math.pi, doc="yaw drawn from [-yaw_max, yaw_max]")
    on_floor: bool = param(True, doc="boxes stand on the floor (else they float at a random height)")
    size_step: float = param(
        0.05,
        unit="m",
        low=0.0,
        high=1.0,
        doc="half extents are rounded to multiples of this (0: not rounded), so that "
        "the env can reuse a bounded set of collision shapes",
    )

    def _validate(self) -> None:
        if self.count_min > self.count_max:
            raise ValueError(
                f"RandomObstaclesConfig.count_min = {self.count_min} must be <= count_max = {self.count_max}"
            )
        for axis, lo, hi in zip("xyz", self.half_extent_low, self.half_extent_high, strict=True):
            if lo > hi:
                raise ValueError(
                    f"RandomObstaclesConfig.half_extent_low[{axis}] = {lo:g} m must be <= "
                    f"half_extent_high[{axis}] = {hi:g} m"
                )

    def check_fits(self, size: tuple[float, ...]) -> None:
        """Raise ValueError unless the largest box (at any yaw) fits inside a room of ``size`` (m)."""
        hx, hy, hz = self.half_extent_high
        reach = math.hypot(hx, hy)
        if 2.0 * reach >= min(size[0], size[1]) or 2.0 * hz > size[2]:
            raise ValueError(
                f"RandomObstaclesConfig.half_extent_high = {list(self.half_extent_high)} m is too large for a "
                f"room of size {list(size)} m: need 2*hypot(hx, hy) < min(Lx, Ly) and 2*hz <= Lz"
            )

    def draw(self, size: tuple[float, ...], rng: np.random.Generator) -> tuple[ObstacleConfig, ...]:
        """Draw the obstacles for one episode with ``rng`` (every box lies inside a room of ``size``)."""
        count = int(rng.integers(self.count_min, self.count_max + 1))
        low, high = np.array(self.half_extent_low), np.array(self.half_extent_high)
        obstacles = []
        for _ in range(count):
            half = rng.uniform(low, high)
            if self.size_step > 0.0:
                half = np.clip(np.round(half / self.size_step) * self.size_step, low, high)
            yaw = float(rng.uniform(-self.yaw_max, self.yaw_max))
            c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
            # Half widths of the yawed box's footprint along x and y.
            ex, ey = c * half[0] + s * half[1], s * half[0] + c * half[1]
            x = rng.uniform(ex, size[0] - ex)
            y = rng.uniform(ey, size[1] - ey)
            z = half[2] if self.on_floor else rng.uniform(half[2], size[2] - half[2])
            obstacles.append(
                ObstacleConfig(
                    center=(float(x), float(y), float(z)), half_extents=tuple(float(h) for h in half), yaw=yaw
                )
            )
        return tuple(obstacles)


@dataclass(frozen=True)
class ScenarioConfig(Config):
    """A goal-reaching task in a room: geometry, start and goal distributions, sensing and reward.

    Bundled: ``configs/scenarios/<name>.yaml``; ``ScenarioConfig.load(None)`` loads ``default``.
    """

    config_kind: ClassVar[str | None] = "scenarios"
    default_config: ClassVar[str | None] = "default"

    description: str = param("", doc="one line: what the scenario is for")
    room: RoomConfig = param(default_factory=RoomConfig, doc="room size and fixed obstacles")
    vehicle: str = param("ardrone2", doc="bundled vehicle name or YAML path")
    start_region: RegionConfig | None = param(None, doc="where starts are drawn (null: the whole room)")
    goal_region: RegionConfig | None = param(None, doc="where goals are drawn (null: the whole room)")
    min_goal_distance: float = param(1.0, unit="m", low=0.0, doc="least start-to-goal distance")
    spawn_margin: float = param(
        0.1,
        unit="m",
        low=0.0,
        low_open=True,
        high=2.0,
        doc="starts and goals are clear of every surface by more than r + this",
    )
    random_obstacles: RandomObstaclesConfig | None = param(None, doc="obstacles redrawn every reset")
    ray_range: float = param(5.0, unit="m", low=0.0, low_open=True, high=100.0, doc="cap of the ray readings")
    goal_tolerance: float = param(0.3, unit="m", low=0.0, low_open=True, doc="success radius around the goal")
    progress_weight: float = param(1.0, unit="1/m", low=0.0, doc="reward per m of approach to the goal")
    success_bonus: float = param(10.0, unit="-", low=0.0, doc="reward on reaching the goal")
    collision_penalty: float = param(10.0, unit="-", low=0.0, doc="reward subtracted on a collision step")
    control_cost_weight: float = param(
        0.01, unit="-", low=0.0, doc="per-step cost times |action|^2 (normalised action)"
    )
    disturbances: DisturbanceConfig = param(
        default_factory=DisturbanceConfig,
        convert=lambda value, label: {} if value is None else value,
        doc="faults the env applies (aca_gym.disturbances; empty or absent: none)",
    )
    random_structures: tuple[StructureConfig, ...] = param(
        default_factory=tuple,
        convert=coerce_structures,
        doc="structures redrawn every reset (aca_gym.structures; each a mapping with a 'kind')",
    )
    sensor: SensorConfig | None = param(
        None,
        convert=coerce_sensor,
        doc="on-board range sensor (aca_gym.sensor_config: lidar, depth or a mapping; null: none)",
    )
    structure_spacing: float = param(
        0.8,
        unit="m",
        low=0.0,
        high=10.0,
        doc="least gap along x or y between a random structure's footprint and every obstacle placed before it",
    )

    def _validate(self) -> None:
        for label, region in (
            ("ScenarioConfig.start_region", self.start_region),
            ("ScenarioConfig.goal_region", self.goal_region),
        ):
            if region is not None:
                region.check_inside(self.room.size, label)
        if self.random_obstacles is not None:
            self.random_obstacles.check_fits(self.room.size)
        for i, structure in enumerate(self.random_structures):
            structure.check_fits(self.room.size, f"ScenarioConfig.random_structures[{i}]")

    @property
    def redrawn(self) -> bool:
        """Whether :meth:`draw_room` depends on the generator (random obstacles or random structures)."""
        return self.random_obstacles is not None or bool(self.random_structures)

    def draw_room(self, rng: np.random.Generator) -> RoomConfig:
        """This episode's room: the fixed obstacles, then the random boxes, then the random structures.

        Without random parts it is ``self.room`` and ``rng`` is not used.  Each structure keeps
        ``structure_spacing`` (m) from the footprints of every obstacle placed before it.

        Parameters
        ----------
        rng : numpy.random.Generator
            The episode's generator (the env passes ``self.np_random``): same state, same room.
        """
        if not self.redrawn:
            return self.room
        size = self.room.size
        obstacles = self.room.obstacles
        if self.random_obstacles is not None:
            obstacles = obstacles + self.random_obstacles.draw(size, rng)
        if self.random_structures:
            occupied = [footprint(ob) for ob in obstacles]
            for structure in self.random_structures:
                obstacles = obstacles + structure.draw(size, rng, occupied, self.structure_spacing)
        return RoomConfig(size=size, obstacles=obstacles)

    @classmethod
    def load(cls, source: ScenarioConfig | str | Path | Any = None) -> ScenarioConfig:
        """A bundled scenario (``default``, ``paper_boundary``, ...), a YAML file, a mapping or an instance
        (:meth:`Config.load`)."""
        return super().load(source)
