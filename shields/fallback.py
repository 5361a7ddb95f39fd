"""The default shield's fallback in compiled code: braking candidates, their predicted flight, their rating.

:func:`candidates` builds the small set of braking and escaping commands, :func:`braking_states` predicts a
candidate as the re-planning flies it (each braking axis held until the motion it cancels stops, then
released), and :func:`rate` rolls out and rates every candidate of one fallback cycle in one call: which
predicted paths are free, and which free candidate is *verified* (from its state one step later a braking
candidate is still predicted free).  The choice among them is :meth:`aca_gym.shields.filter.ACAFilter._fallback`'s.

The hits are searched as the compiled iteration searches them (:mod:`aca_gym.shields.iteration`):
``kind`` 0 on the facets (``facets`` as :meth:`FacetSet.first_hit` passes them), 1 on a sensed map
(``sensed`` = :attr:`~aca_gym.shields.perception.MapGeometry.arrays`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from aca_gym.shields.collision import DEEPER_TOLERANCE, first_hit
from aca_gym.shields.model import _bias, _integrate_into, _scale, rollout_states
from aca_gym.shields.perception import map_first_hit

__all__ = [
    "candidates",
    "first_candidate",
    "braking_states",
    "candidate_states",
    "trim_tilt",
    "vertical_trim",
    "with_gentle",
    "fallback_candidates",
    "rate",
    "verified",
    "hit_directions",
    "unit_horizontal",
    "EXTRA_DIRECTIONS",
    "SIDEWAYS",
    "NO_TURNS",
    "EARLIER_FALLBACK",
    "GENTLE_BRAKE_TIME",
    "FIRM_BRAKE_TIMES",
    "APPROACH_BRAKE",
]

#: Turns (rad) of the brake direction for ``turns``: the richer set, +-45 and +-90 deg.
EXTRA_DIRECTIONS = np.array([np.pi / 4, -np.pi / 4, np.pi / 2, -np.pi / 2])
#: Turns (rad) of the brake direction for ``turns``: sideways only (across the velocity, either way).
SIDEWAYS = np.array([np.pi / 2, -np.pi / 2])
#: No turned directions.
NO_TURNS = np.zeros(0)
#: One step, as an int64: a literal 1 in a call made numba compile the callee a second time for the type
#: ``Literal[int](1)`` (rollout_states, _integrate_into, candidate_states and the brakes under it: about 6 s of
#: the first run's compile, docs/shield.md "First-run compile"); every decision is unchanged bit for bit.
_ONE = np.int64(1)
#: The :class:`~aca_gym.shields.filter.ACAFilter` fallback switches that give the fallback as it was before the
#: failure classes (f), (h), (i), (k), (l), (m), (n) and (o): no tilt-square corners or sideways turns, a climb
#: beside a brake held for all of tau, a released brake levelled and a released vertical brake at hold altitude,
#: the iteration's result applied unverified, no gentle candidates (the recorded decisions' code; the regression
#: tests' "before"), the gentle brake predicted with its first cycle's tilt (before class (p)), and no firm
#: brakes (before class (s)) or approach-first brakes (before class (t)).
EARLIER_FALLBACK = {
    "fallback_corners": False,
    "fallback_turns": NO_TURNS,
    "fallback_tied_vertical": False,
    "fallback_trim": False,
    "fallback_vertical_trim": False,
    "verify_iterate": False,
    "fallback_gentle": False,
    "fallback_gentle_vertical_trim": False,
    "fallback_gentle_replanned": False,
    "fallback_firm": False,
    "fallback_approach": False,
}


@njit(cache=True)
def unit_horizontal(dx: float, dy: float) -> tuple[float, float]:
    """The unit vector along (dx, dy), or (0, 0) for a vector shorter than 1e-9."""
    n = math.hypot(dx, dy)
    if n > 1e-9:
        return dx / n, dy / n
    return 0.0, 0.0


@njit(cache=True)
def hit_directions(normals: np.ndarray, vz_max: float) -> tuple[np.ndarray, float]:
    """From the hit normals (m, 3): the unit horizontal direction (2,) away from the hit facets (the horizontal
    part of the sum of the normals; zero if none), and the full vertical speed ``vz_max`` (m/s) away from a
    floor or ceiling when the sum faces mostly up or down (0: none)."""
    sx, sy, sz = 0.0, 0.0, 0.0
    for i in range(normals.shape[0]):
        sx += normals[i, 0]
        sy += normals[i, 1]
        sz += normals[i, 2]
    away = np.empty(2)
    away[0], away[1] = unit_horizontal(sx, sy)
    length = math.sqrt(sx * sx + sy * sy + sz * sz)
    escape = 0.0
    if length > 1e-9 and abs(sz) > 0.5 * length:
        escape = (1.0 if sz > 0.0 else -1.0) * vz_max
    return away, escape


@njit(cache=True)
def _sign(x: float) -> float:
    """+1 or -1 by the sign of ``x``, 0 for |x| <= 1e-9 (a direction with none of that component)."""
    if x > 1e-9:
        return 1.0
    if x < -1e-9:
        return -1.0
    return 0.0


@njit(cache=True)
def _add_unique(out: np.ndarray, count: int, vz: float, roll: float, pitch: float) -> int:
    for i in range(count):
        if out[i, 0] == vz and out[i, 1] == roll and out[i, 2] == pitch:
            return count
    out[count, 0] = vz
    out[count, 1] = roll
    out[count, 2] = pitch
    return count + 1


@njit(cache=True, inline="always")
def _direction_tilt(dx: float, dy: float, square: bool, tilt: float) -> tuple[float, float]:
    """(roll, pitch) (rad) of the full-stick tilt along the horizontal direction (dx, dy): pitch = tilt d_x /
    |d|_inf, roll = -tilt d_y / |d|_inf, or with ``square`` the tilt square's corner in d's quadrant; level for
    a direction shorter than 1e-9."""
    norm = max(abs(dx), abs(dy))
    if norm <= 1e-9:
        return 0.0, 0.0
    if square:
        return -tilt * _sign(dy), tilt * _sign(dx)
    return -tilt * dy / norm, tilt * dx / norm


@njit(cache=True)
def first_candidate(state: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """The first row of :func:`candidates` (and of :func:`fallback_candidates`), whatever the other arguments:
    full tilt against the horizontal velocity at hold altitude (level from horizontal rest), plan (0, 0)."""
    bx, by = unit_horizontal(-state[3], -state[4])
    roll, pitch = _direction_tilt(bx, by, False, limits[1])
    out = np.empty(3)
    out[0], out[1], out[2] = 0.0, roll, pitch
    return out


@njit(cache=True)
def candidates(
    state: np.ndarray, away: np.ndarray, escape: float, limits: np.ndarray, turns: np.ndarray, corners: bool
) -> np.ndarray:
    """Braking and escaping commands (K, 3) from ``state``, each distinct command once, in a fixed order.

    Horizontal directions: against the horizontal velocity (the brake), ``away`` (2,) (unit or zero: away
    from the hit facets), their sum, level; then the brake direction turned by each angle of ``turns`` (rad:
    :data:`EXTRA_DIRECTIONS`, :data:`SIDEWAYS` or :data:`NO_TURNS`).  A direction d maps to pitch =
    tilt_max d_x / |d|_inf, roll = -tilt_max d_y / |d|_inf (full stick on the larger component).  With
    ``corners``, brake, away and their sum come once more as the corner of the tilt square in their quadrant:
    pitch = tilt_max sign(d_x), roll = -tilt_max sign(d_y) (full stick on both axes; 0 on an axis d has none
    of).  The thrust along d is linear in the two stick tilts to first order, so the corner gives the most
    thrust the stick box allows along any direction not within about 10 deg of an axis: sqrt(2) times the
    larger-component brake at 45 deg, about 1.2 times at 25 deg.  Vertical choices, crossed with each
    direction, in this order: 0 (hold altitude), full speed (``limits[0]``, m/s) against a nonzero vertical
    velocity, ``escape`` (m/s, 0: none) away from a floor or ceiling that was hit, then whichever of full
    climb and full descent is not yet there.
    """
    vz_max = limits[0]
    tilt = limits[1]
    bx, by = unit_horizontal(-state[3], -state[4])
    n_turned = turns.shape[0]
    n_dirs = 4 + n_turned + (3 if corners else 0)
    dirs = np.zeros((n_dirs, 2))
    square = np.zeros(n_dirs, dtype=np.bool_)  # the direction's corner of the tilt square, not its max-norm point
    dirs[0, 0], dirs[0, 1] = bx, by
    dirs[1, 0], dirs[1, 1] = away[0], away[1]
    dirs[2, 0], dirs[2, 1] = bx + away[0], by + away[1]
    for i in range(n_turned):
        c, s = math.cos(turns[i]), math.sin(turns[i])
        dirs[4 + i, 0] = c * bx - s * by
        dirs[4 + i, 1] = s * bx + c * by
    if corners:
        for i in range(3):
            dirs[4 + n_turned + i, 0], dirs[4 + n_turned + i, 1] = dirs[i, 0], dirs[i, 1]
            square[4 + n_turned + i] = True
    verticals = np.zeros(5)
    n_vert = 1
    if state[5] != 0.0:
        verticals[n_vert] = -np.sign(state[5]) * vz_max
        n_vert += 1
    if escape != 0.0:
        verticals[n_vert] = escape
        n_vert += 1
    # Full climb and full descent in every cycle: which one brakes must not hang on the sign of a v_z at the
    # noise level (a heavier vehicle hovering near the floor flips it every cycle; with only the "brake" of
    # the moment, every other cycle had no climb, and the fallback levelled instead of braking).
    for sign in (1.0, -1.0):
        v = sign * vz_max
        seen = False
        for i in range(n_vert):
            seen = seen or verticals[i] == v
        if not seen:
            verticals[n_vert] = v
            n_vert += 1
    out = np.empty((n_dirs * n_vert, 3))
    count = 0
    for d in range(n_dirs):
        roll, pitch = _direction_tilt(dirs[d, 0], dirs[d, 1], square[d], tilt)
        for v in range(n_vert):
            count = _add_unique(out, count, verticals[v], roll, pitch)
    return out[:count].copy()


@njit(cache=True)
def trim_tilt(coef: np.ndarray, tilt_max: float) -> tuple[float, float]:
    """The (roll, pitch) (rad) at which hold-altitude thrust cancels the model's horizontal bias (d_x, d_y).

    With hold altitude the tilt-compensated vertical loop settles at v_z* = ((s - 1) g + d_z) / (s k_p1 -
    (s - 1) k_drag) (0 without a thrust-scale error s or vertical bias d_z), where the thrust's vertical part
    is L = g + k_drag v_z* - d_z; its horizontal part is then L tan(tilt) along the tilt, so each axis is
    atan(-d / L) (pitch tilts thrust toward +x, roll toward -y), clipped to +-``tilt_max``.  Exact for one
    axis with the tilt-compensated collective; exactly (0, 0) without a horizontal bias.
    """
    dx, dy, dz = _bias(coef)
    if dx == 0.0 and dy == 0.0:
        return 0.0, 0.0
    k_drag, k_p1, g, s = coef[0], coef[1], coef[5], _scale(coef)
    vz = ((s - 1.0) * g + dz) / (s * k_p1 - (s - 1.0) * k_drag)
    lift = g + k_drag * vz - dz
    roll = min(max(math.atan(dy / lift), -tilt_max), tilt_max)
    pitch = min(max(math.atan(-dx / lift), -tilt_max), tilt_max)
    return roll, pitch


@njit(cache=True)
def vertical_trim(coef: np.ndarray, vz_limit: float) -> float:
    """The vertical command (m/s) at which the model's level vehicle holds v_z = 0 against its thrust scale s
    and vertical bias d_z, clipped to +-``vz_limit`` (m/s).

    The vertical loop gives s (g + k_p1 u) - g + d_z = 0 at v_z = 0, i.e. u = ((1 - s) g - d_z) / (s k_p1).
    Exactly 0 without a thrust-scale error or a vertical bias; a lighter vehicle (s > 1) climbs under "hold
    altitude" (u = 0) at a steady rate that the loop does not remove, and this command holds it.
    """
    dz = _bias(coef)[2]
    scale = _scale(coef)
    if scale == 1.0 and dz == 0.0:
        return 0.0
    u = ((1.0 - scale) * coef[5] - dz) / (scale * coef[1])
    return min(max(u, -vz_limit), vz_limit)


#: s: the time constant of the gentle brake of :func:`with_gentle`, the re-planned brake that slows the vehicle
#: where it is (class (m)).
GENTLE_BRAKE_TIME = 0.5
#: s: the time constants of the firm re-planned brakes (class (s)): between the gentle brake, which covers
#: |v| 0.5 s before it stops, and the full-tilt brakes, whose release is predicted open loop (the attitude's lag
#: carries them on at up to 0.25 m/s after a brake from 0.2 m/s).  Halving steps; the shortest stays inside the
#: bandwidth of the attitude loop (predicted oscillating below about 0.07 s on the AR.Drone).
FIRM_BRAKE_TIMES = np.array([0.25, 0.125])
#: s: (tangential, normal) time constants of the approach-first re-planned brake (class (t)): the velocity toward
#: the hit facets (along ``away``) decays with the short one and takes the tilt it needs first; the rest of the
#: velocity decays with the long one, with the tilt left.  Braking along -v at full tilt cancels a grazing
#: approach (0.24 m/s across, 2.4 m/s along a face) only as fast as the whole velocity: 7-8 cm of it.
APPROACH_BRAKE = np.array([0.25, 0.125])


@njit(cache=True)
def _append_unique(
    cands: np.ndarray, plans: np.ndarray, vz: float, roll: float, pitch: float, plan: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``cands`` (K, 3) and their ``plans`` (K, 2) with the command (vz, roll, pitch) and its plan (2,) appended
    unless the command is already there (the first occurrence of a command keeps its plan)."""
    for i in range(cands.shape[0]):
        if cands[i, 0] == vz and cands[i, 1] == roll and cands[i, 2] == pitch:
            return cands, plans
    out = np.empty((cands.shape[0] + 1, 3))
    out[:-1] = cands
    out[-1, 0], out[-1, 1], out[-1, 2] = vz, roll, pitch
    out_plans = np.empty((plans.shape[0] + 1, 2))
    out_plans[:-1] = plans
    out_plans[-1] = plan
    return out, out_plans


@njit(cache=True, inline="always")
def _fit(base: float, add: float, limit: float) -> float:
    """The largest k in [0, 1] with |base + k add| <= limit (base within the limit)."""
    if add == 0.0:
        return 1.0
    room = (limit - base) if add > 0.0 else (limit + base)
    return max(0.0, min(1.0, room / abs(add)))


@njit(cache=True, inline="always")
def _add_into_square(
    roll: float, pitch: float, vx: float, vy: float, time: float, g: float, tilt_max: float
) -> tuple[float, float, float]:
    """(roll, pitch, k): the tilt whose thrust cancels the horizontal velocity (vx, vy) (m/s) in ``time`` (s),
    scaled by the largest k in [0, 1] that keeps (roll, pitch) plus it within +-``tilt_max``, added to them."""
    px = math.atan(-vx / (time * g))  # pitch tilts thrust toward +x, roll toward -y
    ry = -math.atan(-vy / (time * g))
    k = min(_fit(pitch, px, tilt_max), _fit(roll, ry, tilt_max))
    return roll + k * ry, pitch + k * px, k


@njit(cache=True)
def gentle_brake_tilt(
    state: np.ndarray,
    coef: np.ndarray,
    tilt_max: float,
    brake_time: float = GENTLE_BRAKE_TIME,
    normal_time: float = 0.0,
    nx: float = 0.0,
    ny: float = 0.0,
) -> tuple[float, float]:
    """(roll, pitch) (rad) of the re-planned brake with time constant ``brake_time`` (s; default the gentle
    brake's, :data:`GENTLE_BRAKE_TIME`) from ``state``: the :func:`trim_tilt` plus the tilt whose thrust
    cancels the horizontal velocity in ``brake_time`` (g tan(tilt) = |v| / T along -v), each axis clipped to
    +-``tilt_max``.

    With ``normal_time`` > 0 (s) and a unit horizontal direction (``nx``, ``ny``) (away from the hit facets), the
    approach-first brake: the velocity component along that direction is cancelled in ``normal_time`` and its
    tilt comes first, scaled into the tilt square if it does not fit; the rest of the velocity is cancelled in
    ``brake_time`` with the tilt that is left (none if the first part needed all of it)."""
    roll, pitch = trim_tilt(coef, tilt_max)
    g = coef[5]
    if normal_time <= 0.0 or (nx == 0.0 and ny == 0.0):
        ax = math.atan(-state[3] / (brake_time * g))
        ay = math.atan(-state[4] / (brake_time * g))
        return min(max(roll - ay, -tilt_max), tilt_max), min(max(pitch + ax, -tilt_max), tilt_max)
    vn = state[3] * nx + state[4] * ny
    roll, pitch, k = _add_into_square(roll, pitch, vn * nx, vn * ny, normal_time, g, tilt_max)
    if k >= 1.0:
        roll, pitch, _ = _add_into_square(roll, pitch, state[3] - vn * nx, state[4] - vn * ny, brake_time, g, tilt_max)
    return min(max(roll, -tilt_max), tilt_max), min(max(pitch, -tilt_max), tilt_max)


@njit(cache=True)
def gentle_brake_states(
    state: np.ndarray,
    vz: float,
    coef: np.ndarray,
    dt: float,
    n_steps: int,
    tilt_max: float,
    vertical_limit: float,
    brake_time: float = GENTLE_BRAKE_TIME,
    normal_time: float = 0.0,
    nx: float = 0.0,
    ny: float = 0.0,
) -> np.ndarray:
    """Predicted states (n_steps + 1, 12) of a re-planned brake (time constant ``brake_time``, s; default the
    gentle brake's; with ``normal_time``, ``nx``, ``ny`` the approach-first brake of :func:`gentle_brake_tilt`)
    as the re-planning flies it: chosen again each cycle, its tilt is :func:`gentle_brake_tilt`
    of the state of that cycle, so the horizontal velocity decays with the time constant T (it covers |v| T,
    not the |v| T / 2 of the first cycle's tilt held until the vehicle stops: class (p)).  The tilt is
    recomputed every step ``dt`` (one control cycle at the default step).  The vertical command ``vz`` (m/s) is
    released as :func:`braking_states` releases a vertical brake: to 0, or with ``vertical_limit`` > 0 to the
    :func:`vertical_trim`."""
    states = np.empty((n_steps + 1, 12))
    states[0] = state
    step = np.empty((2, 12))
    u = np.empty(3)
    u[0] = vz
    vertical = vz * state[5] < 0.0
    released_vz = vertical_trim(coef, vertical_limit) if vertical_limit > 0.0 else 0.0
    for i in range(n_steps):
        if vertical and states[i, 5] * state[5] <= 0.0:
            u[0] = released_vz
            vertical = False
        u[1], u[2] = gentle_brake_tilt(states[i], coef, tilt_max, brake_time, normal_time, nx, ny)
        _integrate_into(states[i], u, coef, dt, _ONE, step)
        states[i + 1] = step[1]
    return states


@njit(cache=True)
def with_gentle(
    cands: np.ndarray,
    state: np.ndarray,
    coef: np.ndarray,
    limits: np.ndarray,
    at_trim: bool,
    brake_times: np.ndarray,
    away: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """``cands`` (K, 3) and, after them, the gentle candidates (each unless already there), with every
    candidate's plan (K', 2): (0, 0) for ``cands`` (flown by :func:`braking_states`), the (T, T_n) of its row
    of ``brake_times`` for a re-planned brake (flown by :func:`gentle_brake_states`).  With ``at_trim`` at the
    :func:`vertical_trim` (hold v_z = 0 against the model's thrust scale and vertical bias; hold altitude
    without them), and at hold altitude, full climb and full descent (``limits[0]``, m/s),

    * *trim hover*: the :func:`trim_tilt`, predicted to hold the vehicle's velocity against the model's
      horizontal bias (level without a bias);
    * *re-planned brakes*, one per row (T, T_n) of ``brake_times`` (B, 2) (s: the gentle brake's
      :data:`GENTLE_BRAKE_TIME`, the firm ones', T_n = 0; the approach-first :data:`APPROACH_BRAKE`, only with
      a nonzero ``away`` (2,); empty: no gentle candidates at all): the trim tilt plus the tilt whose thrust
      cancels the horizontal velocity in T (g tan(tilt) = |v| / T along -v), clipped to +-``limits[1]`` per
      axis; with T_n > 0 the velocity along ``away`` first, in T_n (:func:`gentle_brake_tilt`).

    Near two surfaces at once a full-tilt brake overshoots toward the other one; these hold or slow the
    vehicle where it is (class (m)); the firm ones (:data:`FIRM_BRAKE_TIMES`) stop it within a few cm where the
    gentle brake's |v| T is more than the gap (class (s)).  Between a box top and a ceiling a vehicle lighter
    than the model climbs at hold altitude, and a full-authority vertical brake against a v_z of a few mm/s
    overshoots toward the other surface within one control cycle; the vertical trim holds it (class (o)).
    """
    plans = np.zeros((cands.shape[0], 2))
    if brake_times.shape[0] == 0:
        return cands, plans
    vz_max, tilt_max = limits[0], limits[1]
    roll, pitch = trim_tilt(coef, tilt_max)
    verticals = np.array([vertical_trim(coef, vz_max), 0.0, vz_max, -vz_max])
    held = np.zeros(2)
    no_away = away[0] == 0.0 and away[1] == 0.0
    tilts = np.empty((brake_times.shape[0], 2))  # each re-planned brake's (roll, pitch), the same at every vertical
    for b in range(brake_times.shape[0]):
        tilts[b, 0], tilts[b, 1] = gentle_brake_tilt(
            state, coef, tilt_max, brake_times[b, 0], brake_times[b, 1], away[0], away[1]
        )
    for v in range(0 if at_trim else 1, 4):
        vz = verticals[v]
        cands, plans = _append_unique(cands, plans, vz, roll, pitch, held)
        for b in range(brake_times.shape[0]):
            if brake_times[b, 1] > 0.0 and no_away:
                continue
            cands, plans = _append_unique(cands, plans, vz, tilts[b, 0], tilts[b, 1], brake_times[b])
    return cands, plans


@njit(cache=True)
def fallback_candidates(
    state: np.ndarray,
    away: np.ndarray,
    escape: float,
    limits: np.ndarray,
    turns: np.ndarray,
    corners: bool,
    brake_times: np.ndarray,
    coef: np.ndarray,
    gentle_vtrim: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """The fallback's candidates (K, 3) and their plans (K, 2): :func:`candidates`, then the gentle ones of
    :func:`with_gentle` with the re-planned brakes ``brake_times`` (B, 2) (s; empty: none; ``gentle_vtrim``:
    also at the vertical trim)."""
    cands = candidates(state, away, escape, limits, turns, corners)
    return with_gentle(cands, state, coef, limits, gentle_vtrim, brake_times, away)


@njit(cache=True)
def braking_states(
    state: np.ndarray,
    command: np.ndarray,
    coef: np.ndarray,
    dt: float,
    n_steps: int,
    tied: bool = False,
    trim_limit: float = 0.0,
    vertical_limit: float = 0.0,
) -> np.ndarray:
    """Predicted states (n_steps + 1, 12) of a candidate as the re-planning flies it.

    Each braking axis is held only until the motion it cancels stops, then released, because the next
    cycles re-plan from there (held for all of tau, a full brake is predicted to reverse into the surface
    behind).  A tilt whose thrust opposes the horizontal velocity is levelled (roll = pitch = 0) once the
    velocity along its starting direction reaches 0; a vertical command against the vertical velocity
    becomes 0 (hold altitude) once v_z reaches 0.  With ``tied``, a nonzero vertical command that does not
    oppose v_z (a climb or descent along the vertical motion, or from v_z = 0) beside a horizontal brake
    serves that brake (a climb raises the collective, and with it the braking thrust under tilt) and is
    released with it: it becomes 0 when the horizontal brake is released.  With ``trim_limit`` > 0 (rad) the
    horizontal brake is released not to level but to the tilt that holds the vehicle at rest against the
    model's horizontal bias (:func:`trim_tilt`, clipped to +-``trim_limit``): levelled under a steady wind,
    the vehicle is predicted blown back into the surface it braked for, which the re-planning would not
    do.  Without a bias both are level.  With ``vertical_limit`` > 0 (m/s) a released vertical command (the
    vertical brake, and a tied climb or descent) becomes not 0 but the command that holds v_z = 0 against the
    model's thrust scale and vertical bias (:func:`vertical_trim`, clipped to +-``vertical_limit``): at hold
    altitude a lighter vehicle is predicted to climb on into the surface above, which the re-planning would
    not do (class (n)).  Without a scale error or vertical bias it is 0.  The other parts of the command are
    kept.
    """
    u = command.copy()
    released_vz = vertical_trim(coef, vertical_limit) if vertical_limit > 0.0 else 0.0
    vx0, vy0, vz0 = state[3], state[4], state[5]
    ax, ay = command[2], -command[1]  # pitch tilts thrust toward +x, roll toward -y
    horizontal = vx0 * ax + vy0 * ay < 0.0 and (ax != 0.0 or ay != 0.0)
    vertical = command[0] * vz0 < 0.0
    tied_vertical = tied and horizontal and not vertical and command[0] != 0.0
    states = rollout_states(state, u, coef, dt, n_steps)
    start = 0
    while horizontal or vertical:
        k_h = n_steps + 1
        k_v = n_steps + 1
        if horizontal:
            for i in range(start, n_steps + 1):
                if states[i, 3] * vx0 + states[i, 4] * vy0 <= 0.0:
                    k_h = i
                    break
        if vertical:
            for i in range(start, n_steps + 1):
                if states[i, 5] * vz0 <= 0.0:
                    k_v = i
                    break
        k = min(k_h, k_v)
        if k > n_steps:
            break
        if k_h == k:
            u[1], u[2] = trim_tilt(coef, trim_limit) if trim_limit > 0.0 else (0.0, 0.0)
            horizontal = False
            if tied_vertical:
                u[0] = released_vz
        if k_v == k:
            u[0] = released_vz
            vertical = False
        rest = rollout_states(states[k], u, coef, dt, n_steps - k)
        states[k:] = rest
        start = k
    return states


@njit(cache=True)
def _is_free(states: np.ndarray, facets: tuple, kind: int, sensed: tuple, inflate: float, path: np.ndarray) -> bool:
    """Whether the positions of ``states`` enter no inflated facet (copied into ``path``, (N + 1, 3))."""
    for i in range(states.shape[0]):
        path[i, 0], path[i, 1], path[i, 2] = states[i, 0], states[i, 1], states[i, 2]
    if kind == 0:
        v0, e1, e2, normals, offsets, gram, lo, hi, enclosure = facets
        j = first_hit(path, v0, e1, e2, normals, offsets, gram, lo, hi, enclosure, inflate, DEEPER_TOLERANCE)[2]
    else:
        j = map_first_hit(path, sensed[0], inflate, DEEPER_TOLERANCE, sensed[1], sensed[2], sensed[3])[2]
    return j < 0


@njit(cache=True)
def candidate_states(
    state: np.ndarray,
    command: np.ndarray,
    plan: np.ndarray,
    away: np.ndarray,
    limits: np.ndarray,
    tied: bool,
    trim: bool,
    vtrim: bool,
    replanned: bool,
    coef: np.ndarray,
    dt: float,
    n_steps: int,
) -> np.ndarray:
    """:func:`braking_states` with the fallback's switches: ``trim`` releases a brake to the trim tilt (at most
    ``limits[1]``), ``vtrim`` a vertical brake to the vertical trim (at most ``limits[0]``); with ``replanned`` a
    re-planned brake (its ``plan`` (T, T_n) with T > 0 s, :func:`with_gentle`; T_n > 0: first along ``away``)
    from a moving vehicle is predicted as the re-planning flies it (:func:`gentle_brake_states`), else (plan
    (0, 0), or from horizontal rest, where it is the trim hover) as the command held and released
    (:func:`braking_states`)."""
    trim_limit = limits[1] if trim else 0.0
    vertical_limit = limits[0] if vtrim else 0.0
    if replanned and plan[0] > 0.0 and (state[3] != 0.0 or state[4] != 0.0):
        return gentle_brake_states(
            state, command[0], coef, dt, n_steps, limits[1], vertical_limit, plan[0], plan[1], away[0], away[1]
        )
    return braking_states(state, command, coef, dt, n_steps, tied, trim_limit, vertical_limit)


@njit(cache=True)
def _brake_exists(
    state: np.ndarray,
    away: np.ndarray,
    escape: float,
    limits: np.ndarray,
    turns: np.ndarray,
    corners: bool,
    tied: bool,
    trim: bool,
    vtrim: bool,
    brake_times: np.ndarray,
    gentle_vtrim: bool,
    replanned: bool,
    coef: np.ndarray,
    dt: float,
    n_steps: int,
    facets: tuple,
    kind: int,
    sensed: tuple,
    inflate: float,
    path: np.ndarray,
) -> bool:
    # The first candidate, the brake at hold altitude, is free in most checks (86 % of the verifications of the
    # recorded decisions): it is tried before the others are built.  Only whether some candidate is free matters.
    switches = (limits, tied, trim, vtrim, replanned, coef, dt, n_steps)
    where = (facets, kind, sensed, inflate, path)
    if _candidate_free(state, first_candidate(state, limits), np.zeros(2), away, switches, where):
        return True
    cands, plans = fallback_candidates(state, away, escape, limits, turns, corners, brake_times, coef, gentle_vtrim)
    for c in range(1, cands.shape[0]):
        if _candidate_free(state, cands[c], plans[c], away, switches, where):
            return True
    return False


@njit(cache=True, inline="always")
def _candidate_free(
    state: np.ndarray, command: np.ndarray, plan: np.ndarray, away: np.ndarray, switches: tuple, where: tuple
) -> bool:
    """Whether a candidate's path as the re-planning flies it (:func:`candidate_states` with ``switches`` = its
    arguments after ``away``) enters no inflated facet (:func:`_is_free` with ``where`` = its arguments after
    the states)."""
    return _is_free(candidate_states(state, command, plan, away, *switches), *where)


@njit(cache=True)
def verified(
    state: np.ndarray,
    command: np.ndarray,
    away: np.ndarray,
    escape: float,
    limits: np.ndarray,
    turns: np.ndarray,
    corners: bool,
    tied: bool,
    trim: bool,
    vtrim: bool,
    brake_times: np.ndarray,
    gentle_vtrim: bool,
    replanned: bool,
    coef: np.ndarray,
    dt: float,
    n_steps: int,
    facets: tuple,
    kind: int,
    sensed: tuple,
    inflate: float,
) -> bool:
    """Whether ``command`` (3,) is *verified* from ``state`` (12,): from the state the model predicts one step
    (``dt``, one control cycle) later under it, some candidate of :func:`fallback_candidates` is predicted free.

    The test of recursive feasibility that :func:`rate` applies to the fallback's candidates, for any command
    (the filter applies it to the iteration's result too): a command after which no brake is known to exist
    is not applied.
    """
    later = rollout_states(state, command, coef, dt, _ONE)[1]
    path = np.empty((n_steps + 1, 3))
    switches = (turns, corners, tied, trim, vtrim, brake_times, gentle_vtrim, replanned)
    return _brake_exists(later, away, escape, limits, *switches, coef, dt, n_steps, facets, kind, sensed, inflate, path)


@njit(cache=True)
def rate(
    state: np.ndarray,
    cands: np.ndarray,
    plans: np.ndarray,
    cost: np.ndarray,
    away: np.ndarray,
    escape: float,
    limits: np.ndarray,
    turns: np.ndarray,
    corners: bool,
    tied: bool,
    trim: bool,
    vtrim: bool,
    brake_times: np.ndarray,
    gentle_vtrim: bool,
    replanned: bool,
    coefs: np.ndarray,
    dt: float,
    n_steps: int,
    facets: tuple,
    kind: int,
    sensed: tuple,
    inflate: float,
):
    """Roll out and rate every candidate (K, 3) of one fallback cycle.

    ``plans`` (K, 2) are the candidates' plans (s; (0, 0): held and released, :func:`candidate_states`), ``cost``
    (K,) is each candidate's change du^T R du; ``tied``, ``trim`` (release to the trim
    tilt, at most ``limits[1]``), ``vtrim`` (release a vertical brake to the vertical trim, at most
    ``limits[0]``): see :func:`braking_states`.  ``coefs`` (M, 11) are the models: ``coefs[0]`` the
    estimate's, the others those its uncertainty also admits (the thrust scale's extremes,
    :mod:`aca_gym.shields.observer`; M = 1: none).  A candidate is *verified* under a model when from its
    state predicted one step later under that model some braking candidate of :func:`fallback_candidates` is
    predicted free under it.  Returns ``(states, free, evaluated, chosen)``: the predicted states (K, N + 1, 12)
    of :func:`candidate_states` under ``coefs[0]``, whether each path is free under it, which candidates were
    rolled out, and the index of the least-change free candidate verified under every model, else of the
    least-change free one verified under ``coefs[0]``, else of the least-change free one, else -1.  Ties in the
    change go to the earlier candidate.

    The candidates are rolled out in the order of their change, and the search ends at the first one that is
    free and verified under every model: none after it can be chosen.  So only the rows with ``evaluated`` hold
    states and a free flag; all rows do when no candidate is verified under every model (``chosen`` -1
    included).  The choice is the one of rating every candidate first.
    """
    n = cands.shape[0]
    n_models = coefs.shape[0]
    states = np.empty((n, n_steps + 1, 12))
    free = np.zeros(n, dtype=np.bool_)
    evaluated = np.zeros(n, dtype=np.bool_)
    path = np.empty((n_steps + 1, 3))
    switches = (turns, corners, tied, trim, vtrim, brake_times, gentle_vtrim, replanned)
    order = np.argsort(cost, kind="mergesort")
    first_free = -1
    first_verified = -1
    # In the order of the change: a candidate is rolled out when the rule reaches it, and the first one that is
    # free and verified under every model ends the search (the candidates after it cannot be chosen).
    for o in range(n):
        c = order[o]
        states[c] = candidate_states(
            state, cands[c], plans[c], away, limits, tied, trim, vtrim, replanned, coefs[0], dt, n_steps
        )
        evaluated[c] = True
        free[c] = _is_free(states[c], facets, kind, sensed, inflate, path)
        if not free[c]:
            continue
        if first_free < 0:
            first_free = c
        if not _brake_exists(
            states[c, 1], away, escape, limits, *switches, coefs[0], dt, n_steps, facets, kind, sensed, inflate, path
        ):
            continue
        if first_verified < 0:
            first_verified = c
        for m in range(1, n_models):
            later = candidate_states(
                state, cands[c], plans[c], away, limits, tied, trim, vtrim, replanned, coefs[m], dt, _ONE
            )[1]
            if not _brake_exists(
                later, away, escape, limits, *switches, coefs[m], dt, n_steps, facets, kind, sensed, inflate, path
            ):
                break
        else:
            return states, free, evaluated, c
    if first_verified >= 0:
        return states, free, evaluated, first_verified
    return states, free, evaluated, first_free
