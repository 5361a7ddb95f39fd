"""First collision of a piecewise-straight path with inflated triangle facets (compiled, with culling).

The facets are the true obstacle geometry grown by the robot radius r, so the robot is a
point against them.  A facet's normal (right-hand winding) points into free space; a path *hits* a facet
when a segment crosses its plane from the front (or from on it) to behind it inside the triangle.

Culling: one pass compares the axis-aligned bounding box (AABB) of the whole path with every facet's AABB;
only the overlapping facets are then tested segment by segment (again AABB first, then the exact
plane-crossing and barycentric test).  Both passes are compiled loops, so 10,000 facets cost a few
microseconds.

Facets of a convex enclosure (the room) are tested as their planes: its free space is the intersection of
their halfspaces, so a path that crosses one of those planes leaves it even beyond the triangle's edges
(e.g. when it already lies a hair behind the ceiling's plane and crosses a wall's plane near their edge).
Which facets bound the room is declared by the obstacle source (``enclosure_facets``: the first N facets),
never inferred from the geometry: an obstacle whose grown corner lands on the grown room's corner must not
change how the room is treated.  The declared facets are checked to be a convex enclosure.

A start already behind a facet's plane, less than ``inside_depth`` deep and over the triangle (or anywhere,
for a facet of a convex enclosure; the robot
inside the inflation layer but not yet touching: possible only through model error or the box corners'
conservative growth), is a hit at t = 0 when the path goes deeper than ``deeper_tolerance``; otherwise the
shield would be blind to that facet exactly when it matters.

Normals.  The inflated facets are a box-shaped superset of the true obstacle grown by a sphere (its
Minkowski sum, which has rounded edges and corners).  Given the true (uninflated) facets too, the normal
at a hit point ``p`` can be the Minkowski sum's: the unit vector from the nearest point ``q`` of the true
surface of the same obstacle (the connected component of the hit facet) to ``p``.  On a face it equals the
facet normal; near an edge or corner it leans around it, which lets the filter slide around edges
(evasive moves, flying over low obstacles) instead of braking in front of them.  The halfspace
``n^T x >= n^T p`` is still safe against that obstacle: for a convex obstacle the plane through ``q``
normal to ``p - q`` supports it, and ``p`` lies at least ``r`` beyond that plane.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "DEEPER_TOLERANCE",
    "FacetSet",
    "first_hit",
    "closest_point_on_triangle",
    "surface_normal",
    "connected_components",
    "enclosure_flags",
    "check_enclosure_count",
    "obstacle_labels",
    "path_clearance",
    "NO_HIT",
]

#: m: a start inside the inflation layer is a hit once the path goes this much deeper (the shield's detection
#: rule, shared by the iteration, the fallback and the baselines, so "time to collision" means the same for all).
DEEPER_TOLERANCE = 1e-3

#: Return value of :func:`first_hit` when the path is free: (segment, fraction, facet).
NO_HIT = (-1, 0.0, -1)

_BARY_EPS = 1e-7  # barycentric slack: triangles are tested slightly larger (conservative)
_TIE = 1e-9  # m: facets this much nearer or farther than the nearest one share its closest point (an edge)


class FacetSet:
    """Inflated facets with what the collision test precomputes: normals, plane offsets, AABBs, bases.

    Parameters
    ----------
    facets : array_like, shape (F, 3, 3)
        Triangles ``(v0, v1, v2)`` (m); normals ``(v1 - v0) x (v2 - v0)`` point into free space.
    surface : array_like, shape (F, 3, 3), optional
        The same facets ungrown (the true surface, m), for the Minkowski normals and the clearance.
    enclosure_facets : int, optional
        How many leading facets bound the room, a convex enclosure of free space (12 for the env's box room);
        0 (default): none, every facet bounds a solid.

    Raises
    ------
    ValueError
        If the facets are not a finite (F, 3, 3) array of triangles with area, or the first
        ``enclosure_facets`` facets do not bound a convex region they face into.
    """

    def __init__(self, facets: np.ndarray, surface: np.ndarray | None = None, enclosure_facets: int = 0) -> None:
        tri = np.ascontiguousarray(facets, dtype=np.float64)
        if tri.ndim != 3 or tri.shape[1:] != (3, 3):
            raise ValueError(f"facets must have shape (F, 3, 3), got {tri.shape}")
        if not np.all(np.isfinite(tri)):
            raise ValueError("facets must be finite")
        self.triangles = tri
        self.v0 = np.ascontiguousarray(tri[:, 0])
        self.e1 = np.ascontiguousarray(tri[:, 1] - tri[:, 0])
        self.e2 = np.ascontiguousarray(tri[:, 2] - tri[:, 0])
        cross = np.cross(self.e1, self.e2)
        area2 = np.linalg.norm(cross, axis=1)
        if tri.shape[0] and np.any(area2 <= 1e-14):
            raise ValueError(f"facets {np.flatnonzero(area2 <= 1e-14)[:5].tolist()} are degenerate (zero area)")
        self.normals = np.ascontiguousarray(cross / area2[:, None]) if tri.shape[0] else np.zeros((0, 3))
        self.offsets = np.einsum("ij,ij->i", self.normals, self.v0)
        d00 = np.einsum("ij,ij->i", self.e1, self.e1)
        d01 = np.einsum("ij,ij->i", self.e1, self.e2)
        d11 = np.einsum("ij,ij->i", self.e2, self.e2)
        # (d00, d01, d11, 1/det) for the barycentric test.
        self.gram = (
            np.ascontiguousarray(np.stack([d00, d01, d11, 1.0 / (d00 * d11 - d01 * d01)], axis=1))
            if tri.shape[0]
            else np.zeros((0, 4))
        )
        self.lo = np.ascontiguousarray(tri.min(axis=1)) if tri.shape[0] else np.zeros((0, 3))
        self.hi = np.ascontiguousarray(tri.max(axis=1)) if tri.shape[0] else np.zeros((0, 3))
        self.enclosure_facets = int(enclosure_facets)
        self.enclosure = enclosure_flags(tri, self.normals, self.offsets, self.enclosure_facets)
        self.surface: np.ndarray | None = None
        if surface is not None:
            self._set_surface(surface)

    def _set_surface(self, surface: np.ndarray) -> None:
        """The true facets (same order as the inflated ones), split into obstacles (:func:`obstacle_labels`)."""
        true = np.ascontiguousarray(surface, dtype=np.float64)
        if true.shape != self.triangles.shape:
            raise ValueError(
                f"surface facets {true.shape} must match the inflated facets {self.triangles.shape} "
                "one to one (obstacle_facets(0) and obstacle_facets(r) in the same order)"
            )
        n = np.cross(true[:, 1] - true[:, 0], true[:, 2] - true[:, 0])
        if len(true) and np.any(np.einsum("ij,ij->i", n, self.normals) <= 0):
            raise ValueError("surface facets must face the same way as the inflated facets")
        self.surface = true
        self.s_v0 = np.ascontiguousarray(true[:, 0])
        self.s_e1 = np.ascontiguousarray(true[:, 1] - true[:, 0])
        self.s_e2 = np.ascontiguousarray(true[:, 2] - true[:, 0])
        self.s_lo = np.ascontiguousarray(true.min(axis=1))
        self.s_hi = np.ascontiguousarray(true.max(axis=1))
        labels = obstacle_labels(true, self.enclosure_facets)
        self.order = np.ascontiguousarray(np.argsort(labels, kind="stable"))
        counts = np.bincount(labels, minlength=int(labels.max()) + 1 if len(labels) else 0)
        self.component_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self.component = labels
        # Bounding box of each obstacle (component): a point inside a solid lies inside its box.
        starts = self.component_start[:-1]
        self.component_lo = np.ascontiguousarray(
            np.minimum.reduceat(self.s_lo[self.order], starts, axis=0) if len(true) else np.zeros((0, 3))
        )
        self.component_hi = np.ascontiguousarray(
            np.maximum.reduceat(self.s_hi[self.order], starts, axis=0) if len(true) else np.zeros((0, 3))
        )

    def clearance(self, path: np.ndarray, reach: float = 1.0) -> float:
        """Least signed distance (m) of ``path`` (N, 3) from the true surface (``reach`` if none is nearer);
        ``-inf`` unknown without the true surface.  See :func:`path_clearance`."""
        if self.surface is None:
            return -np.inf
        return path_clearance(
            path,
            self.s_v0,
            self.s_e1,
            self.s_e2,
            self.s_lo,
            self.s_hi,
            self.normals,
            self.enclosure,
            self.order,
            self.component_start,
            self.component_lo,
            self.component_hi,
            reach,
        )

    def normal_at(self, point: np.ndarray, j: int) -> np.ndarray:
        """Unit normal (3,) for a hit of facet ``j`` at ``point`` (m): the Minkowski sum's if the true
        surface is known and ``j`` bounds a solid (see the module docstring), else the facet's."""
        if self.surface is None or self.enclosure[j]:
            return self.normals[j]  # an enclosure's free space has sharp (concave) corners: facet normals
        return surface_normal(
            point, j, self.s_v0, self.s_e1, self.s_e2, self.order, self.component_start, self.component, self.normals
        )

    def __len__(self) -> int:
        return int(self.triangles.shape[0])

    def first_hit(
        self, path: np.ndarray, inside_depth: float = 0.0, deeper_tolerance: float = 1e-3
    ) -> tuple[int, float, int]:
        """See :func:`first_hit`."""
        return first_hit(
            path,
            self.v0,
            self.e1,
            self.e2,
            self.normals,
            self.offsets,
            self.gram,
            self.lo,
            self.hi,
            self.enclosure,
            inside_depth,
            deeper_tolerance,
        )


@njit(cache=True)
def _over_triangle(
    q0: float, q1: float, q2: float, v0: np.ndarray, e1: np.ndarray, e2: np.ndarray, gram: np.ndarray
) -> bool:
    """Whether a point in (or projected onto) a facet's plane lies inside the triangle (with slack)."""
    w0, w1, w2 = q0 - v0[0], q1 - v0[1], q2 - v0[2]
    d20 = w0 * e1[0] + w1 * e1[1] + w2 * e1[2]
    d21 = w0 * e2[0] + w1 * e2[1] + w2 * e2[2]
    beta = (gram[2] * d20 - gram[1] * d21) * gram[3]
    gamma = (gram[0] * d21 - gram[1] * d20) * gram[3]
    return beta >= -_BARY_EPS and gamma >= -_BARY_EPS and beta + gamma <= 1.0 + _BARY_EPS


@njit(cache=True)
def first_hit(
    path: np.ndarray,
    v0: np.ndarray,
    e1: np.ndarray,
    e2: np.ndarray,
    normals: np.ndarray,
    offsets: np.ndarray,
    gram: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    enclosure: np.ndarray,
    inside_depth: float,
    deeper_tolerance: float,
) -> tuple[int, float, int]:
    """The first facet the path ``path`` (N, 3) (m) hits: ``(segment k, fraction s in [0, 1], facet j)``.

    The hit point is ``path[k] + s (path[k + 1] - path[k])``; ``(-1, 0.0, -1)`` when nothing is hit.
    A start inside the inflation layer of a facet (see the module docstring) returns ``(0, 0.0, j)``
    for the shallowest such facet that the path goes deeper behind (any start inside the layer with
    ``deeper_tolerance = -inf``).
    """
    n_pts = path.shape[0]
    n_fac = normals.shape[0]
    pmin = np.empty(3)
    pmax = np.empty(3)
    for i in range(3):
        pmin[i] = path[0, i]
        pmax[i] = path[0, i]
    for k in range(1, n_pts):
        for i in range(3):
            if path[k, i] < pmin[i]:
                pmin[i] = path[k, i]
            if path[k, i] > pmax[i]:
                pmax[i] = path[k, i]
    for i in range(3):  # a facet up to inside_depth away may hold the start in its inflation layer
        pmin[i] -= inside_depth
        pmax[i] += inside_depth
    cand = np.empty(n_fac, dtype=np.int64)
    n_cand = 0
    for j in range(n_fac):
        if enclosure[j] or (
            lo[j, 0] <= pmax[0]
            and hi[j, 0] >= pmin[0]
            and lo[j, 1] <= pmax[1]
            and hi[j, 1] >= pmin[1]
            and lo[j, 2] <= pmax[2]
            and hi[j, 2] >= pmin[2]
        ):
            cand[n_cand] = j
            n_cand += 1
    if n_cand == 0:
        return -1, 0.0, -1

    # Start inside a facet's inflation layer and going deeper: a hit at t = 0.
    best_j = -1
    best_depth = np.inf
    if inside_depth > 0.0:
        for c in range(n_cand):
            j = cand[c]
            nx, ny, nz = normals[j, 0], normals[j, 1], normals[j, 2]
            h0 = nx * path[0, 0] + ny * path[0, 1] + nz * path[0, 2] - offsets[j]
            if h0 < 0.0 and -h0 <= inside_depth and -h0 < best_depth:
                # Behind an enclosure's plane is in its layer wherever it is (the free space is the
                # intersection of those halfspaces: room corners); behind a solid's plane only over the face.
                if enclosure[j] or _over_triangle(
                    path[0, 0] - h0 * nx, path[0, 1] - h0 * ny, path[0, 2] - h0 * nz, v0[j], e1[j], e2[j], gram[j]
                ):
                    deeper = False
                    for k in range(1, n_pts):
                        hk = nx * path[k, 0] + ny * path[k, 1] + nz * path[k, 2] - offsets[j]
                        if hk < h0 - deeper_tolerance:
                            deeper = True
                            break
                    if deeper:
                        best_depth = -h0
                        best_j = j
    if best_j >= 0:
        return 0, 0.0, best_j

    for k in range(n_pts - 1):
        ax, ay, az = path[k, 0], path[k, 1], path[k, 2]
        bx, by, bz = path[k + 1, 0], path[k + 1, 1], path[k + 1, 2]
        smin0, smax0 = min(ax, bx), max(ax, bx)
        smin1, smax1 = min(ay, by), max(ay, by)
        smin2, smax2 = min(az, bz), max(az, bz)
        best_s = 2.0
        best_j = -1
        for c in range(n_cand):
            j = cand[c]
            if not enclosure[j] and (
                lo[j, 0] > smax0
                or hi[j, 0] < smin0
                or lo[j, 1] > smax1
                or hi[j, 1] < smin1
                or lo[j, 2] > smax2
                or hi[j, 2] < smin2
            ):
                continue  # bounding boxes apart (an enclosure's planes are unbounded: never culled)
            nx, ny, nz = normals[j, 0], normals[j, 1], normals[j, 2]
            ha = nx * ax + ny * ay + nz * az - offsets[j]
            hb = nx * bx + ny * by + nz * bz - offsets[j]
            if ha < 0.0 or hb >= 0.0:
                continue  # not crossing from the front (or from on the plane) to behind it
            s = ha / (ha - hb)
            if s >= best_s:
                continue
            if enclosure[j] or _over_triangle(
                ax + s * (bx - ax), ay + s * (by - ay), az + s * (bz - az), v0[j], e1[j], e2[j], gram[j]
            ):
                best_s = s
                best_j = j
        if best_j >= 0:
            return k, best_s, best_j
    return -1, 0.0, -1


def enclosure_flags(facets: np.ndarray, normals: np.ndarray, offsets: np.ndarray, count: int) -> np.ndarray:
    """Per facet (F,): whether it bounds the room, i.e. is one of the first ``count`` facets, which the obstacle
    source declares to be a convex enclosure of free space (the box room).  The free space of a convex enclosure
    is the intersection of its facets' halfspaces, so crossing any of their planes leaves it, wherever it happens.

    Raises
    ------
    ValueError
        If ``count`` is not an integer in [0, F], or the declared facets are not a convex enclosure: their
        vertex centroid must lie in front of every one of them, and every vertex on or in front of every plane.
    """
    n = facets.shape[0]
    check_enclosure_count(count, n)
    flags = np.zeros(n, dtype=np.bool_)
    if count == 0:
        return flags
    vertices = facets[:count].reshape(-1, 3)
    centroid = vertices.mean(axis=0)
    planes, offs = normals[:count], offsets[:count]
    if not (np.all(planes @ centroid > offs) and np.all(vertices @ planes.T >= offs - 1e-9)):
        raise ValueError(
            f"enclosure_facets = {count}: the first {count} facets must bound a convex region of free space "
            "(their normals facing into it, every vertex on or in front of every one of their planes)"
        )
    flags[:count] = True
    return flags


def check_enclosure_count(count: object, n_facets: int, name: str = "enclosure_facets") -> int:
    """``count`` as an int if it is an integer in [0, ``n_facets``], else a ValueError naming ``name``."""
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 0 <= count <= n_facets:
        raise ValueError(f"{name} = {count!r} must be an integer in [0, {n_facets}] (the number of facets)")
    return int(count)


def obstacle_labels(facets: np.ndarray, enclosure_facets: int = 0) -> np.ndarray:
    """Label (F,) of the obstacle each true facet bounds: 0 for the room's (the first ``enclosure_facets``,
    if any), then one label per connected component of the other facets (boxes that share vertices are one
    solid), numbered in order of their first facet.  The room never joins a solid, whatever they share."""
    count = int(enclosure_facets)
    solids = connected_components(facets[count:])
    if count == 0:
        return solids
    return np.concatenate([np.zeros(count, dtype=np.int64), solids + 1])


def connected_components(facets: np.ndarray) -> np.ndarray:
    """Label (F,) of the connected component (facets sharing vertices) of each facet: one per obstacle."""
    n = facets.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    keys = np.round(facets.reshape(-1, 3), 9)
    _, vertex = np.unique(keys, axis=0, return_inverse=True)
    return _components(vertex.reshape(n, 3).astype(np.int64), int(vertex.max()) + 1)


@njit(cache=True)
def _components(vertex: np.ndarray, n_vertices: int) -> np.ndarray:
    parent = np.arange(n_vertices)

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for f in range(vertex.shape[0]):
        r0 = find(vertex[f, 0])
        for k in range(1, 3):
            rk = find(vertex[f, k])
            if rk != r0:
                parent[rk] = r0
    roots = np.empty(vertex.shape[0], dtype=np.int64)
    for f in range(vertex.shape[0]):
        roots[f] = find(vertex[f, 0])
    label = np.full(n_vertices, -1, dtype=np.int64)
    out = np.empty(vertex.shape[0], dtype=np.int64)
    count = 0
    for f in range(vertex.shape[0]):
        if label[roots[f]] < 0:
            label[roots[f]] = count
            count += 1
        out[f] = label[roots[f]]
    return out


@njit(cache=True, inline="always")
def _closest_point(p0: float, p1: float, p2: float, a: np.ndarray, ab: np.ndarray, ac: np.ndarray):
    """:func:`closest_point_on_triangle` on scalars (no temporaries): the nearest point as a 3-tuple."""
    ap0, ap1, ap2 = p0 - a[0], p1 - a[1], p2 - a[2]
    d1 = ab[0] * ap0 + ab[1] * ap1 + ab[2] * ap2
    d2 = ac[0] * ap0 + ac[1] * ap1 + ac[2] * ap2
    if d1 <= 0.0 and d2 <= 0.0:
        return a[0], a[1], a[2]
    bp0, bp1, bp2 = ap0 - ab[0], ap1 - ab[1], ap2 - ab[2]
    d3 = ab[0] * bp0 + ab[1] * bp1 + ab[2] * bp2
    d4 = ac[0] * bp0 + ac[1] * bp1 + ac[2] * bp2
    if d3 >= 0.0 and d4 <= d3:
        return a[0] + ab[0], a[1] + ab[1], a[2] + ab[2]
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return a[0] + v * ab[0], a[1] + v * ab[1], a[2] + v * ab[2]
    cp0, cp1, cp2 = ap0 - ac[0], ap1 - ac[1], ap2 - ac[2]
    d5 = ab[0] * cp0 + ab[1] * cp1 + ab[2] * cp2
    d6 = ac[0] * cp0 + ac[1] * cp1 + ac[2] * cp2
    if d6 >= 0.0 and d5 <= d6:
        return a[0] + ac[0], a[1] + ac[1], a[2] + ac[2]
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return a[0] + w * ac[0], a[1] + w * ac[1], a[2] + w * ac[2]
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return (
            (a[0] + ab[0]) + w * (ac[0] - ab[0]),
            (a[1] + ab[1]) + w * (ac[1] - ab[1]),
            (a[2] + ab[2]) + w * (ac[2] - ab[2]),
        )
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return (a[0] + ab[0] * v) + ac[0] * w, (a[1] + ab[1] * v) + ac[1] * w, (a[2] + ab[2] * v) + ac[2] * w


@njit(cache=True)
def closest_point_on_triangle(p: np.ndarray, a: np.ndarray, ab: np.ndarray, ac: np.ndarray) -> np.ndarray:
    """The point (3,) of triangle ``(a, a + ab, a + ac)`` nearest to ``p`` (Ericson, Real-Time Collision
    Detection, 5.1.5: Voronoi regions of vertices, edges and face)."""
    q = _closest_point(p[0], p[1], p[2], a, ab, ac)
    return np.array([q[0], q[1], q[2]])


@njit(cache=True)
def surface_normal(
    p: np.ndarray,
    j: int,
    s_v0: np.ndarray,
    s_e1: np.ndarray,
    s_e2: np.ndarray,
    order: np.ndarray,
    component_start: np.ndarray,
    component: np.ndarray,
    normals: np.ndarray,
) -> np.ndarray:
    """Unit vector from the nearest point of facet ``j``'s component of the true surface to ``p``.

    Falls back to the facet normal when ``p`` is (numerically) on the true surface or the direction points
    against the facet normal (``p`` behind the true surface).
    """
    c = component[j]
    best = np.inf
    q_best = np.empty(3)
    for idx in range(component_start[c], component_start[c + 1]):
        f = order[idx]
        q = _closest_point(p[0], p[1], p[2], s_v0[f], s_e1[f], s_e2[f])
        d = (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2
        if d < best:
            best = d
            q_best[0], q_best[1], q_best[2] = q
    n = normals[j].copy()
    if best < 1e-12:
        return n
    dist = np.sqrt(best)
    m = (p - q_best) / dist
    if m[0] * n[0] + m[1] * n[1] + m[2] * n[2] <= 0.0:
        return n
    return m


@njit(cache=True)
def path_clearance(
    path: np.ndarray,
    s_v0: np.ndarray,
    s_e1: np.ndarray,
    s_e2: np.ndarray,
    s_lo: np.ndarray,
    s_hi: np.ndarray,
    normals: np.ndarray,
    enclosure: np.ndarray,
    order: np.ndarray,
    component_start: np.ndarray,
    component_lo: np.ndarray,
    component_hi: np.ndarray,
    reach: float,
) -> float:
    """Least signed distance (m) from the points of ``path`` (N, 3) to the true surface, looking ``reach``
    (m) around the path (farther facets count as ``reach``; so does a point deeper than ``reach`` inside
    an obstacle, but a path can get there only by crossing its surface): negative behind a surface.

    Enclosure facets count as their planes (the room).  A solid obstacle (a connected component of the true
    facets: a box, or boxes that share vertices) counts by its nearest point, negative when the point lies
    behind the facet that point is on.  At an edge or a corner several facets are equally near and agree;
    where they disagree (the coincident faces of two stacked boxes, one facing up and one down) the
    component's winding number decides.  Each obstacle is signed on its own, so a point inside one box
    and in front of a face of an overlapping one still counts as inside.  (The sign must come from the
    nearest facet: a point in front of a box lies behind the plane of the box's far face, which is no
    evidence at all.)
    """
    pmin = np.empty(3)
    pmax = np.empty(3)
    for i in range(3):
        pmin[i] = path[0, i]
        pmax[i] = path[0, i]
    for k in range(1, path.shape[0]):
        for i in range(3):
            pmin[i] = min(pmin[i], path[k, i])
            pmax[i] = max(pmax[i], path[k, i])
    # One pass over the facets: the enclosure's (planes), and the solid facets whose bounding box lies within
    # reach of the path's, grouped by obstacle; the per-point loops below see only these.
    n_facets = s_v0.shape[0]
    planes = np.empty(n_facets, dtype=np.int64)
    n_planes = 0
    near = np.empty(n_facets, dtype=np.int64)
    n_comp = component_start.shape[0] - 1
    near_comp = np.empty(n_comp, dtype=np.int64)
    near_start = np.empty(n_comp + 1, dtype=np.int64)
    m = 0
    nc = 0
    for c in range(n_comp):
        first = m
        for idx in range(component_start[c], component_start[c + 1]):
            f = order[idx]
            if enclosure[f]:
                planes[n_planes] = f
                n_planes += 1
            elif not (
                s_lo[f, 0] > pmax[0] + reach
                or s_hi[f, 0] < pmin[0] - reach
                or s_lo[f, 1] > pmax[1] + reach
                or s_hi[f, 1] < pmin[1] - reach
                or s_lo[f, 2] > pmax[2] + reach
                or s_hi[f, 2] < pmin[2] - reach
            ):
                near[m] = f
                m += 1
        if m > first:
            near_comp[nc] = c
            near_start[nc] = first
            nc += 1
    near_start[nc] = m
    best = reach
    for k in range(path.shape[0]):
        for i in range(n_planes):
            f = planes[i]
            n = normals[f]
            d = n[0] * (path[k, 0] - s_v0[f, 0]) + n[1] * (path[k, 1] - s_v0[f, 1]) + n[2] * (path[k, 2] - s_v0[f, 2])
            if d < best:
                best = d
        for j in range(nc):
            # Exact pruning by bounding boxes: an obstacle can lower ``best`` only if it is nearer than
            # max(best, 0) (a point inside it lies inside its box), a facet only if it is as near as the
            # nearest so far.
            c = near_comp[j]
            if _box_distance(path[k], component_lo[c], component_hi[c]) > max(best, 0.0):
                continue
            nearest = np.inf
            n_behind = 0  # of the facets (tied) nearest to the point: how many it lies behind, of how many
            n_tied = 0
            for i in range(near_start[j], near_start[j + 1]):
                f = near[i]
                if _box_distance(path[k], s_lo[f], s_hi[f]) > nearest + _TIE:
                    continue
                q = _closest_point(path[k, 0], path[k, 1], path[k, 2], s_v0[f], s_e1[f], s_e2[f])
                dx, dy, dz = path[k, 0] - q[0], path[k, 1] - q[1], path[k, 2] - q[2]
                d = np.sqrt(dx * dx + dy * dy + dz * dz)
                behind = dx * normals[f, 0] + dy * normals[f, 1] + dz * normals[f, 2] < 0.0
                if d < nearest - _TIE:
                    nearest = d
                    n_behind = 1 if behind else 0
                    n_tied = 1
                elif d <= nearest + _TIE:
                    nearest = min(nearest, d)
                    n_behind += 1 if behind else 0
                    n_tied += 1
            if nearest <= reach:  # beyond reach the nearest facet may have been culled: the sign is unknown
                if n_behind == 0 or n_behind == n_tied:
                    inside = n_behind > 0
                else:  # the nearest facets disagree (coincident faces of boxes that touch): ask the topology
                    inside = (
                        _winding_number(path[k], component_start[c], component_start[c + 1], order, s_v0, s_e1, s_e2)
                        > 0.5
                    )
                signed = -nearest if inside else nearest
                if signed < best:
                    best = signed
    return best


@njit(cache=True, inline="always")
def _box_distance(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Distance (m) from ``p`` to the axis-aligned box ``[lo, hi]`` (0 inside)."""
    dx = max(lo[0] - p[0], 0.0, p[0] - hi[0])
    dy = max(lo[1] - p[1], 0.0, p[1] - hi[1])
    dz = max(lo[2] - p[2], 0.0, p[2] - hi[2])
    return np.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True)
def _winding_number(
    p: np.ndarray, start: int, stop: int, order: np.ndarray, s_v0: np.ndarray, s_e1: np.ndarray, s_e2: np.ndarray
) -> float:
    """How many times the facets ``order[start:stop]`` (closed surfaces, normals outward) wind around ``p``:
    the sum of their solid angles over 4 pi (Van Oosterom and Strackee), 1 inside a solid, 0 outside."""
    total = 0.0
    for idx in range(start, stop):
        f = order[idx]
        a = s_v0[f] - p
        b = a + s_e1[f]
        c = a + s_e2[f]
        la = np.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        lb = np.sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2])
        lc = np.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
        triple = (
            a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2]) + a[2] * (b[0] * c[1] - b[1] * c[0])
        )
        den = (
            la * lb * lc
            + (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) * lc
            + (a[0] * c[0] + a[1] * c[1] + a[2] * c[2]) * lb
            + (b[0] * c[0] + b[1] * c[1] + b[2] * c[2]) * la
        )
        total += 2.0 * np.arctan2(triple, den)
    return total / (4.0 * np.pi)
