"""One intervening cycle's iterations in one compiled call (steps 3-4 of :mod:`aca_gym.shields.filter`).

:func:`iterate` builds the halfspace of the first predicted hit at the current iterate, solves the
minimal change over all halfspaces so far, re-extrapolates and searches again, at most ``cap`` times.
The filter decides what to do with the result (apply it, accept it within the tolerance layer, or fall
back to a brake).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from aca_gym.shields.collision import DEEPER_TOLERANCE, first_hit, surface_normal
from aca_gym.shields.fallback import hit_directions, verified
from aca_gym.shields.model import rollout_positions, rollout_with_sensitivity, sensitivity_at
from aca_gym.shields.perception import empty_grid, map_first_hit
from aca_gym.shields.solver import solve_min_change_into, solve_min_change_warm

__all__ = ["iterate", "DEEPER_TOLERANCE", "SHALLOW", "SLACK", "NO_MAP"]


@njit(cache=True)
def _hit_point(path: np.ndarray, k: int, s: float, facet_normal: np.ndarray, offset: float):
    """(inside, p_col): the start if it lies behind the facet's plane (inside its layer), else the crossing."""
    h0 = facet_normal[0] * path[0, 0] + facet_normal[1] * path[0, 1] + facet_normal[2] * path[0, 2]
    if k == 0 and s == 0.0 and h0 < offset:
        return True, path[0].copy()
    return False, path[k] + s * (path[k + 1] - path[k])


@njit(cache=True)
def _violation(
    path: np.ndarray,
    k: int,
    p_col: np.ndarray,
    normal: np.ndarray,
    inside: bool,
    depth: float,
    margin: float,
    offset_mode: bool,
    deepest: bool,
    slack: float,
):
    """(t index, c - n^T p(t*)): where the constraint is placed and by how much the path misses it.

    c = n^T p_col + margin (offset mode); n^T p_col + min(margin, depth) for a start inside the layer
    (back out by at most the margin per cycle); n^T p_col + slack otherwise.
    """
    c = normal[0] * p_col[0] + normal[1] * p_col[1] + normal[2] * p_col[2]
    if offset_mode:
        c += margin
    elif inside:
        c += min(margin, depth)
    else:
        c += slack
    n_pts = path.shape[0]
    t_idx = n_pts - 1
    if deepest:
        lowest = np.inf
        for i in range(k + 1, n_pts):
            h = normal[0] * path[i, 0] + normal[1] * path[i, 1] + normal[2] * path[i, 2]
            if h < lowest:
                lowest = h
                t_idx = i
    return t_idx, c - (normal[0] * path[t_idx, 0] + normal[1] * path[t_idx, 1] + normal[2] * path[t_idx, 2])


SHALLOW = 0.2  # fraction of the margin a last iterate may enter and still be applied (not the fallback)
SLACK = 1e-3  # m: added to c in "inflate" mode, so that linearisation error does not leave p(t*) a hair behind
# The sensed-map argument of _iterate on the facet path (same types as MapGeometry.arrays, never read).
NO_MAP = (empty_grid(), np.zeros((1, 3)), np.zeros(1), np.zeros(1, dtype=np.int64))


@njit(cache=True)
def iterate(
    state: np.ndarray,
    command: np.ndarray,
    coef: np.ndarray,
    dt: float,
    n_steps: int,
    forward: bool,
    fd: np.ndarray,
    facets: tuple,
    surface: tuple,
    minkowski: bool,
    inflate: float,
    L: np.ndarray,
    limits: np.ndarray,
    cap: int,
    margin: float,
    offset_mode: bool,
    deepest: bool,
    saturate: bool,
    path: np.ndarray,
    k: int,
    s: float,
    j: int,
    kind: int,
    sensed: tuple,
    verify: bool,
    turns: np.ndarray,
    corners: bool,
    tied: bool,
    trim: bool,
    vtrim: bool,
    brake_times: np.ndarray,
    gentle_vtrim: bool,
    gentle_replanned: bool,
):
    """The iterations of one intervening cycle in one compiled call (steps 3-5 of the module docstring).

    From the first hit (k, s, j) of ``path`` (under ``command``): build the hit's halfspace at the current
    iterate, solve over all halfspaces so far, re-extrapolate and search again, at most ``cap`` times.
    ``facets`` are the detection facets' arrays (as :meth:`FacetSet.first_hit` passes them), ``surface``
    the true surface's (as :meth:`FacetSet.normal_at`), used when ``minkowski``.  ``saturate``: on an
    infeasible problem solve without the bounds (the paper's ``fallback="last"``) instead of stopping.
    ``kind`` 0: the hits are searched on the facets; 1: on a sensed map (``sensed`` = its
    :attr:`~aca_gym.shields.perception.MapGeometry.arrays`; ``facets`` then carries the map's hit slots as
    normals, offsets and enclosure flags).

    With ``verify``, a free last iterate is also tested for recursive feasibility
    (:func:`aca_gym.shields.fallback.verified`, with the fallback's candidate switches ``turns``, ``corners``,
    ``tied``, ``trim``, ``vtrim``, ``brake_times``, ``gentle_vtrim``, ``gentle_replanned``): status 3 when from its
    state one cycle later no braking candidate is predicted free.

    Returns ``(status, du, current, m, active, path, normals)``: status 0 the last iterate's path is free
    (and verified, with ``verify``), 1 the iterations ran out, 2 infeasible, 3 free but not verified; m
    constraints built, their normals (m, 3).
    """
    v0, e1, e2, normals, offsets, gram, lo, hi, enclosure = facets
    s_v0, s_e1, s_e2, order, component_start, component = surface
    A = np.empty((cap, 3))
    b = np.empty(cap)
    used = np.empty((cap, 3))
    lower = np.empty(3)
    upper = np.empty(3)
    free_lower = np.full(3, -np.inf)
    free_upper = np.full(3, np.inf)
    for i in range(3):
        lower[i] = -limits[i] - command[i]
        upper[i] = limits[i] - command[i]
    du = np.zeros(3)
    trial = np.empty(3)
    current = command.copy()
    # Forward mode: each iterate's rollout integrates its tangents too (G at every step), so the next
    # iteration's G is a lookup; the first iteration's comes from sensitivity_at (the filter rolled out u).
    G_path = np.empty((n_steps + 1, 3, 3)) if forward else np.empty((0, 3, 3))
    have_G = False
    # The solver first tries the last active set plus the new halfspace (the same result, bit for bit).
    warm = np.empty(4, dtype=np.int64)
    n_warm = 0
    m = 0
    active = 0
    status = 1
    while m < cap:
        facet_normal = normals[j]
        inside, p_col = _hit_point(path, k, s, facet_normal, offsets[j])
        depth = offsets[j] - (
            facet_normal[0] * path[0, 0] + facet_normal[1] * path[0, 1] + facet_normal[2] * path[0, 2]
        )
        normal = facet_normal
        placed = False
        if minkowski and not enclosure[j]:
            candidate = surface_normal(p_col, j, s_v0, s_e1, s_e2, order, component_start, component, normals)
            t_idx, violation = _violation(path, k, p_col, candidate, inside, depth, margin, offset_mode, deepest, SLACK)
            # If the Minkowski normal's halfspace already holds (the path crosses the box-shaped inflation
            # beyond the rounded edge) it would change nothing: the facet's normal is used instead.
            if violation > 0.0:
                normal = candidate
                placed = True
        if not placed:
            t_idx, violation = _violation(path, k, p_col, normal, inside, depth, margin, offset_mode, deepest, SLACK)
        G = G_path[t_idx] if have_G else sensitivity_at(state, current, coef, dt, t_idx, forward, fd)
        a_du = 0.0
        for i in range(3):
            A[m, i] = G[0, i] * normal[0] + G[1, i] * normal[1] + G[2, i] * normal[2]
            a_du += A[m, i] * du[i]
            used[m, i] = normal[i]
        b[m] = violation + a_du
        m += 1
        warm[n_warm] = m - 1
        n_active = solve_min_change_warm(A[:m], b[:m], L, lower, upper, trial, warm, n_warm + 1)
        n_warm = max(n_active, 0)
        if n_active < 0:
            if not saturate:
                status = 2
                break
            n_active = solve_min_change_into(A[:m], b[:m], L, free_lower, free_upper, trial)
            if n_active < 0:  # even the halfspaces contradict each other: keep the previous du
                n_active = 0
                trial[:] = du
        du[:] = trial
        active = n_active
        for i in range(3):
            current[i] = min(max(command[i] + du[i], -limits[i]), limits[i])
        if forward:
            path = np.empty((n_steps + 1, 3))
            rollout_with_sensitivity(state, current, coef, dt, n_steps, path, G_path)
            have_G = True
        else:
            path = rollout_positions(state, current, coef, dt, n_steps)
        if kind == 0:
            k, s, j = first_hit(path, v0, e1, e2, normals, offsets, gram, lo, hi, enclosure, inflate, DEEPER_TOLERANCE)
        else:
            k, s, j = map_first_hit(path, sensed[0], inflate, DEEPER_TOLERANCE, sensed[1], sensed[2], sensed[3])
        if j < 0:
            status = 0
            break
    normals_used = used[:m].copy()
    if status == 0 and verify:
        away, escape = hit_directions(normals_used, limits[0])
        if not verified(
            state,
            current,
            away,
            escape,
            limits,
            turns,
            corners,
            tied,
            trim,
            vtrim,
            brake_times,
            gentle_vtrim,
            gentle_replanned,
            coef,
            dt,
            n_steps,
            facets,
            kind,
            sensed,
            inflate,
        ):
            status = 3
    return status, du, current, m, active, path, normals_used
