"""First collision of a piecewise-straight path with inflated triangle facets (compiled, with culling).

The facets are the true obstacle geometry grown by the robot radius r (design.md 5.5), so the robot is a
point against them.  A facet's normal (right-hand winding) points into free space; a path *hits* a facet
when a segment crosses its plane from the front (or from on it) to behind it inside the triangle.

Culling: one pass compares the axis-aligned bounding box (AABB) of the whole path with every facet's AABB;
only the overlapping facets are then tested segment by segment (again AABB first, then the exact
plane-crossing and barycentric test).  Both passes are compiled loops, so 10,000 facets cost a few
microseconds.

A start already behind a facet's plane, less than ``inside_depth`` deep and over the triangle (the robot
inside the inflation layer but not yet touching: possible only through model error or the box corners'
conservative growth), is a hit at t = 0 when the path goes deeper than ``deeper_tolerance``; otherwise the
shield would be blind to that facet exactly when it matters.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["FacetSet", "first_hit", "NO_HIT"]

#: Return value of :func:`first_hit` when the path is free: (segment, fraction, facet).
NO_HIT = (-1, 0.0, -1)

_BARY_EPS = 1e-7  # barycentric slack: triangles are tested slightly larger (conservative)


class FacetSet:
    """Inflated facets with what the collision test precomputes: normals, plane offsets, AABBs, bases.

    Parameters
    ----------
    facets : array_like, shape (F, 3, 3)
        Triangles ``(v0, v1, v2)`` (m); normals ``(v1 - v0) x (v2 - v0)`` point into free space.
    """

    def __init__(self, facets: np.ndarray) -> None:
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
        self.gram = np.ascontiguousarray(np.stack([d00, d01, d11, 1.0 / (d00 * d11 - d01 * d01)], axis=1)) \
            if tri.shape[0] else np.zeros((0, 4))
        self.lo = np.ascontiguousarray(tri.min(axis=1)) if tri.shape[0] else np.zeros((0, 3))
        self.hi = np.ascontiguousarray(tri.max(axis=1)) if tri.shape[0] else np.zeros((0, 3))

    def __len__(self) -> int:
        return int(self.triangles.shape[0])

    def first_hit(self, path: np.ndarray, inside_depth: float = 0.0,
                  deeper_tolerance: float = 1e-3) -> tuple[int, float, int]:
        """See :func:`first_hit`."""
        return first_hit(path, self.v0, self.e1, self.e2, self.normals, self.offsets, self.gram,
                         self.lo, self.hi, inside_depth, deeper_tolerance)


@njit(cache=True)
def _over_triangle(q0: float, q1: float, q2: float, v0: np.ndarray, e1: np.ndarray, e2: np.ndarray,
                   gram: np.ndarray) -> bool:
    """Whether a point in (or projected onto) a facet's plane lies inside the triangle (with slack)."""
    w0, w1, w2 = q0 - v0[0], q1 - v0[1], q2 - v0[2]
    d20 = w0 * e1[0] + w1 * e1[1] + w2 * e1[2]
    d21 = w0 * e2[0] + w1 * e2[1] + w2 * e2[2]
    beta = (gram[2] * d20 - gram[1] * d21) * gram[3]
    gamma = (gram[0] * d21 - gram[1] * d20) * gram[3]
    return beta >= -_BARY_EPS and gamma >= -_BARY_EPS and beta + gamma <= 1.0 + _BARY_EPS


@njit(cache=True)
def first_hit(path: np.ndarray, v0: np.ndarray, e1: np.ndarray, e2: np.ndarray, normals: np.ndarray,
              offsets: np.ndarray, gram: np.ndarray, lo: np.ndarray, hi: np.ndarray,
              inside_depth: float, deeper_tolerance: float) -> tuple[int, float, int]:
    """The first facet the path ``path`` (N, 3) (m) hits: ``(segment k, fraction s in [0, 1], facet j)``.

    The hit point is ``path[k] + s (path[k + 1] - path[k])``; ``(-1, 0.0, -1)`` when nothing is hit.
    A start inside the inflation layer of a facet (see the module docstring) returns ``(0, 0.0, j)``
    for the shallowest such facet that the path goes deeper behind.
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
        if (lo[j, 0] <= pmax[0] and hi[j, 0] >= pmin[0] and lo[j, 1] <= pmax[1] and hi[j, 1] >= pmin[1]
                and lo[j, 2] <= pmax[2] and hi[j, 2] >= pmin[2]):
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
                if _over_triangle(path[0, 0] - h0 * nx, path[0, 1] - h0 * ny, path[0, 2] - h0 * nz,
                                  v0[j], e1[j], e2[j], gram[j]):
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
            if (lo[j, 0] > smax0 or hi[j, 0] < smin0 or lo[j, 1] > smax1 or hi[j, 1] < smin1
                    or lo[j, 2] > smax2 or hi[j, 2] < smin2):
                continue
            nx, ny, nz = normals[j, 0], normals[j, 1], normals[j, 2]
            ha = nx * ax + ny * ay + nz * az - offsets[j]
            hb = nx * bx + ny * by + nz * bz - offsets[j]
            if ha < 0.0 or hb >= 0.0:
                continue  # not crossing from the front (or from on the plane) to behind it
            s = ha / (ha - hb)
            if s >= best_s:
                continue
            if _over_triangle(ax + s * (bx - ax), ay + s * (by - ay), az + s * (bz - az),
                              v0[j], e1[j], e2[j], gram[j]):
                best_s = s
                best_j = j
        if best_j >= 0:
            return k, best_s, best_j
    return -1, 0.0, -1
