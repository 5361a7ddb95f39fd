"""The shield's own map of the room, built from range readings: the paper's O under on-board sensing.

The paper (Section III) defines the obstacle set O as the obstacles *plus the regions occluded by them as
seen from the robot*.  With a sensor instead of the true geometry, O is everything not observed free:

    O = occupied  ∪  unknown        (the occlusion shadows, and everything not yet seen)

:class:`VoxelMap` is a fixed voxel grid (default 12 x 12 x 6 m at 0.05 m, centred on the start position: the
vehicle does not know the room, only a bounding volume ``extent`` the user gives) of log-odds occupancy.
Each sensor frame (contract 8: ``origin`` (3,) m, unit ``directions`` (N, 3), ``ranges`` (N,) m, ``max_range``
m) updates it along every ray:

* a return (``range < max_range``): the endpoint's voxel gets ``hit`` (occupied evidence); the voxels the ray
  crosses up to ``range - max(free_backoff, 3 noise_std)`` get ``miss`` (free evidence), ``noise_std`` being the
  range noise the reading declares (``info["sensor"]["noise_std"]``, 0 if absent);
* no return (``range >= max_range``): the voxels up to ``max_range - 3 noise_std`` get ``miss``;
* NaN (a dropout) or a range <= 0 (the origin inside an obstacle): no update;
* ``sticky_hits`` (default): a return makes its voxel occupied whatever its free evidence, and misses never
  lower an occupied voxel.  The room is static, and a surface that fills only part of a voxel (a 1 cm pole in
  a 5 cm voxel) is crossed by rays that pass beside it: with plain log-odds their misses freed a voxel two
  returns had marked, and a red team flew into such poles.

Per frame each voxel is updated at most once (a voxel already at ``clamp_low`` is skipped by a miss),
occupied evidence first (a voxel some ray ends in is not
cleared by another ray crossing it in the same frame, as OctoMap's ``insertPointCloud`` does).  Log-odds are
clamped to ``[clamp_low, clamp_high]``.  A voxel is *free* when its log-odds is < 0, so one miss makes a never
seen voxel free and one hit makes a free voxel occupied again; unknown voxels (log-odds exactly 0) and
occupied ones are O.  A sparse scanner carves thin tubes of free voxels with unknown voxels between
neighbouring rays: the observed free space is closed morphologically by ``fill`` (VoxelMap) before O is
taken, which fills such gaps between free voxels but no occupied voxel and no shadow wider than the cube.
On reset, a ball of radius ``start_bubble`` around the start position is set to one
miss's worth of free evidence (known free, PX4's collision prevention treats missing data as an obstacle in
the same spirit: without it the vehicle would start inside the inflated unknown).

:class:`MapGeometry` gives the filter what it asks of a :class:`~aca_gym.shields.collision.FacetSet`:

* ``first_hit(path, inflate, deeper_tolerance) -> (k, s, j)``: the first point of the path whose distance
  from O is below ``inflate`` (r + margin);
* ``normals[j]``, ``offsets[j]``, ``enclosure[j]``, ``normal_at(p, j)``: the hit's halfspace, the distance
  field's gradient (which points away from the nearest point of O, like the Minkowski normal of the facet
  geometry) and ``n^T p_col`` plus the depth of a start inside the layer;
* ``clearance(path)``: the least distance of the path from O (for the fallback's ranking).

How O is kept, per frame (only when some voxel flipped): bitsets of uint64 columns (bit k of column (i, j) =
voxel (i, j, k)) of the observed free and occupied voxels are kept in step by the ray updates; over the
columns of the box of every voxel ever free (grown by the closing, ``max_distance`` and a layer) the known
free set (observed free, plus the closing's fill unless observed occupied, never the grid's outer layer) and
the *far* set (known free voxels whose whole cube of half-size ``max_distance`` is known free) are
recomputed by separable cube dilations (each axis by doubling: ceil(log2) word-wide passes).

The distance from O of a voxel centre is the Euclidean distance to the nearest non-free voxel centre,
clamped at ``max_distance``: 0 for a non-free voxel, ``max_distance`` for a far one, and otherwise searched
over the columns within reach (nearest column first; in each column the nearest non-free bit by bit
arithmetic), on demand, cached until the map next changes.  These values are exactly those of the clamped
Euclidean distance transform of the known free set (a test compares them with scipy's).  Between voxel
centres the distance is interpolated trilinearly; half a voxel is subtracted, so the distance is exact to
the faces of a wall of voxels aligned with the grid.  The voxelisation itself moves a surface toward free
space by up to one voxel (a surface anywhere inside a voxel makes the whole voxel occupied).

The hit records live in a ring of :data:`HIT_SLOTS` entries: ``j`` stays valid for that many later hits.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

__all__ = [
    "VoxelMap",
    "MapGeometry",
    "SensedMap",
    "check_reading",
    "reading_noise",
    "NOISE_SIGMAS",
    "HIT_SLOTS",
    "FREE",
    "UNKNOWN",
    "OCCUPIED",
    "map_first_hit",
    "map_clearance",
    "empty_grid",
]

#: Hit records kept by a :class:`MapGeometry`: a hit's index ``j`` is valid for this many later hits.
HIT_SLOTS = 64
#: Labels of :meth:`VoxelMap.labels`.
FREE, UNKNOWN, OCCUPIED = 0, 1, 2

#: Standard deviations of a sensor's range noise before a return that are never marked free.
NOISE_SIGMAS = 3.0
_BISECTIONS = 20  # bisection steps that place a crossing between two path samples (to ~1e-6 of their spacing)


# ---------------------------------------------------------------------------------------------- updates
_ONE = np.uint64(1)


# ---------------------------------------------------------------------------------------------- bits
@njit(cache=True)
def _set_bit(bits: np.ndarray, i: int, j: int, k: int, on: bool) -> None:
    """Set (``on``) or clear bit ``k`` of column (i, j) of a (nx, ny, W) uint64 bitset."""
    mask = _ONE << np.uint64(k & 63)
    if on:
        bits[i, j, k >> 6] |= mask
    else:
        bits[i, j, k >> 6] &= ~mask


@intrinsic
def _cttz(typingctx, x):
    """Trailing zero bits of a uint64, as int64 (64 for 0): one instruction."""
    if x != types.uint64:
        return None

    def codegen(context, builder, signature, args):
        return builder.cttz(args[0], ir.Constant(ir.IntType(1), 0))

    return types.int64(types.uint64), codegen


@intrinsic
def _ctlz(typingctx, x):
    """Leading zero bits of a uint64, as int64 (64 for 0): one instruction."""
    if x != types.uint64:
        return None

    def codegen(context, builder, signature, args):
        return builder.ctlz(args[0], ir.Constant(ir.IntType(1), 0))

    return types.int64(types.uint64), codegen


@njit(cache=True)
def _nearest_in_column(closed: np.ndarray, i: int, j: int, k: int) -> int:
    """Voxels from ``k`` to the nearest non-free voxel of column (i, j) within the next words (0: k itself).

    Bits of the last word beyond the grid count as non-free (outside the grid is O); 1_000 if none is found.
    """
    n_words = closed.shape[2]
    w = k >> 6
    b = k & 63
    up = 1_000
    m = (~closed[i, j, w]) >> np.uint64(b)
    if m != 0:
        up = _cttz(m)
    elif w + 1 < n_words:
        m = ~closed[i, j, w + 1]
        if m != 0:
            up = 64 - b + _cttz(m)
    down = 1_000
    m = (~closed[i, j, w]) << np.uint64(63 - b)
    if m != 0:
        down = _ctlz(m)
    elif w > 0:
        m = ~closed[i, j, w - 1]
        if m != 0:
            down = b + 1 + _ctlz(m)
    return min(up, down)


# ---------------------------------------------------------------------------------------------- updates
@njit(cache=True)
def _update(logodds, seen, saturated, value, lo_clamp, hi_clamp, i, j, k, free_bits, occ_bits, changed, sticky):
    """Add ``value`` to voxel (i, j, k) once per frame (``seen``), keeping the bitsets in step.

    ``saturated``: the voxels at ``lo_clamp``, which a miss leaves unchanged (skipped without reading the
    log-odds).  ``sticky``: a hit starts from no less than 0 (one return makes any voxel occupied) and a miss
    leaves an occupied voxel unchanged (a ray through a voxel beside a thin surface inside it is no evidence
    that the voxel is free).  ``changed`` (7,): the box (i0, j0, k0, i1, j1, k1) of every voxel ever free,
    grown here, and in [6] the number of free/non-free and occupied/non-occupied flips.
    """
    w = k >> 6
    bit = _ONE << np.uint64(k & 63)
    if (seen[i, j, w] & bit) != 0 or (value < 0.0 and (saturated[i, j, w] & bit) != 0):
        return
    if sticky and value < 0.0 and (occ_bits[i, j, w] & bit) != 0:
        return
    seen[i, j, w] |= bit
    old = logodds[i, j, k]
    new = min(max((max(old, 0.0) if sticky and value > 0.0 else old) + value, lo_clamp), hi_clamp)
    logodds[i, j, k] = new
    if new <= lo_clamp:
        saturated[i, j, w] |= bit
    else:
        saturated[i, j, w] &= ~bit
    if (old < 0.0) != (new < 0.0):
        changed[6] += 1
        _set_bit(free_bits, i, j, k, new < 0.0)
        if new < 0.0:
            changed[0] = min(changed[0], i)
            changed[1] = min(changed[1], j)
            changed[2] = min(changed[2], k)
            changed[3] = max(changed[3], i)
            changed[4] = max(changed[4], j)
            changed[5] = max(changed[5], k)
    if (old > 0.0) != (new > 0.0):
        changed[6] += 1
        _set_bit(occ_bits, i, j, k, new > 0.0)


@njit(cache=True)
def _integrate(
    logodds: np.ndarray,
    seen: np.ndarray,
    saturated: np.ndarray,
    corner: np.ndarray,
    res: float,
    origin: np.ndarray,
    directions: np.ndarray,
    ranges: np.ndarray,
    max_range: float,
    hit: float,
    miss: float,
    lo_clamp: float,
    hi_clamp: float,
    backoff: float,
    no_return_backoff: float,
    free_bits: np.ndarray,
    occ_bits: np.ndarray,
    changed: np.ndarray,
    sticky: bool,
) -> None:
    """One frame of log-odds updates (module docstring); ``logodds`` (nx, ny, nz) float32; ``seen`` (cleared
    here) and ``saturated`` bitsets, ``sticky`` (see :func:`_update`)."""
    seen[:] = 0
    nx, ny, nz = logodds.shape
    n = ranges.shape[0]
    # Pass 1: endpoints (occupied evidence wins over free evidence of the same frame).
    for r in range(n):
        rng = ranges[r]
        if not (rng > 0.0) or rng >= max_range:
            continue
        i = int(math.floor((origin[0] + rng * directions[r, 0] - corner[0]) / res))
        j = int(math.floor((origin[1] + rng * directions[r, 1] - corner[1]) / res))
        k = int(math.floor((origin[2] + rng * directions[r, 2] - corner[2]) / res))
        if 0 <= i < nx and 0 <= j < ny and 0 <= k < nz:
            _update(logodds, seen, saturated, hit, lo_clamp, hi_clamp, i, j, k, free_bits, occ_bits, changed, sticky)
    # Pass 2: free space along each ray (3D DDA, Amanatides & Woo).
    cell = np.empty(3, dtype=np.int64)
    step = np.empty(3, dtype=np.int64)
    t_max = np.empty(3)
    t_delta = np.empty(3)
    dims = (nx, ny, nz)
    for r in range(n):
        rng = ranges[r]
        if not (rng > 0.0):
            continue
        length = max_range - no_return_backoff if rng >= max_range else rng - backoff
        if length <= 0.0:
            continue
        for a in range(3):
            rel = (origin[a] - corner[a]) / res
            cell[a] = int(math.floor(rel))
            d = directions[r, a]
            if d > 0.0:
                step[a] = 1
                t_max[a] = ((cell[a] + 1) - rel) * res / d
                t_delta[a] = res / d
            elif d < 0.0:
                step[a] = -1
                t_max[a] = (rel - cell[a]) * res / -d
                t_delta[a] = res / -d
            else:
                step[a] = 0
                t_max[a] = np.inf
                t_delta[a] = np.inf
        while True:
            if not (0 <= cell[0] < dims[0] and 0 <= cell[1] < dims[1] and 0 <= cell[2] < dims[2]):
                break
            _update(
                logodds,
                seen,
                saturated,
                miss,
                lo_clamp,
                hi_clamp,
                cell[0],
                cell[1],
                cell[2],
                free_bits,
                occ_bits,
                changed,
                sticky,
            )
            a = 0
            if t_max[1] < t_max[a]:
                a = 1
            if t_max[2] < t_max[a]:
                a = 2
            if t_max[a] >= length:
                break
            cell[a] += step[a]
            t_max[a] += t_delta[a]


@njit(cache=True)
def _bubble(
    logodds: np.ndarray,
    free_bits: np.ndarray,
    occ_bits: np.ndarray,
    corner: np.ndarray,
    res: float,
    centre: np.ndarray,
    radius: float,
    value: float,
):
    """Set every voxel whose centre lies within ``radius`` (m) of ``centre`` to ``value`` (< 0: known free)."""
    nx, ny, nz = logodds.shape
    lo = np.empty(3, dtype=np.int64)
    hi = np.empty(3, dtype=np.int64)
    dims = (nx, ny, nz)
    for a in range(3):
        lo[a] = max(int(math.floor((centre[a] - radius - corner[a]) / res)), 0)
        hi[a] = min(int(math.ceil((centre[a] + radius - corner[a]) / res)), dims[a] - 1)
    r2 = radius * radius
    for i in range(lo[0], hi[0] + 1):
        x = corner[0] + (i + 0.5) * res - centre[0]
        for j in range(lo[1], hi[1] + 1):
            y = corner[1] + (j + 0.5) * res - centre[1]
            for k in range(lo[2], hi[2] + 1):
                z = corner[2] + (k + 0.5) * res - centre[2]
                if x * x + y * y + z * z <= r2:
                    logodds[i, j, k] = value
                    _set_bit(free_bits, i, j, k, True)
                    _set_bit(occ_bits, i, j, k, False)
    return lo, hi


# ---------------------------------------------------------------------------------------------- O and its far set
@njit(cache=True)
def _or_shifted(dst: np.ndarray, src: np.ndarray, lo: int, hi: int, shift: int) -> None:
    """``dst[q] |= src[q + shift]`` for q in [lo, hi) (flat arrays; the caller keeps q + shift in range)."""
    for q in range(lo, hi):
        dst[q] |= src[q + shift]


@njit(cache=True)
def _dilate(x: np.ndarray, h: int, tmp: np.ndarray) -> None:
    """In place: ``x`` (sx, sy, W) uint64 columns dilated by the cube of half-size ``h`` (< 64) voxels.

    Separable, each axis by doubling (radius r -> r + s with s <= r + 1: ceil(log2) passes); outside the
    array counts as 0.
    """
    sx, sy, n_words = x.shape
    flat = x.reshape(-1)
    old = tmp.reshape(-1)
    plane = sy * n_words
    n = flat.shape[0]
    for axis in range(3):
        r = 0
        while r < h:
            s = min(r + 1, h - r)
            old[:] = flat
            if axis == 0:  # neighbouring planes i +- s
                _or_shifted(flat, old, 0, n - s * plane, s * plane)
                _or_shifted(flat, old, s * plane, n, -s * plane)
            elif axis == 1:  # neighbouring columns j +- s within each plane
                for i in range(sx):
                    base = i * plane
                    _or_shifted(flat, old, base, base + plane - s * n_words, s * n_words)
                    _or_shifted(flat, old, base + s * n_words, base + plane, -s * n_words)
            else:  # bits k +- s within each column, carried across its words
                su = np.uint64(s)
                sd = np.uint64(64 - s)
                for c in range(0, n, n_words):
                    for w in range(n_words):
                        v = old[c + w]
                        v |= (v << su) | (v >> su)
                        if w > 0:
                            v |= old[c + w - 1] >> sd
                        if w + 1 < n_words:
                            v |= old[c + w + 1] << sd
                        flat[c + w] = v
            r += s


@njit(cache=True)
def _refresh_bits(
    free_bits: np.ndarray,
    occ_bits: np.ndarray,
    closed: np.ndarray,
    far: np.ndarray,
    window: np.ndarray,
    nz: int,
    fill: int,
    reach: int,
) -> None:
    """Recompute ``closed`` (known free: observed free plus the closing's fill, never observed occupied, never
    the grid's outer layer) and ``far`` (every voxel within the cube of half-size ``reach`` is closed: the
    distance from O is at least ``reach + 1`` voxels) on the columns ``window`` (i0, j0, i1, j1 inclusive)."""
    nx, ny, n_words = free_bits.shape
    i0, j0, i1, j1 = window[0], window[1], window[2], window[3]
    free = free_bits[i0 : i1 + 1, j0 : j1 + 1, :].copy()
    tmp = np.empty_like(free)
    known = free.copy()
    if fill > 0:
        grown = free.copy()
        _dilate(grown, fill, tmp)
        hole = ~grown
        _dilate(hole, fill, tmp)  # the closing = the complement of this
        known |= ~hole & ~occ_bits[i0 : i1 + 1, j0 : j1 + 1, :]
    sx, sy = known.shape[0], known.shape[1]
    top = np.uint64(0xFFFFFFFFFFFFFFFF) if nz % 64 == 0 else (_ONE << np.uint64(nz % 64)) - _ONE
    keep_low = ~_ONE
    keep_high = ~(_ONE << np.uint64((nz - 1) & 63))
    for i in range(sx):
        for j in range(sy):
            if i0 + i == 0 or i0 + i == nx - 1 or j0 + j == 0 or j0 + j == ny - 1:
                for w in range(n_words):
                    known[i, j, w] = 0
                continue
            known[i, j, n_words - 1] &= top
            known[i, j, 0] &= keep_low
            known[i, j, (nz - 1) >> 6] &= keep_high
    closed[i0 : i1 + 1, j0 : j1 + 1, :] = known
    near = ~known
    _dilate(near, reach, tmp)
    far[i0 : i1 + 1, j0 : j1 + 1, :] = ~near & known


# ---------------------------------------------------------------------------------------------- queries
@njit(cache=True)
def _search_distance(
    closed: np.ndarray, cache: np.ndarray, version: int, di, dj, d2, reach: int, i: int, j: int, k: int
) -> int:
    """Squared distance (voxels^2) of known-free voxel (i, j, k) from the nearest non-free voxel, or
    ``(reach + 1)^2`` if none lies within ``reach``: over the columns within ``reach``, nearest column first,
    stopping once a column's own horizontal distance cannot improve; cached for this map ``version``."""
    nx, ny = closed.shape[0], closed.shape[1]
    best = (reach + 1) * (reach + 1)
    for o in range(d2.shape[0]):
        q = d2[o]
        if q >= best:
            break
        ii = i + di[o]
        jj = j + dj[o]
        if ii < 0 or jj < 0 or ii >= nx or jj >= ny:
            best = q
            break
        dz = _nearest_in_column(closed, ii, jj, k)
        cand = q + dz * dz
        if cand < best:
            best = cand
    cache[i, j, k] = (version << 32) | best
    return best


@njit(cache=True, inline="always")
def _voxel_distance(grid: tuple, i: int, j: int, k: int) -> float:
    """Distance (m) of voxel (i, j, k)'s centre from the nearest non-free voxel centre, clamped at ``clamp``.

    0 for a non-free voxel or outside the grid; ``clamp`` for a far one; otherwise
    :func:`_search_distance`'s, cached until the map changes.
    """
    closed, far, cache, current, di, dj, d2, reach, clamp, res, corner = grid
    nx, ny, nz = cache.shape
    if i < 0 or j < 0 or k < 0 or i >= nx or j >= ny or k >= nz:
        return 0.0
    w = k >> 6
    bit = _ONE << np.uint64(k & 63)
    if (closed[i, j, w] & bit) == 0:
        return 0.0
    if (far[i, j, w] & bit) != 0:
        return clamp
    entry = cache[i, j, k]
    if (entry >> 32) == current[0]:
        q = entry & 0xFFFFFFFF
    else:
        q = _search_distance(closed, cache, current[0], di, dj, d2, reach, i, j, k)
    return clamp if q > reach * reach else min(math.sqrt(q) * res, clamp)


@njit(cache=True)
def _distance(grid: tuple, p: np.ndarray, grad: np.ndarray) -> float:
    """Distance (m) of point ``p`` from O: the trilinear interpolation of the voxel distances minus half a voxel.

    Writes its gradient into ``grad`` (3,).  Outside the grid (O): ``-res / 2`` and a zero gradient.
    """
    res = grid[9]
    corner = grid[10]
    nx, ny, nz = grid[2].shape
    gx = (p[0] - corner[0]) / res - 0.5
    gy = (p[1] - corner[1]) / res - 0.5
    gz = (p[2] - corner[2]) / res - 0.5
    i = int(math.floor(gx))
    j = int(math.floor(gy))
    k = int(math.floor(gz))
    if i < 0 or j < 0 or k < 0 or i + 1 >= nx or j + 1 >= ny or k + 1 >= nz:
        grad[0] = 0.0
        grad[1] = 0.0
        grad[2] = 0.0
        return -0.5 * res
    fx, fy, fz = gx - i, gy - j, gz - k
    c000 = _voxel_distance(grid, i, j, k)
    c100 = _voxel_distance(grid, i + 1, j, k)
    c010 = _voxel_distance(grid, i, j + 1, k)
    c110 = _voxel_distance(grid, i + 1, j + 1, k)
    c001 = _voxel_distance(grid, i, j, k + 1)
    c101 = _voxel_distance(grid, i + 1, j, k + 1)
    c011 = _voxel_distance(grid, i, j + 1, k + 1)
    c111 = _voxel_distance(grid, i + 1, j + 1, k + 1)
    c00 = c000 + fx * (c100 - c000)
    c10 = c010 + fx * (c110 - c010)
    c01 = c001 + fx * (c101 - c001)
    c11 = c011 + fx * (c111 - c011)
    c0 = c00 + fy * (c10 - c00)
    c1 = c01 + fy * (c11 - c01)
    value = c0 + fz * (c1 - c0)
    dx0 = (c100 - c000) + fy * ((c110 - c010) - (c100 - c000))
    dx1 = (c101 - c001) + fy * ((c111 - c011) - (c101 - c001))
    grad[0] = (dx0 + fz * (dx1 - dx0)) / res
    grad[1] = ((c10 - c00) + fz * ((c11 - c01) - (c10 - c00))) / res
    grad[2] = (c1 - c0) / res
    return value - 0.5 * res


@njit(cache=True)
def _field_box(grid: tuple, box: np.ndarray, out: np.ndarray) -> None:
    """Every voxel distance (m) of ``box`` (i0, j0, k0 and the shape of ``out``) into ``out``."""
    sx, sy, sz = out.shape
    for i in range(sx):
        for j in range(sy):
            for k in range(sz):
                out[i, j, k] = _voxel_distance(grid, box[0] + i, box[1] + j, box[2] + k)


@njit(cache=True)
def _sample(path: np.ndarray, k: int, s: float, out: np.ndarray) -> None:
    for a in range(3):
        out[a] = path[k, a] + s * (path[k + 1, a] - path[k, a])


@njit(cache=True)
def map_first_hit(
    path: np.ndarray,
    grid: tuple,
    inflate: float,
    deeper_tolerance: float,
    normals: np.ndarray,
    offsets: np.ndarray,
    counter: np.ndarray,
) -> tuple[int, float, int]:
    """The first point of ``path`` (N, 3) (m) nearer than ``inflate`` (m) to O: ``(segment k, fraction s, j)``.

    ``grid``: :attr:`VoxelMap.grid`.  Each segment is sampled at most half a voxel apart and a crossing
    placed by bisection.  A start already nearer than ``inflate`` is a hit at ``(0, 0.0)`` when the path
    gets nearer than the start's distance minus ``deeper_tolerance`` (always with ``-inf``); otherwise the
    first re-entry after the path left the layer counts.  The hit's halfspace goes into slot ``j`` of
    ``normals`` (S, 3) and ``offsets`` (S,): the unit gradient n at the hit point p and
    ``n^T p + (inflate - distance(p))``.  ``(-1, 0.0, -1)``: no hit.
    """
    res = grid[9]
    n_pts = path.shape[0]
    grad = np.empty(3)
    p = np.empty(3)
    d0 = _distance(grid, path[0], grad)
    hk, hs = -1, 0.0
    if d0 < inflate:
        lowest = d0
        for k in range(1, n_pts):
            d = _distance(grid, path[k], grad)
            if d < lowest:
                lowest = d
        if lowest < d0 - deeper_tolerance:
            hk, hs = 0, 0.0
    if hk < 0:
        outside = d0 >= inflate
        spacing = 0.5 * res
        for k in range(n_pts - 1):
            length = 0.0
            for a in range(3):
                length += (path[k + 1, a] - path[k, a]) ** 2
            n_sub = max(int(math.ceil(math.sqrt(length) / spacing)), 1)
            prev = 0.0
            for q in range(1, n_sub + 1):
                s = q / n_sub
                _sample(path, k, s, p)
                d = _distance(grid, p, grad)
                if d >= inflate:
                    outside = True
                elif outside:
                    a_s, b_s = prev, s
                    for _ in range(_BISECTIONS):
                        mid = 0.5 * (a_s + b_s)
                        _sample(path, k, mid, p)
                        if _distance(grid, p, grad) < inflate:
                            b_s = mid
                        else:
                            a_s = mid
                    hk, hs = k, b_s
                    break
                prev = s
            if hk >= 0:
                break
    if hk < 0:
        return -1, 0.0, -1
    _sample(path, hk, hs, p)  # the start itself for a start inside the layer (0, 0.0)
    d = _distance(grid, p, grad)
    norm = math.sqrt(grad[0] ** 2 + grad[1] ** 2 + grad[2] ** 2)
    if norm < 1e-9:
        # A flat spot of the field (deep inside O): back out along the path's own direction.
        for a in range(3):
            grad[a] = path[0, a] - path[n_pts - 1, a]
        norm = math.sqrt(grad[0] ** 2 + grad[1] ** 2 + grad[2] ** 2)
        if norm < 1e-9:
            grad[0], grad[1], grad[2], norm = 0.0, 0.0, 1.0, 1.0
    j = counter[0] % normals.shape[0]
    counter[0] += 1
    offset = 0.0
    for a in range(3):
        normals[j, a] = grad[a] / norm
        offset += normals[j, a] * p[a]
    offsets[j] = offset + max(inflate - d, 0.0)
    return hk, hs, j


@njit(cache=True)
def map_clearance(path: np.ndarray, grid: tuple) -> float:
    """Least distance (m) from O along ``path`` (N, 3), sampled at most half a voxel apart."""
    res = grid[9]
    grad = np.empty(3)
    p = np.empty(3)
    best = _distance(grid, path[0], grad)
    for k in range(path.shape[0] - 1):
        length = 0.0
        for a in range(3):
            length += (path[k + 1, a] - path[k, a]) ** 2
        n_sub = max(int(math.ceil(math.sqrt(length) / (0.5 * res))), 1)
        for q in range(1, n_sub + 1):
            _sample(path, k, q / n_sub, p)
            best = min(best, _distance(grid, p, grad))
    return best


def _column_offsets(reach: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Column offsets (di, dj) with di^2 + dj^2 <= reach^2 and those squares, nearest first (ties: di, dj)."""
    r = np.arange(-reach, reach + 1)
    di, dj = (a.ravel() for a in np.meshgrid(r, r, indexing="ij"))
    d2 = di * di + dj * dj
    keep = d2 <= reach * reach
    di, dj, d2 = di[keep], dj[keep], d2[keep]
    order = np.lexsort((dj, di, d2))
    return (np.ascontiguousarray(a[order], dtype=np.int64) for a in (di, dj, d2))


def empty_grid() -> tuple:
    """A grid tuple of :attr:`VoxelMap.grid`'s types over 2 x 2 x 2 voxels, all O (for callers that need the
    argument's type without a map, e.g. the oracle path of the filter's compiled iteration)."""
    bits = np.zeros((2, 2, 1), dtype=np.uint64)
    di, dj, d2 = _column_offsets(1)
    return (
        bits,
        bits.copy(),
        np.full((2, 2, 2), -1, dtype=np.int64),
        np.zeros(1, dtype=np.int64),
        di,
        dj,
        d2,
        1,
        0.05,
        0.05,
        np.zeros(3),
    )


# ---------------------------------------------------------------------------------------------- classes
def _positive(name: str, value: Any, high: float = np.inf) -> float:
    x = float(value)
    if not np.isfinite(x) or x <= 0.0 or x > high:
        raise ValueError(f"{name} = {value!r} must lie in (0, {high:g}]")
    return x


def check_reading(reading: Any) -> tuple[bool, np.ndarray, np.ndarray, np.ndarray, float]:
    """``(fresh, origin (3,), directions (N, 3), ranges (N,), max_range)`` of one ``info["sensor"]`` (contract 8).

    Raises
    ------
    ValueError
        Naming the key, if one is missing or has the wrong shape, or ``max_range`` is not positive.
    """
    if not isinstance(reading, Mapping):
        raise ValueError(f'info["sensor"] must be a mapping (contract 8), got {type(reading).__name__}')
    missing = [key for key in ("origin", "directions", "ranges", "max_range") if key not in reading]
    if missing:
        raise ValueError(f'info["sensor"] lacks {", ".join(missing)} (origin, directions, ranges, max_range)')
    origin = np.ascontiguousarray(reading["origin"], dtype=np.float64)
    directions = np.ascontiguousarray(reading["directions"], dtype=np.float64)
    ranges = np.ascontiguousarray(reading["ranges"], dtype=np.float64)
    if origin.shape != (3,) or not np.all(np.isfinite(origin)):
        raise ValueError(f'info["sensor"]["origin"] must be 3 finite numbers (m), got shape {origin.shape}')
    if directions.ndim != 2 or directions.shape[1] != 3 or ranges.shape != (directions.shape[0],):
        raise ValueError(
            f'info["sensor"]: directions must be (N, 3) and ranges (N,), got {directions.shape} and {ranges.shape}'
        )
    max_range = _positive('info["sensor"]["max_range"]', reading["max_range"])
    return bool(reading.get("fresh", True)), origin, directions, ranges, max_range


def reading_noise(reading: Mapping[str, Any]) -> float:
    """The range-noise std (m) a reading declares (``info["sensor"]["noise_std"]``; 0 if absent).

    Raises
    ------
    ValueError
        If it is not a finite number >= 0.
    """
    value = reading.get("noise_std", 0.0)
    try:
        return _noise_std(float(value))
    except (TypeError, ValueError):
        raise ValueError(f'info["sensor"]["noise_std"] = {value!r} must be a number (m) in [0, inf)') from None


def _noise_std(value: float) -> float:
    if not math.isfinite(value) or value < 0.0:
        raise ValueError(f"noise_std = {value!r} m must lie in [0, inf)")
    return value


class VoxelMap:
    """Log-odds occupancy of a fixed voxel grid, its known free space and its distance from O (module docstring).

    Parameters
    ----------
    centre : array_like, shape (3,)
        Centre of the grid (m, world), usually the start position.
    extent : array_like, shape (3,)
        Size of the grid (m) along x, y, z; default 12 x 12 x 6.  Beyond it everything is O.
    resolution : float
        Voxel edge (m), in (0, 1]; default 0.05.
    hit, miss : float
        Log-odds added for a return in a voxel (> 0) and for a ray crossing it (< 0).
    clamp_low, clamp_high : float
        Log-odds bounds (< 0 and > 0).
    free_backoff : float
        Length (m, >= 0) before a return that is not marked free (against range noise carving a surface).
    max_distance : float
        Distances from O are exact up to and clamped at this (m), > 0 and below 63 voxels; default 0.5 (it
        must exceed the largest inflation the shield asks for, r + margin).
    fill : float
        Half-size (m, >= 0; rounded to whole voxels, below 63) of the cube by which the observed free space is
        closed (dilated, then eroded): a sparse scanner carves thin tubes of free voxels with unknown voxels
        between neighbouring rays, which would make O fill the room.  The closing fills gaps up to twice
        this wide that are free on both sides, and never an occupied voxel or a shadow wider than that;
        0: no filling.  Default 0.15 (gaps of 0.3 m: the 64 x 8 lidar's neighbouring rays at about 3 m).
    sticky_hits : bool
        True (default): one return makes a voxel occupied and no later miss frees it (the room is static; a
        thin pole or plate fills a small part of its voxel, so rays passing beside it inside the voxel
        would otherwise clear what another ray hit).  False: plain log-odds (OctoMap's rule).
    """

    def __init__(
        self,
        centre: Any,
        extent: Any = (12.0, 12.0, 6.0),
        resolution: float = 0.05,
        hit: float = 0.85,
        miss: float = -0.4,
        clamp_low: float = -2.0,
        clamp_high: float = 3.5,
        free_backoff: float = 0.05,
        max_distance: float = 0.5,
        fill: float = 0.15,
        sticky_hits: bool = True,
    ) -> None:
        ext = np.asarray(extent, dtype=np.float64)
        if ext.shape != (3,) or not np.all(np.isfinite(ext)) or np.any(ext <= 0):
            raise ValueError(f"extent = {np.asarray(extent).tolist()} must be 3 sizes (m) in (0, inf)")
        self.resolution = _positive("resolution", resolution, 1.0)
        self.hit = _positive("hit", hit)
        self.miss = -_positive("miss (negated)", -float(miss))
        self.clamp_low = -_positive("clamp_low (negated)", -float(clamp_low))
        self.clamp_high = _positive("clamp_high", clamp_high)
        if not np.isfinite(free_backoff) or free_backoff < 0:
            raise ValueError(f"free_backoff = {free_backoff!r} m must lie in [0, inf)")
        self.free_backoff = float(free_backoff)
        self.max_distance = _positive("max_distance", max_distance, 62.0 * self.resolution)
        if not np.isfinite(fill) or fill < 0 or fill > 62.0 * self.resolution:
            raise ValueError(f"fill = {fill!r} m must lie in [0, {62.0 * self.resolution:g}] (62 voxels)")
        self.fill = float(fill)
        if not isinstance(sticky_hits, (bool, np.bool_)):
            raise TypeError(f"sticky_hits must be True or False, got {sticky_hits!r}")
        self.sticky_hits = bool(sticky_hits)
        self.shape = tuple(int(n) for n in np.maximum(np.ceil(ext / self.resolution - 1e-9), 3).astype(np.int64))
        cells = self.shape[0] * self.shape[1] * self.shape[2]
        if cells > 200_000_000:
            raise ValueError(f"extent / resolution gives {cells:,} voxels (> 200,000,000): coarser resolution")
        words = (self.shape[2] + 63) // 64
        self.logodds = np.zeros(self.shape, dtype=np.float32)
        # Bitsets (nx, ny, words), bit k of a column = voxel k: observed free, observed occupied, known free
        # (observed free and the closing's fill), far (known free with no O within max_distance).
        self._free_bits = np.zeros(self.shape[:2] + (words,), dtype=np.uint64)
        self._occ_bits = np.zeros_like(self._free_bits)
        self._closed = np.zeros_like(self._free_bits)
        self._far = np.zeros_like(self._free_bits)
        # Cached squared voxel distances (low 32 bits) with the map version they hold for (high 32 bits).
        self._cache = np.full(self.shape, -1, dtype=np.int64)
        self._current = np.zeros(1, dtype=np.int64)
        self._seen = np.zeros_like(self._free_bits)  # voxels updated in the current frame
        self._saturated = np.zeros_like(self._free_bits)  # voxels at clamp_low
        self._fill = int(round(self.fill / self.resolution))
        self._reach = int(math.ceil(self.max_distance / self.resolution - 1e-9))
        di, dj, d2 = _column_offsets(self._reach)
        #: World position (m) of the grid's lower corner (updated in place by :meth:`clear`).
        self.corner = np.zeros(3)
        #: What the compiled queries read (:func:`map_first_hit`, :func:`map_clearance`); stays valid.
        self.grid = (
            self._closed,
            self._far,
            self._cache,
            self._current,
            di,
            dj,
            d2,
            self._reach,
            self.max_distance,
            self.resolution,
            self.corner,
        )
        self._touched = self._empty_box()[:6]
        self.clear(centre)

    def clear(self, centre: Any) -> None:
        """Forget everything and centre the grid on ``centre`` (m): all voxels unknown (the arrays are reused)."""
        centre = np.asarray(centre, dtype=np.float64)
        if centre.shape != (3,) or not np.all(np.isfinite(centre)):
            raise ValueError(f"centre must be 3 finite numbers (m), got {np.asarray(centre).tolist()}")
        t = self._touched
        if t[0] <= t[3]:
            self.logodds[t[0] : t[3] + 1, t[1] : t[4] + 1, t[2] : t[5] + 1] = 0.0
        for bits in (self._free_bits, self._occ_bits, self._closed, self._far, self._saturated):
            bits[:] = 0
        self._current[0] += 1
        self.corner[:] = centre - 0.5 * np.asarray(self.shape) * self.resolution
        self.frames = 0
        #: Recomputations of O so far (one per frame in which some voxel flipped free or occupied).
        self.refreshes = 0
        self._free_box = self._empty_box()[:6]
        self._touched = self._empty_box()[:6]

    # ------------------------------------------------------------------ updates
    def _refresh(self, changed: np.ndarray) -> None:
        """Grow the boxes by ``changed`` and, if any voxel flipped, recompute O (known free, far) on the
        columns of the free box grown by the closing, the far set's reach and one layer."""
        self._free_box[:3] = np.minimum(self._free_box[:3], changed[:3])
        self._free_box[3:] = np.maximum(self._free_box[3:], changed[3:6])
        if changed[6] == 0 or self._free_box[0] > self._free_box[3]:
            return
        grow = self._fill + self._reach + 2
        window = np.array(
            [
                max(self._free_box[0] - grow, 0),
                max(self._free_box[1] - grow, 0),
                min(self._free_box[3] + grow, self.shape[0] - 1),
                min(self._free_box[4] + grow, self.shape[1] - 1),
            ],
            dtype=np.int64,
        )
        _refresh_bits(
            self._free_bits, self._occ_bits, self._closed, self._far, window, self.shape[2], self._fill, self._reach
        )
        self._current[0] += 1  # the cached distances are stale
        self.refreshes += 1

    def _touch(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Grow the box of every voxel whose log-odds may have changed (what :meth:`clear` zeroes)."""
        self._touched[:3] = np.minimum(self._touched[:3], lo)
        self._touched[3:] = np.maximum(self._touched[3:], hi)

    def _touch_rays(self, origin: np.ndarray, directions: np.ndarray, ranges: np.ndarray, max_range: float) -> None:
        """:meth:`_touch` with the voxels of the origin and of every ray's end (a ray's voxels lie between)."""
        length = np.where(np.isfinite(ranges), np.clip(ranges, 0.0, max_range), 0.0)
        ends = np.vstack([origin[None, :], origin + length[:, None] * directions])
        ijk = np.floor((ends - self.corner) / self.resolution).astype(np.int64)
        top = np.asarray(self.shape, dtype=np.int64) - 1
        self._touch(np.clip(ijk.min(axis=0), 0, top), np.clip(ijk.max(axis=0), 0, top))

    @staticmethod
    def _empty_box() -> np.ndarray:
        big = np.iinfo(np.int64).max
        return np.array([big, big, big, -1, -1, -1, 0], dtype=np.int64)

    def add_free_ball(self, centre: Any, radius: float) -> None:
        """Mark the voxels within ``radius`` (m) of ``centre`` (m) known free (one miss's worth of evidence)."""
        c = np.asarray(centre, dtype=np.float64)
        radius = _positive("start_bubble", radius)
        lo, hi = _bubble(
            self.logodds,
            self._free_bits,
            self._occ_bits,
            self.corner,
            self.resolution,
            c,
            radius,
            np.float32(self.miss),
        )
        self._touch(lo, hi)
        self._refresh(np.concatenate([lo, hi, [1]]))

    def integrate(
        self,
        origin: np.ndarray,
        directions: np.ndarray,
        ranges: np.ndarray,
        max_range: float,
        noise_std: float = 0.0,
    ) -> None:
        """Update the map with one frame of rays (m, unit vectors, m, m), then O.

        ``noise_std`` (m, >= 0): the sensor's range noise.  No voxel within :data:`NOISE_SIGMAS` standard
        deviations before a return is marked free (nor ``free_backoff``, whichever is longer), and a ray
        without a return is free only up to ``max_range`` minus as much (a return that noise pushed past
        ``max_range`` reads as none).

        Raises
        ------
        ValueError
            If ``origin`` lies outside the grid (the vehicle left ``extent``).
        """
        rel = (np.asarray(origin) - self.corner) / self.resolution
        if np.any(rel < 0) or np.any(rel >= np.asarray(self.shape)):
            raise ValueError(
                f"sensor origin {np.asarray(origin).tolist()} m lies outside the map "
                f"(corner {self.corner.tolist()}, extent {(np.asarray(self.shape) * self.resolution).tolist()} m): "
                f"give a larger map extent"
            )
        noise_std = _noise_std(float(noise_std))
        self._touch_rays(origin, directions, ranges, max_range)
        changed = self._empty_box()
        _integrate(
            self.logodds,
            self._seen,
            self._saturated,
            self.corner,
            self.resolution,
            np.ascontiguousarray(origin, dtype=np.float64),
            np.ascontiguousarray(directions, dtype=np.float64),
            np.ascontiguousarray(ranges, dtype=np.float64),
            float(max_range),
            self.hit,
            self.miss,
            self.clamp_low,
            self.clamp_high,
            max(self.free_backoff, NOISE_SIGMAS * noise_std),
            NOISE_SIGMAS * noise_std,
            self._free_bits,
            self._occ_bits,
            changed,
            self.sticky_hits,
        )
        self.frames += 1
        self._refresh(changed)

    # ------------------------------------------------------------------ reading
    def index(self, point: Any) -> tuple[int, int, int]:
        """The voxel (i, j, k) that contains ``point`` (m); ValueError outside the grid."""
        ijk = np.floor((np.asarray(point, dtype=np.float64) - self.corner) / self.resolution).astype(np.int64)
        if np.any(ijk < 0) or np.any(ijk >= np.asarray(self.shape)):
            raise ValueError(f"point {np.asarray(point).tolist()} m lies outside the map")
        return int(ijk[0]), int(ijk[1]), int(ijk[2])

    def labels(self) -> np.ndarray:
        """int8 (nx, ny, nz): :data:`FREE` (log-odds < 0), :data:`UNKNOWN` (exactly 0), :data:`OCCUPIED` (> 0)."""
        out = np.full(self.shape, UNKNOWN, dtype=np.int8)
        out[self.logodds < 0] = FREE
        out[self.logodds > 0] = OCCUPIED
        return out

    def label_at(self, point: Any) -> int:
        """The label of the voxel containing ``point`` (m)."""
        value = self.logodds[self.index(point)]
        return FREE if value < 0 else (OCCUPIED if value > 0 else UNKNOWN)

    def known_free(self) -> np.ndarray:
        """bool (nx, ny, nz): the voxels counted known free (observed free and the closing's fill); the rest is O."""
        bits = np.unpackbits(self._closed.view(np.uint8), axis=2, bitorder="little")
        return bits[:, :, : self.shape[2]].astype(bool)

    def slice_z(self, z: float) -> tuple[np.ndarray, tuple[float, float, float, float]]:
        """A top-down slice at height ``z`` (m): labels (ny, nx) (rows = y) and the extent (x0, x1, y0, y1) (m),
        ready for ``matplotlib.pyplot.imshow(labels, origin="lower", extent=extent)``."""
        k = int(np.clip(np.floor((z - self.corner[2]) / self.resolution), 0, self.shape[2] - 1))
        sl = self.labels()[:, :, k].T
        x0, y0 = self.corner[0], self.corner[1]
        return sl, (x0, x0 + self.shape[0] * self.resolution, y0, y0 + self.shape[1] * self.resolution)

    def distance(self, point: Any) -> float:
        """Distance (m) of ``point`` from O (see the module docstring), clamped at ``max_distance``."""
        return float(_distance(self.grid, np.asarray(point, dtype=np.float64), np.empty(3)))

    def field(self, lo: Any = (0, 0, 0), hi: Any = None) -> np.ndarray:
        """Voxel-centre distances (m) from the nearest non-free voxel centre, clamped at ``max_distance``, on the
        voxels ``lo`` to ``hi`` (exclusive; default the whole grid), float64."""
        lo = np.asarray(lo, dtype=np.int64)
        hi = np.asarray(self.shape if hi is None else hi, dtype=np.int64)
        out = np.zeros(tuple(int(n) for n in hi - lo))
        _field_box(self.grid, lo, out)
        return out


class MapGeometry:
    """A :class:`VoxelMap`'s O with the query interface the filter uses on a FacetSet (module docstring)."""

    surface = None  # no true surface: the gradient already is the Minkowski-like normal

    def __init__(self, voxel_map: VoxelMap) -> None:
        self.map = voxel_map
        self.normals = np.zeros((HIT_SLOTS, 3))
        self.offsets = np.zeros(HIT_SLOTS)
        self.enclosure = np.zeros(HIT_SLOTS, dtype=np.bool_)
        self.counter = np.zeros(1, dtype=np.int64)

    @property
    def arrays(self) -> tuple:
        """What :func:`map_first_hit` reads besides the path, inflate and tolerance: (grid, normals, offsets,
        counter)."""
        return (self.map.grid, self.normals, self.offsets, self.counter)

    def first_hit(
        self, path: np.ndarray, inside_depth: float, deeper_tolerance: float = 1e-3
    ) -> tuple[int, float, int]:
        """See :func:`map_first_hit`; ``inside_depth`` is the inflation (m), as for a FacetSet."""
        return map_first_hit(
            np.ascontiguousarray(path, dtype=np.float64),
            self.map.grid,
            float(inside_depth),
            float(deeper_tolerance),
            self.normals,
            self.offsets,
            self.counter,
        )

    def normal_at(self, point: np.ndarray, j: int) -> np.ndarray:
        """The unit normal (3,) of hit ``j``: the distance field's gradient at its hit point."""
        return self.normals[j]

    def clearance(self, path: np.ndarray, reach: float = 1.0) -> float:
        """Least distance (m) of ``path`` from O (at most the map's ``max_distance``)."""
        return min(float(map_clearance(np.ascontiguousarray(path, dtype=np.float64), self.map.grid)), reach)

    def __len__(self) -> int:
        return HIT_SLOTS


class SensedMap:
    """The shield's perception: a :class:`VoxelMap` fed from ``info["sensor"]`` and its :class:`MapGeometry`.

    Parameters
    ----------
    start_bubble : float
        Radius (m) of the known-free ball around the start position, > 0; default 0.45 (r + margin = 0.35 m
        of the default vehicle plus 0.1 m: the start lies outside the inflated unknown; it must not reach a
        surface the sensor cannot see, e.g. the floor under a lidar limited to +-30 deg, which lies 0.49 m
        below the default start).
    **map_options
        :class:`VoxelMap` options (``extent``, ``resolution``, ...).

    The map's arrays are allocated once and reused by every :meth:`reset`.
    """

    def __init__(self, start_bubble: float = 0.45, **map_options: Any) -> None:
        self.start_bubble = _positive("start_bubble", start_bubble)
        self.map_options = dict(map_options)
        VoxelMap(np.zeros(3), **{**self.map_options, "extent": (1.0, 1.0, 1.0)})  # validate the options now
        self.map: VoxelMap | None = None
        self.geometry: MapGeometry | None = None
        self.frames = 0

    def reset(self, start: Any, reading: Any) -> None:
        """An empty map centred on ``start`` (m) with its start bubble, then the reset's reading."""
        if self.map is None:
            self.map = VoxelMap(start, **self.map_options)
            self.geometry = MapGeometry(self.map)
        else:
            self.map.clear(start)
        self.map.add_free_ball(start, self.start_bubble)
        self.frames = 0
        self.update(reading)

    def update(self, reading: Any) -> bool:
        """Integrate one ``info["sensor"]`` if it is a fresh frame; whether it was."""
        if self.map is None:
            raise RuntimeError("SensedMap.update() before reset()")
        fresh, origin, directions, ranges, max_range = check_reading(reading)
        if not fresh:
            return False
        self.map.integrate(origin, directions, ranges, max_range, reading_noise(reading))
        self.frames += 1
        return True
