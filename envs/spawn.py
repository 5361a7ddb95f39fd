"""Drawing start positions and goals in a room's free space."""

from __future__ import annotations

import itertools

import numpy as np

from aca_gym.scenario import RegionConfig

from .collision import RoomGeometry

__all__ = ["spawn_box", "draw_free_point", "region_has_free_point"]


def spawn_box(
    region: RegionConfig | None, size: tuple[float, ...], clearance: float, label: str
) -> tuple[np.ndarray, np.ndarray]:
    """The part of ``region`` (the whole room if None) at least ``clearance`` (m) from every wall.

    Raises
    ------
    ValueError
        Naming ``label`` if nothing of the region is that far from the walls.
    """
    size_arr = np.asarray(size, dtype=np.float64)
    low = np.full(3, clearance)
    high = size_arr - clearance
    if region is not None:
        low = np.maximum(low, region.low)
        high = np.minimum(high, region.high)
    if np.any(low > high):
        bounds = "the room" if region is None else f"[{list(region.low)}, {list(region.high)}] m"
        raise ValueError(
            f"{label} = {bounds} leaves no point clear of the walls by more than r + spawn_margin = "
            f"{clearance:g} m in a room of size {list(size)} m; widen it or use a smaller vehicle"
        )
    return low, high


def draw_free_point(
    rng: np.random.Generator,
    low: np.ndarray,
    high: np.ndarray,
    geometry: RoomGeometry,
    clearance: float,
    tries: int = 500,
    away_from: np.ndarray | None = None,
    min_distance: float = 0.0,
) -> np.ndarray | None:
    """A point uniform in ``[low, high]`` (m) whose distance to every surface exceeds ``clearance`` (m).

    With ``away_from``, the point is also at least ``min_distance`` (m) from it.  Returns None when
    ``tries`` draws all fail.
    """
    for _ in range(tries):
        point = rng.uniform(low, high)
        if geometry.signed_distance(point[0], point[1], point[2]) <= clearance:
            continue
        if away_from is not None and float(np.linalg.norm(point - away_from)) < min_distance:
            continue
        return point
    return None


def region_has_free_point(
    low: np.ndarray, high: np.ndarray, geometry: RoomGeometry, clearance: float, samples_per_axis: int = 7
) -> bool:
    """Whether any point of a regular grid over ``[low, high]`` (m) is more than ``clearance`` (m) free."""
    axes = [np.linspace(lo, hi, samples_per_axis) for lo, hi in zip(low, high, strict=True)]
    return any(geometry.signed_distance(x, y, z) > clearance for x, y, z in itertools.product(*axes))
