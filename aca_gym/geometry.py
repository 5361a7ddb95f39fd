"""Geometry shared by the env and the shield: boxes as triangle facets, inflation, exact distances.

Conventions: world frame with z up, SI units (m, rad).  A *box* is given by its
centre (m), half extents (m) and a yaw (rad, about +z).  A *facet* is a triangle ``(v0, v1, v2)`` whose
right-hand normal ``(v1 - v0) x (v2 - v0)`` points into free space: out of an obstacle, into the room.

Inflation by ``r`` grows every obstacle box by ``r`` on every side and shrinks the room by ``r`` on every
side, so that a sphere of radius ``r`` may be treated as a point against the facets.
A grown box is a conservative superset of the box's Minkowski sum with the sphere (it adds the corners).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "yaw_matrix",
    "box_facets",
    "room_facets",
    "facet_normals",
    "box_corners",
    "point_box_signed_distance",
    "point_room_signed_distance",
]


def yaw_matrix(yaw: float) -> np.ndarray:
    """Rotation matrix (3, 3) of a rotation by ``yaw`` (rad) about +z."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _unit_box_faces(half_extents: np.ndarray, outward: bool) -> np.ndarray:
    """Facets (12, 3, 3) of an axis-aligned box centred at the origin.

    For axis ``a`` and sign ``s``, the other axes ``b, c`` are cyclic, so ``e_b x e_c = e_a`` and the
    quad ``(-,-), (+,-), (+,+), (-,+)`` in ``(b, c)`` turns counter-clockwise about ``e_a``.
    """
    tris = []
    h = half_extents
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3
        for s in (1.0, -1.0):
            quad = []
            for u, v in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                q = np.zeros(3)
                q[a], q[b], q[c] = s * h[a], u * h[b], v * h[c]
                quad.append(q)
            # Normal of the quad's winding is +e_a; we want s * e_a (outward) or -s * e_a (inward).
            if (s > 0) != outward:
                quad = quad[::-1]
            tris.append((quad[0], quad[1], quad[2]))
            tris.append((quad[0], quad[2], quad[3]))
    return np.asarray(tris, dtype=np.float64)


def box_facets(center: np.ndarray, half_extents: np.ndarray, yaw: float = 0.0, inflate: float = 0.0) -> np.ndarray:
    """Triangle facets of a solid box, normals pointing out of it.

    Parameters
    ----------
    center : array_like, shape (3,)
        Box centre (m).
    half_extents : array_like, shape (3,)
        Half side lengths (m), each > 0.
    yaw : float
        Rotation about +z (rad).
    inflate : float
        Distance (m) by which every side is pushed outward (>= 0).

    Returns
    -------
    numpy.ndarray, shape (12, 3, 3)
        ``facets[k, j]`` is vertex ``j`` of triangle ``k`` (m).
    """
    half = np.asarray(half_extents, dtype=np.float64) + inflate
    local = _unit_box_faces(half, outward=True)
    return local @ yaw_matrix(yaw).T + np.asarray(center, dtype=np.float64)


def room_facets(size: np.ndarray, inflate: float = 0.0) -> np.ndarray:
    """Facets of the room's walls, floor and ceiling, normals pointing into the room.

    Parameters
    ----------
    size : array_like, shape (3,)
        Room extent ``(Lx, Ly, Lz)`` (m); the room spans ``[0, L]`` on each axis.
    inflate : float
        Distance (m) by which each wall moves into the room (>= 0, < min(L) / 2).

    Returns
    -------
    numpy.ndarray, shape (12, 3, 3)
    """
    size = np.asarray(size, dtype=np.float64)
    if inflate < 0 or np.any(2.0 * inflate >= size):
        raise ValueError(
            f"inflate = {inflate} m must lie in [0, {size.min() / 2:g}) for a room of size {size.tolist()}"
        )
    half = size / 2.0 - inflate
    return _unit_box_faces(half, outward=False) + size / 2.0


def facet_normals(facets: np.ndarray) -> np.ndarray:
    """Unit normals (F, 3) of facets (F, 3, 3) by right-hand winding."""
    n = np.cross(facets[:, 1] - facets[:, 0], facets[:, 2] - facets[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def box_corners(center: np.ndarray, half_extents: np.ndarray, yaw: float = 0.0) -> np.ndarray:
    """The 8 corners (8, 3) of a box (m)."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
    local = signs * np.asarray(half_extents, dtype=np.float64)
    return local @ yaw_matrix(yaw).T + np.asarray(center, dtype=np.float64)


def point_box_signed_distance(
    point: np.ndarray, centers: np.ndarray, half_extents: np.ndarray, yaws: np.ndarray
) -> np.ndarray:
    """Exact signed distance (m) from a point to each of N boxes: > 0 outside, < 0 inside.

    Parameters
    ----------
    point : array_like, shape (3,)
        Query point (m).
    centers, half_extents : numpy.ndarray, shape (N, 3)
        Box centres and half extents (m).
    yaws : numpy.ndarray, shape (N,)
        Box yaws (rad).

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    d = np.asarray(point, dtype=np.float64) - centers
    c, s = np.cos(yaws), np.sin(yaws)
    # Rotate into each box's frame (inverse yaw).
    local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)
    q = np.abs(local) - half_extents
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return outside + inside


def point_room_signed_distance(point: np.ndarray, size: np.ndarray) -> float:
    """Signed distance (m) from a point to the room's boundary: > 0 inside the room, < 0 outside."""
    p = np.asarray(point, dtype=np.float64)
    inside = float(np.min(np.minimum(p, np.asarray(size, dtype=np.float64) - p)))
    if inside >= 0.0:
        return inside
    # Outside: Euclidean distance to the room box, negated.
    q = np.maximum(np.maximum(-p, p - size), 0.0)
    return -float(np.linalg.norm(q))
