"""Drawing start positions and goals in a room's free space."""

from __future__ import annotations

import heapq
import itertools

import numpy as np

from aca_gym.scenario import RegionConfig

from .collision import RoomGeometry

__all__ = ["spawn_box", "draw_free_point", "clearest_point"]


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


def clearest_point(
    low: np.ndarray,
    high: np.ndarray,
    geometry: RoomGeometry,
    clearance: float,
    tolerance: float = 1e-3,
    max_cells: int = 200_000,
) -> tuple[np.ndarray | None, float]:
    """A point of ``[low, high]`` (m) clear of every surface by more than ``clearance`` (m), and a bound.

    Best-first branch and bound over the box.  The signed distance to the room's surfaces is 1-Lipschitz,
    so no point of a cell with centre ``q`` and half diagonal ``rho`` is farther than
    ``signed_distance(q) + rho`` from a surface: that is the cell's upper bound.  The cell with the largest
    bound is examined first; its centre is the witness when its distance exceeds ``clearance``, else the
    cell is halved across its longest side.  Cells whose bound is at most ``clearance + tolerance`` are
    dropped.  The search is exact in what it returns: a witness is a point of the box whose distance
    exceeds ``clearance``; without one, the bound is proved (every point of the box is at most that far
    from a surface).  No random numbers are used.

    Parameters
    ----------
    low, high : numpy.ndarray, shape (3,)
        Corners of the box (m), ``low <= high``.
    geometry : RoomGeometry
        The room.
    clearance : float
        Required distance (m) from every surface.
    tolerance : float
        Cells that cannot beat ``clearance`` by more than this (m) are dropped.
    max_cells : int
        Cells examined at most.

    Returns
    -------
    witness : numpy.ndarray, shape (3,), or None
        A point (m) of the box whose distance to every surface exceeds ``clearance``, or None.
    bound : float
        With a witness, its distance (m) to the nearest surface; without one, a proved upper bound (m) on the
        distance of any point of the box to the nearest surface (at most ``clearance + tolerance`` unless
        ``max_cells`` ran out first).
    """
    low = np.asarray(low, dtype=np.float64)
    high = np.asarray(high, dtype=np.float64)
    if tolerance <= 0.0:
        raise ValueError(f"tolerance = {tolerance!r} m: must be > 0")
    if max_cells < 1:
        raise ValueError(f"max_cells = {max_cells!r}: must be >= 1")
    floor = clearance + tolerance
    heap: list[tuple[float, int, np.ndarray, np.ndarray]] = []
    counter = itertools.count()
    best_dropped = -np.inf

    def push(lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
        nonlocal best_dropped
        centre = 0.5 * (lo + hi)
        distance = geometry.signed_distance(centre[0], centre[1], centre[2])
        if distance > clearance:
            return centre
        bound = distance + 0.5 * float(np.linalg.norm(hi - lo))
        if bound <= floor:
            best_dropped = max(best_dropped, bound)
        else:
            heapq.heappush(heap, (-bound, next(counter), lo, hi))
        return None

    witness = push(low, high)
    cells = 1
    while witness is None and heap and cells < max_cells:
        _, _, lo, hi = heapq.heappop(heap)
        axis = int(np.argmax(hi - lo))
        middle = 0.5 * (lo[axis] + hi[axis])
        upper_lo, lower_hi = lo.copy(), hi.copy()
        upper_lo[axis] = lower_hi[axis] = middle
        witness = push(lo, lower_hi)
        if witness is None:
            witness = push(upper_lo, hi)
        cells += 2
    if witness is not None:
        return witness, geometry.signed_distance(witness[0], witness[1], witness[2])
    open_bound = -heap[0][0] if heap else -np.inf
    return None, float(max(best_dropped, open_bound))
