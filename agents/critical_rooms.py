"""Rooms whose obstacles sit at the distances where the shield's geometry has coincidences.

The shield grows every surface by ``d = r + margin`` (the vehicle's radius r and the shield's margin, m).  Two
grown surfaces coincide where the true ones lie ``2 d`` apart, meet where they lie ``d`` apart... and touch where
the true ones touch.  Rooms users build on a grid (cabinets against walls, shelves side by side) hit these
distances exactly.  :func:`critical_room` draws a room whose boxes stand at those gaps from the walls, the
ceiling and each other, and :func:`layer_start` a start inside a margin layer (clearance in (0, margin)), which
``reset`` accepts.  Both are seeded: the same generator state gives the same room and start.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["CRITICAL_GAPS", "critical_gaps", "critical_room", "layer_start"]

#: The gaps (in units of d = r + margin, plus 0: touching) at which boxes are placed.
CRITICAL_GAPS = (2.0, 1.0, 0.0)


def critical_gaps(radius: float, margin: float) -> tuple[float, ...]:
    """The critical gaps (m) for a vehicle of bounding radius ``radius`` (m) and shield margin ``margin`` (m)."""
    if not radius > 0 or not margin >= 0:
        raise ValueError(f"radius = {radius!r} m must be > 0 and margin = {margin!r} m >= 0")
    d = radius + margin
    return tuple(g * d for g in CRITICAL_GAPS)


def critical_room(rng: np.random.Generator, radius: float, margin: float, n_boxes: int = 3) -> dict[str, Any]:
    """A room (the ``room`` dict of ``gymnasium.make("ACARoom-v0", room=...)``) with ``n_boxes`` boxes at
    critical gaps.

    The first box stands in a corner of the room at gap ``g1`` from one wall and ``g2`` from the other, its top
    at gap ``g3`` below the ceiling (all drawn from :func:`critical_gaps`; half the boxes take one gap for all
    three, so that their grown corner lands on the grown room's corner); each further box stands beside the
    previous one at a critical gap along x, against the near or the far wall at critical gaps.  The room keeps a free
    region of at least 1.5 m beside the boxes, so a start and a goal exist.

    Parameters
    ----------
    rng : numpy.random.Generator
        The source of every choice.
    radius : float
        The vehicle's bounding radius r (m), > 0.
    margin : float
        The shield's margin (m), >= 0.
    n_boxes : int
        Boxes, in [1, 6].
    """
    if not 1 <= n_boxes <= 6:
        raise ValueError(f"n_boxes = {n_boxes!r} must lie in [1, 6]")
    gaps = critical_gaps(radius, margin)
    size = np.array([rng.uniform(6.0, 9.0), rng.uniform(5.0, 7.0), rng.uniform(2.6, 3.4)])
    size = np.round(size, 2)
    obstacles: list[dict[str, Any]] = []
    x = 0.0
    for i in range(n_boxes):
        half = np.round(rng.uniform([0.2, 0.2, 0.0], [0.6, 0.6, 0.0]), 2)
        top_gap = float(rng.choice(gaps))
        height = size[2] - top_gap
        if rng.random() < 0.3:  # a shelf: standing, but lower than the ceiling by a free gap
            height = float(np.round(rng.uniform(0.4, size[2] - 2 * (radius + margin) - 0.3), 2))
        half[2] = height / 2.0
        gap_x = float(rng.choice(gaps))
        gap_y = float(rng.choice(gaps))
        if rng.random() < 0.5:  # one gap to both walls and the ceiling: the grown corners coincide
            gap_y = top_gap = gap_x
            height = size[2] - top_gap
            half[2] = height / 2.0
        if i == 0 or x + gap_x + 2 * half[0] > size[0] - 2.0:
            x = 0.0
        low_x = x + gap_x
        against_far_wall = bool(rng.random() < 0.5)
        center_y = size[1] - gap_y - half[1] if against_far_wall else gap_y + half[1]
        obstacles.append(
            {
                "center": [low_x + half[0], float(center_y), float(half[2])],
                "half_extents": [float(half[0]), float(half[1]), float(half[2])],
                "yaw": 0.0,
            }
        )
        x = low_x + 2 * half[0]
    return {"size": [float(s) for s in size], "obstacles": obstacles}


def layer_start(rng: np.random.Generator, room: dict[str, Any], radius: float, margin: float) -> list[float] | None:
    """A start (m) inside the margin layer of the floor, the ceiling or a wall (clearance in (0, margin) there),
    in the room's free middle, or None if ``margin`` is 0 (no layer).  The depth into the layer is drawn in
    [0.2, 0.8] margin."""
    if margin <= 0:
        return None
    size = np.array(room["size"], dtype=np.float64)
    point = np.array([size[0] - 1.0, size[1] / 2.0, size[2] / 2.0])
    inside = radius + margin * float(rng.uniform(0.2, 0.8))
    axis = int(rng.integers(0, 3))
    point[axis] = inside if rng.random() < 0.5 or axis == 0 else size[axis] - inside
    if axis == 0:  # the far wall: the boxes stand near x = 0
        point[0] = size[0] - inside
    return [float(c) for c in point]


def fly_critical(cell: dict[str, Any]) -> dict[str, Any]:
    """Fly ``cell["episodes"]`` episodes in critical rooms, shielded and unshielded on the same rooms and seeds.

    Parameters
    ----------
    cell : dict
        ``vehicle`` (a bundled name), ``margin`` (m), ``seed`` (int), ``episodes`` (int), ``seconds`` (s),
        ``operators`` (names; episode k flies ``operators[k % len]``), and ``faults``: a list of
        ``disturbances`` dicts (episode k flies ``faults[k % len]``; ``[{}]`` for none).
        Three of every four episodes start inside a margin layer (:func:`layer_start`).

    Returns
    -------
    dict
        The cell, with ``shielded`` and ``unshielded``: ``episodes``, ``collisions``, ``min_clearance`` (m), and
        for the shielded run ``rooms``: the rooms of the colliding episodes (for a regression test).
    """
    from aca_gym.vehicle import VehicleConfig

    from .evaluation import run_episode
    from .factory import make_env
    from .operators import make_operator

    radius = VehicleConfig.load(cell["vehicle"]).radius
    out = dict(cell)
    runs = {"shielded": [], "unshielded": []}
    for k in range(cell["episodes"]):
        seed = cell["seed"] + k
        rng = np.random.default_rng([seed, 7919])
        room = critical_room(rng, radius, cell["margin"], n_boxes=int(rng.integers(1, 5)))
        start = layer_start(rng, room, radius, cell["margin"]) if k % 4 else None
        faults = cell["faults"][k % len(cell["faults"])]
        name = cell["operators"][k % len(cell["operators"])]
        for key, shielded in (("shielded", True), ("unshielded", False)):
            env = make_env(
                "default",
                shield=shielded,
                shield_config={"margin": cell["margin"]},
                episode_seconds=cell["seconds"],
                room=room,
                vehicle=cell["vehicle"],
                disturbances=faults,
            )
            try:
                base = env.unwrapped
                operator = make_operator(name, base.room, base.command_limits, seed=seed)
                options = {"position": start} if start is not None else None
                rec = run_episode(env, operator, seed, options=options)
            finally:
                env.close()
            runs[key].append((rec, room, start, name, faults))
    for key, records in runs.items():
        out[key] = {
            "episodes": len(records),
            "collisions": sum(bool(r.collision) for r, *_ in records),
            "min_clearance": min((float(r.min_clearance) for r, *_ in records), default=float("nan")),
        }
    out["shielded"]["rooms"] = [
        {"room": room, "start": start, "operator": name, "faults": faults, "seed": r.seed}
        for r, room, start, name, faults in runs["shielded"]
        if r.collision
    ]
    return out
