"""Where the shield gets its geometry: an *obstacle source*.

A source is any object with one method, ``facets(inflate) -> (F, 3, 3)``: every surface the vehicle must not
touch, as triangles ``(v0, v1, v2)`` (m) whose normals ``(v1 - v0) x (v2 - v0)`` point into free space, each
grown by ``inflate`` (m, >= 0) toward free space.  ``ACAShield`` reads its source on every reset (at the
detection inflation r (+ margin), at 0 for the true surface, and at the acceptance tolerance where the config
has one), so the three calls of one reset must return the same facets in the same order.

A source says which of its facets bound the room by an attribute ``enclosure_facets`` (int): the first that
many facets bound a convex enclosure of free space (the box room: 12), whose free space is the intersection of
their halfspaces; the shield treats them as planes (a path crossing one leaves the room anywhere, also beyond
the triangle, and a start in two margin layers at a room corner sees both).  A source without the attribute
declares no room (0): all its facets bound solids.  The room is never inferred from how facets connect.

Sources in this module:

``EnvFacets(env)``
    The env's own geometry, ``env.unwrapped.obstacle_facets(inflate)``: the shield's default.
``FixedFacets(facets)``
    A given set of triangles, e.g. a virtual wall the simulated room does not contain.

A :class:`~aca_gym.room.RoomConfig` is a source as it is (its ``facets(inflate)`` grows boxes exactly).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from aca_gym.geometry import facet_normals
from aca_gym.shields.collision import check_enclosure_count
from aca_gym.user_warnings import warn_user

__all__ = ["ObstacleSource", "EnvFacets", "FixedFacets", "check_source", "read_source", "read_enclosure"]


@runtime_checkable
class ObstacleSource(Protocol):
    """What the shield reads its obstacles from (see the module docstring)."""

    def facets(self, inflate: float) -> np.ndarray:
        """Every surface as triangles (F, 3, 3) (m), normals into free space, grown by ``inflate`` (m)."""
        ...


class EnvFacets:
    """The env's geometry: ``env.unwrapped.obstacle_facets(inflate)`` (read anew on each call), with the env's
    ``enclosure_facets`` (the leading facets that bound its room; 0 if the env has no such attribute).

    Parameters
    ----------
    env : gymnasium.Env
        Any env (wrapped or not) whose ``unwrapped`` has ``obstacle_facets(inflate)``.

    Raises
    ------
    TypeError
        If ``env.unwrapped`` has no callable ``obstacle_facets``.
    """

    def __init__(self, env: Any) -> None:
        base = getattr(env, "unwrapped", env)
        if not callable(getattr(base, "obstacle_facets", None)):
            raise TypeError(f"{type(base).__name__} has no obstacle_facets(inflate): pass obstacles= to the shield")
        self.base = base

    def facets(self, inflate: float) -> np.ndarray:
        """``env.unwrapped.obstacle_facets(inflate)`` (m)."""
        return self.base.obstacle_facets(inflate)

    @property
    def enclosure_facets(self) -> int:
        """``env.unwrapped.enclosure_facets`` (read anew, like the facets), 0 if the env declares no room."""
        return getattr(self.base, "enclosure_facets", 0)

    def __repr__(self) -> str:
        return f"EnvFacets({type(self.base).__name__})"


class FixedFacets:
    """A fixed set of triangles; ``facets(inflate)`` moves each one by ``inflate`` along its own normal.

    Moving a triangle along its normal is the exact growth of a plane or of a surface whose facets' extent
    does not matter (a large virtual wall).  The faces of a closed solid moved this way no longer meet at
    its edges: give a box-shaped world as a :class:`~aca_gym.room.RoomConfig` instead, which grows exactly.
    It declares no room (``enclosure_facets`` 0): moved this way, a room's faces no longer bound it.  Triangles
    that meet at an edge at an angle (the faces of a solid) draw a warning, since growing them opens the edge.

    Parameters
    ----------
    facets : array_like, shape (F, 3, 3)
        Triangles (m), normals ``(v1 - v0) x (v2 - v0)`` into free space, none degenerate.

    Raises
    ------
    ValueError
        If ``facets`` is not a finite (F, 3, 3) array of triangles with non-zero area.
    """

    #: A fixed set of triangles bounds no room (see the class docstring).
    enclosure_facets = 0

    def __init__(self, facets: Any) -> None:
        tri = np.array(facets, dtype=np.float64)  # a copy: the source does not change under the caller's edits
        if tri.ndim != 3 or tri.shape[1:] != (3, 3):
            raise ValueError(f"FixedFacets: facets must have shape (F, 3, 3), got {tri.shape}")
        if not np.all(np.isfinite(tri)):
            raise ValueError("FixedFacets: facets must be finite")
        area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        if np.any(area2 <= 1e-14):
            raise ValueError(f"FixedFacets: facets {np.flatnonzero(area2 <= 1e-14)[:5].tolist()} have zero area")
        tri.setflags(write=False)
        self.triangles = tri
        self.normals = facet_normals(tri) if len(tri) else np.zeros((0, 3))
        folded = _folded_edge(tri, self.normals)
        if folded is not None:
            warn_user(
                f"FixedFacets: triangles {folded[0]} and {folded[1]} meet at an edge at an angle (the faces of a "
                "solid); each is grown along its own normal, which opens a gap at that edge that a path can pass "
                "through: give a box as a RoomConfig (grown exactly) or as the env's own obstacle"
            )

    def facets(self, inflate: float) -> np.ndarray:
        """The triangles moved by ``inflate`` (m) along their normals (the stored ones if ``inflate == 0``)."""
        if inflate == 0.0:
            return self.triangles
        return self.triangles + float(inflate) * self.normals[:, None, :]

    def __len__(self) -> int:
        return int(self.triangles.shape[0])

    def __repr__(self) -> str:
        return f"FixedFacets({len(self)} facets)"


def check_source(obstacles: Any) -> ObstacleSource:
    """Return ``obstacles`` if it is a source, else raise TypeError naming the parameter ``obstacles``."""
    if not callable(getattr(obstacles, "facets", None)):
        raise TypeError(
            f"obstacles must be an obstacle source with a facets(inflate) method "
            f"(aca_gym.shields.obstacles: EnvFacets, FixedFacets, or a RoomConfig), "
            f"got {type(obstacles).__name__}"
        )
    return obstacles


def read_source(obstacles: ObstacleSource, inflate: float, count: int | None = None) -> np.ndarray:
    """``obstacles.facets(inflate)`` as float64 (F, 3, 3), checked.

    Parameters
    ----------
    obstacles : ObstacleSource
        The source.
    inflate : float
        Growth (m), >= 0.
    count : int, optional
        The number of facets another call of the same reset returned: this one must match it.

    Raises
    ------
    ValueError
        Naming ``obstacles``, if the result is not a finite (F, 3, 3) array (of ``count`` facets).
    """
    facets = np.asarray(obstacles.facets(inflate), dtype=np.float64)
    if facets.ndim != 3 or facets.shape[1:] != (3, 3):
        raise ValueError(
            f"obstacles.facets({inflate:g}) must return shape (F, 3, 3), got {facets.shape} from {obstacles!r}"
        )
    if count is not None and facets.shape[0] != count:
        raise ValueError(
            f"obstacles.facets({inflate:g}) returned {facets.shape[0]} facets, but {count} at another "
            f"inflation: a source must return the same facets, in the same order, at every inflation"
        )
    if not np.all(np.isfinite(facets)):
        raise ValueError(f"obstacles.facets({inflate:g}) returned non-finite coordinates from {obstacles!r}")
    return facets


def _folded_edge(triangles: np.ndarray, normals: np.ndarray) -> tuple[int, int] | None:
    """Two triangles (indices) that share an edge and are not coplanar, or None."""
    seen: dict[tuple, int] = {}
    keys = np.round(triangles, 9)
    for f in range(len(triangles)):
        for a, b in ((0, 1), (1, 2), (2, 0)):
            edge = tuple(sorted((tuple(keys[f, a]), tuple(keys[f, b]))))
            other = seen.setdefault(edge, f)
            if other != f and float(normals[f] @ normals[other]) < 1.0 - 1e-9:
                return other, f
    return None


def read_enclosure(obstacles: ObstacleSource, count: int) -> int:
    """How many leading facets of ``obstacles`` bound the room: its ``enclosure_facets`` (0 if it has none).

    Parameters
    ----------
    obstacles : ObstacleSource
        The source.
    count : int
        The number of facets it returned on this reset.

    Raises
    ------
    ValueError
        Naming ``obstacles.enclosure_facets``, if it is not an integer in [0, count].
    """
    return check_enclosure_count(getattr(obstacles, "enclosure_facets", 0), count, f"{obstacles!r}.enclosure_facets")
