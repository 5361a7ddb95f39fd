"""The ACA filter of one control cycle, independent of Gymnasium.

Given the state x (12,) and the operator's command u (3,) in physical units:

1. extrapolate p̂(t) with the model (RK4, steps <= ``step``, horizon ``tau``) and search the path for the
   first hit of an inflated facet (:mod:`aca_gym.shields.collision`);
2. no hit: return u unchanged, du = 0 exactly;
   The facets are grown by r + margin (``margin_mode="inflate"``: the margin is a layer that no predicted
   path may enter, so a path that grazes it is corrected too) or by r (``"offset"``, the paper's: only c
   is increased by the margin);
3. hit at p_col with normal n (the inflated facet's, ``normal="facet"``, or the Minkowski sum's from
   the nearest point of the true surface, ``normal="surface"``, see :mod:`aca_gym.shields.collision`):
   G(t) = dp/du (the exact derivative of the rollout, or central differences), the constraint
   ``n^T (p̂(t*) + G(t*) (du - du_prev)) >= c`` i.e. ``a = G(t*)^T n``,
   ``b = c - n^T p̂(t*) + a^T du_prev`` with c = n^T p_col (+ margin in the paper's "offset" mode),
   where t* is ``tau`` (the paper's) or the
   deepest point of the path behind the hit facet (``constraint_time="deepest"``);
4. solve min du^T R du subject to every constraint so far and the command bounds (exactly,
   :mod:`aca_gym.shields.solver`), re-extrapolate under u + du and repeat, at most ``max_constraints`` times;
5. fallback (``fallback="brake"``) when the problem is infeasible, the last iterate still collides, or the
   result is not *verified* (one control cycle after it, no braking candidate is predicted free:
   :attr:`ACAFilter.verify_iterate`): the best of a small set of braking candidates, see
   :meth:`ACAFilter._fallback`.  The paper's variant
   (``fallback="last"``) applies the last iterate instead, and on an infeasible problem solves it without
   the command bounds and saturates the result (the paper has no bounds; the vehicle clamps commands).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aca_gym.config import check_finite_vector
from aca_gym.shields.collision import FacetSet
from aca_gym.shields.config import MAX_WEIGHT, SENSITIVITIES, ModelConfig, ShieldConfig
from aca_gym.shields.fallback import (
    APPROACH_BRAKE,
    FIRM_BRAKE_TIMES,
    GENTLE_BRAKE_TIME,
    SIDEWAYS,
    candidate_states,
    fallback_candidates,
    hit_directions,
    rate,
    verified,
)
from aca_gym.shields.iteration import DEEPER_TOLERANCE, NO_MAP, SHALLOW, iterate
from aca_gym.shields.model import horizon_steps, model_coefficients, rollout_positions, sensitivity_at, with_bias
from aca_gym.shields.observer import SCALE_RANGE, DisturbanceObserver
from aca_gym.shields.obstacles import ObstacleSource, read_enclosure, read_source
from aca_gym.shields.perception import MapGeometry

__all__ = ["ACAFilter", "Decision", "default_weight", "check_weight", "SENSITIVITIES", "SCALE_TOLERANCE"]

#: The hit normals of a pass-through command's verification (none: the brakes without an away direction).
NO_NORMALS = np.zeros((0, 3))
#: :meth:`ACAFilter.brake_times` per (``fallback_firm``, ``fallback_approach``), with ``fallback_gentle`` on;
#: built once, not on every decision.
_BRAKE_TIMES = {
    (firm, approach): np.array(
        [[GENTLE_BRAKE_TIME, 0.0]]
        + ([[t, 0.0] for t in FIRM_BRAKE_TIMES] if firm else [])
        + ([list(APPROACH_BRAKE)] if approach else []),
        dtype=np.float64,
    )
    for firm in (False, True)
    for approach in (False, True)
}
_NO_BRAKE_TIMES = np.zeros((0, 2))

#: The thrust scale's uncertainty (-) below which its extremes are no longer predicted (they differ from the
#: estimate by less than 1 % of the collective).
SCALE_TOLERANCE = 0.01


@dataclass
class Decision:
    """What the filter decided in one cycle (physical units)."""

    command: np.ndarray
    """u + du applied (m/s, rad, rad), float64 (3,)."""
    delta_u: np.ndarray
    """du (3,); exactly zero when nothing is predicted to collide."""
    delta_u_cost: float
    """du^T R du."""
    intervened: bool
    fallback: bool
    constraints: int
    """halfspace constraints built this cycle (0 on pass-through)."""
    active_constraints: int
    """rows (halfspaces and bounds) active at the solution."""
    time_to_collision: float
    """s, first predicted hit under the operator's own command; inf if none."""
    path: np.ndarray
    """predicted positions (N + 1, 3) (m) under the applied command."""


def default_weight(command_limits: np.ndarray) -> np.ndarray:
    """R = diag(1/vz_max^2, 1/tilt_max^2, 1/tilt_max^2): each input's full range weighs the same."""
    return np.diag(1.0 / np.asarray(command_limits, dtype=np.float64) ** 2)


def check_weight(R: object, command_limits: np.ndarray) -> np.ndarray:
    """Validate a weight: ``None`` (the default), a positive diagonal (3,) or an SPD matrix (3, 3)."""
    if R is None:
        return default_weight(command_limits)
    arr = np.asarray(R, dtype=np.float64)
    if arr.shape == (3,):
        if not np.all(np.isfinite(arr)) or np.any(arr <= 0) or np.any(arr > MAX_WEIGHT):
            raise ValueError(f"R = {arr.tolist()}: a diagonal weight must be 3 numbers in (0, {MAX_WEIGHT:g}]")
        return np.diag(arr)
    if arr.shape != (3, 3) or not np.all(np.abs(arr) <= MAX_WEIGHT) or not np.allclose(arr, arr.T):
        raise ValueError(
            f"R must be a positive diagonal (3,) or a symmetric positive-definite (3, 3) matrix with entries of at "
            f"most {MAX_WEIGHT:g}, got {arr.tolist()}"
        )
    if np.linalg.eigvalsh(arr).min() <= 0:
        raise ValueError(f"R must be positive definite (eigenvalues in (0, inf)), got {arr.tolist()}")
    return arr


class ACAFilter:
    """The per-cycle filter.

    Parameters
    ----------
    model : ModelConfig
        The prediction model's coefficients.
    config : ShieldConfig
        tau, step, margin, constraint_time, max_constraints, fallback, fd_step (R from ``weight``).
    command_limits : array_like, shape (3,)
        ``(vz_max m/s, tilt_max rad, tilt_max rad)``; commands lie in ``[-limits, limits]``.
    robot_radius : float
        Bounding sphere radius r (m); the depth of the inflation layer (see the collision module).
    weight : array_like, optional
        R, see :func:`check_weight`.
    tilt_compensation : bool, optional
        The model's structure (:mod:`aca_gym.shields.model`); default: the model config's
        ``tilt_compensation`` (absent: the paper's Eq. 13).
    sensitivities : {"forward", "central"}
        How G = dp/du is computed: the exact derivative of the RK4 rollout, integrated with it (default),
        or central differences of 6 rollouts with steps ``config.fd_step`` x limits.
    control_period : float, optional
        Time (s) between two :meth:`decide` calls.  With ``config.disturbance_observer`` it turns on the
        disturbance observer (:mod:`aca_gym.shields.observer`): each decision predicts with the model
        plus the acceleration error estimated from the states seen so far.  None: no observer.
    """

    def __init__(
        self,
        model: ModelConfig,
        config: ShieldConfig,
        command_limits: np.ndarray,
        robot_radius: float,
        weight: object = None,
        tilt_compensation: bool | None = None,
        sensitivities: str = "forward",
        control_period: float | None = None,
    ) -> None:
        limits = check_finite_vector("command_limits", command_limits, 3)
        if np.any(limits <= 0):
            raise ValueError(f"command_limits = {limits.tolist()} must be positive")
        if sensitivities not in SENSITIVITIES:
            raise ValueError(f"sensitivities = {sensitivities!r} must be one of {', '.join(SENSITIVITIES)}")
        self.sensitivities = sensitivities
        if not np.isfinite(robot_radius) or robot_radius <= 0:
            raise ValueError(f"robot_radius = {robot_radius!r} m must lie in (0, inf)")
        self.model = model
        self.config = config
        self.limits = limits
        self.robot_radius = float(robot_radius)
        #: The facets this filter expects are grown by this much (m): r + margin, or r (``margin_mode``).
        self.detection_inflate = self.robot_radius + (config.margin if config.margin_mode == "inflate" else 0.0)
        #: Facets grown by this much (m) bound what a last iterate may enter (None: no tolerance, fallback).
        self.tolerance_inflate = (
            self.robot_radius + (1.0 - SHALLOW) * config.margin
            if config.margin_mode == "inflate" and config.margin > 0
            else None
        )
        self.tolerance_facets: FacetSet | MapGeometry | None = None
        self.R = check_weight(weight, limits)
        self.L = np.linalg.cholesky(self.R)
        self.coef = model_coefficients(model, tilt_compensation)
        self.n_steps, self.dt = horizon_steps(config.tau, config.step)
        #: The disturbance observer (None: off); :attr:`coef` then carries its estimate (m/s^2).
        self.observer: DisturbanceObserver | None = None
        if config.disturbance_observer and control_period is not None:
            axes = np.array([1.0, 1.0, 1.0]) if config.observer_axes == "xyz" else np.array([0.0, 0.0, 1.0])
            self.observer = DisturbanceObserver(
                self.coef,
                control_period,
                config.observer_time_constant,
                config.step,
                axes,
                model=config.observer_model,
                scale_prior=config.observer_scale_prior,
            )
            self.coef = with_bias(self.coef, self.observer.bias)
        self.fd = config.fd_step * limits
        self.facets: FacetSet | MapGeometry = FacetSet(np.zeros((0, 3, 3)))
        self._pack_facets()
        #: The fallback's candidate set (:func:`aca_gym.shields.fallback.candidates`): the tilt square's
        #: corners of brake / away / both, and the brake turned by these angles (rad): sideways, +-90 deg.
        self.fallback_corners = True
        self.fallback_turns = SIDEWAYS
        #: Whether a fallback candidate's climb or descent beside a horizontal brake is predicted released
        #: with that brake (:func:`aca_gym.shields.fallback.braking_states` ``tied``), not held for all of tau.
        self.fallback_tied_vertical = True
        #: Whether a fallback candidate's horizontal brake is predicted released to the tilt that holds the
        #: vehicle at rest against the observer's horizontal estimate (``braking_states`` ``trim_limit``), not level.
        self.fallback_trim = True
        #: Whether a fallback candidate's vertical brake is predicted released to the command that holds v_z = 0
        #: against the observer's thrust scale and vertical bias (``braking_states`` ``vertical_limit``), not to
        #: hold altitude, under which a lighter vehicle climbs on (class (n)).
        self.fallback_vertical_trim = True
        #: Whether the fallback's candidates include the gentle ones, at hold altitude, full climb and full
        #: descent: the trim tilt (hold the velocity against the observer's horizontal estimate) and a brake that
        #: cancels the horizontal velocity in 0.5 s (:func:`aca_gym.shields.fallback.with_gentle`; class (m)).
        self.fallback_gentle = True
        #: Whether the gentle candidates also come at the vertical trim (hold v_z = 0 against the observer's
        #: thrust scale and vertical bias; :func:`aca_gym.shields.fallback.with_gentle` ``at_trim``; class (o)).
        self.fallback_gentle_vertical_trim = True
        #: Whether a gentle brake is predicted as the re-planning flies it, its tilt recomputed from the predicted
        #: velocity each cycle (the velocity decays with the 0.5 s time constant and covers |v| 0.5 s), not its
        #: first cycle's tilt held until the vehicle stops (|v| 0.25 s; class (p)).
        self.fallback_gentle_replanned = True
        #: Whether the re-planned brakes (with :attr:`fallback_gentle`) also come with the firm time constants
        #: :data:`~aca_gym.shields.fallback.FIRM_BRAKE_TIMES` (0.25 and 0.125 s): they stop the vehicle within
        #: a few cm where the gentle brake's |v| 0.5 s is more than the gap and a full-tilt brake's release
        #: carries it on toward the surface behind (class (s)).
        self.fallback_firm = True
        #: Whether the re-planned brakes (with :attr:`fallback_gentle`) also include the approach-first brake
        #: :data:`~aca_gym.shields.fallback.APPROACH_BRAKE`: the velocity toward the hit facets cancelled in
        #: 0.125 s with the tilt it needs first, the rest in 0.25 s (class (t): a grazing approach along a face,
        #: which a brake along -v cancels only as fast as the whole velocity).
        self.fallback_approach = True
        #: Whether the iteration's result (with ``fallback="brake"``) is applied only when it is *verified*:
        #: one control cycle later a braking candidate is still predicted free (else the fallback decides).
        #: The fallback's own choice has always been verified; this extends the rule to every applied command.
        self.verify_iterate = True
        #: Whether, while the observer's thrust scale is uncertain (its error left from the reset,
        #: :attr:`DisturbanceObserver.scale_uncertainty`, above :data:`SCALE_TOLERANCE`), the scale's extremes
        #: s -+ that error are predicted too: the operator's command passes only if its path is free under all
        #: three models (else the iteration linearises the first under which it hits), and a command is applied
        #: only if it is verified under all three (class (q): at a reset the estimate s = 1 knows nothing of a
        #: heavier vehicle, whose brakes are weaker).
        self.scale_extremes = True
        #: Whether, under an extreme of the thrust scale (:attr:`scale_extremes`), the operator's command also
        #: passes when its path there hits but the command is verified there (one control cycle later a
        #: braking candidate is still predicted free under that extreme).  Without it a level hover low in a
        #: room is intervened in the first second after every reset: at the lower extreme it sinks toward the
        #: floor within tau, although full climb would still catch it (the price of class (q)).
        self.extremes_pass_verified = True
        self.decisions = 0
        self.interventions = 0
        self.fallbacks = 0

    # ------------------------------------------------------------------ setup
    def set_facets(
        self,
        facets: np.ndarray,
        surface: np.ndarray | None = None,
        tolerance: np.ndarray | None = None,
        enclosure_facets: int = 0,
    ) -> None:
        """Use these facets (F, 3, 3) (m), grown by :attr:`detection_inflate`, from now on; the true
        ``surface`` facets (same order) for the Minkowski normals of ``normal="surface"``; the facets
        grown by :attr:`tolerance_inflate` for the acceptance of a last iterate (``margin_mode="inflate"``);
        and how many leading facets bound the room (``enclosure_facets``, the obstacle source's declaration:
        :class:`~aca_gym.shields.collision.FacetSet`)."""
        self.facets = FacetSet(facets, surface, enclosure_facets)
        self.tolerance_facets = (
            FacetSet(tolerance, enclosure_facets=enclosure_facets) if tolerance is not None else None
        )
        self._pack_facets()

    def set_source(self, obstacles: ObstacleSource) -> None:
        """Read an obstacle source (:mod:`aca_gym.shields.obstacles`) into :meth:`set_facets`: its facets grown
        by :attr:`detection_inflate`, the true ones, those grown by :attr:`tolerance_inflate`, and its declared
        ``enclosure_facets``.

        Raises
        ------
        ValueError
            Naming the source, if it returns anything but finite (F, 3, 3) facets, the same number at every
            inflation, or an ``enclosure_facets`` outside [0, F].
        """
        detection = read_source(obstacles, self.detection_inflate)
        count = len(detection)
        tolerance = self.tolerance_inflate
        self.set_facets(
            detection,
            read_source(obstacles, 0.0, count=count),
            read_source(obstacles, tolerance, count=count) if tolerance is not None else None,
            read_enclosure(obstacles, count),
        )

    def set_geometry(self, geometry: MapGeometry) -> None:
        """Search the hits on a sensed map from now on (:class:`~aca_gym.shields.perception.MapGeometry`, the
        one geometry seam of the sensed perception): detection at :attr:`detection_inflate`, the tolerance
        at :attr:`tolerance_inflate`, normals from the map's distance field (no true surface: the Minkowski
        normal is off), the fallback's clearance from the map."""
        self.facets = geometry
        self.tolerance_facets = geometry if self.tolerance_inflate is not None else None
        empty = np.zeros((0, 3))
        self._kind = 1
        self._map_arrays = geometry.arrays
        self._facet_arrays = (
            empty,
            empty,
            empty,
            geometry.normals,
            geometry.offsets,
            np.zeros((0, 4)),
            empty,
            empty,
            geometry.enclosure,
        )
        index = np.zeros(0, dtype=np.int64)
        self._surface_arrays = (empty, empty, empty, index, index, index)

    def _pack_facets(self) -> None:
        """The facet arrays the compiled iteration reads (detection facets, true surface), packed once."""
        f = self.facets
        self._kind = 0
        self._map_arrays = NO_MAP
        self._facet_arrays = (f.v0, f.e1, f.e2, f.normals, f.offsets, f.gram, f.lo, f.hi, f.enclosure)
        if f.surface is not None:
            self._surface_arrays = (f.s_v0, f.s_e1, f.s_e2, f.order, f.component_start, f.component)
        else:
            empty = np.zeros((0, 3))
            index = np.zeros(0, dtype=np.int64)
            self._surface_arrays = (empty, empty, empty, index, index, index)

    # ------------------------------------------------------------------ pieces
    def predict(self, state: np.ndarray, command: np.ndarray) -> np.ndarray:
        """Predicted positions (N + 1, 3) (m) at t = 0, dt, ..., tau under a constant command."""
        return rollout_positions(state, command, self.coef, self.dt, self.n_steps)

    def _hit(self, path: np.ndarray) -> tuple[int, float, int]:
        return self.facets.first_hit(path, self.detection_inflate, DEEPER_TOLERANCE)

    def sensitivity(self, state: np.ndarray, command: np.ndarray, t_idx: int) -> np.ndarray:
        """G = dp(t)/du (3, 3) at t = t_idx dt under ``command``: the exact derivative of the rollout
        (``sensitivities="forward"``) or central differences with steps ``fd_step`` x limits (``"central"``)."""
        return sensitivity_at(state, command, self.coef, self.dt, t_idx, self.sensitivities == "forward", self.fd)

    # ------------------------------------------------------------------ the cycle
    def decide(self, state: np.ndarray, command: np.ndarray) -> Decision:
        """One control cycle: the minimal change of ``command`` (3,) that keeps the predicted path free.

        Parameters
        ----------
        state : numpy.ndarray, shape (12,)
            ``[p, v, r, w]`` (m, m/s, rad, rad/s), float64.
        command : numpy.ndarray, shape (3,)
            The operator's command (m/s, rad, rad), float64, within ``[-limits, limits]``.
        """
        if self.observer is None:
            decision = self._decide(state, command)
        else:
            self.coef = with_bias(self.coef, self.observer.update(state))
            decision = self._decide(state, command)
            self.observer.applied(state, decision.command)
        return decision

    def scale_extremes_coefs(self) -> list[np.ndarray]:
        """The models at the thrust scale's extremes s -+ w (each an 11-entry coefficient vector, s kept in the
        observer's range) while the observer's uncertainty w exceeds :data:`SCALE_TOLERANCE`; else none."""
        if not self.scale_extremes or self.observer is None or self.observer.scale_uncertainty <= SCALE_TOLERANCE:
            return []
        w = self.observer.scale_uncertainty
        extremes = []
        for sign in (-1.0, 1.0):
            coef = self.coef.copy()
            coef[10] = min(max(coef[10] + sign * w, SCALE_RANGE[0]), SCALE_RANGE[1])
            extremes.append(coef)
        return extremes

    def _decide(self, state: np.ndarray, command: np.ndarray) -> Decision:
        """:meth:`decide` with the current :attr:`coef` (and, while it is uncertain, the scale's extremes)."""
        self.decisions += 1
        path = self.predict(state, command)
        k, s, j = self._hit(path)
        extremes = self.scale_extremes_coefs()
        coef = self.coef  # the model the iteration linearises: the first under which the command's path hits
        caught = self.extremes_pass_verified and self.verify_iterate
        for extreme in extremes if j < 0 else ():
            extreme_path = rollout_positions(state, command, extreme, self.dt, self.n_steps)
            k, s, j = self._hit(extreme_path)
            if j >= 0 and caught and self._verified(state, command, NO_NORMALS, extreme):
                k, s, j = -1, 0.0, -1  # caught in time under this extreme too
            if j >= 0:
                coef, path = extreme, extreme_path
                break
        if j < 0:
            return Decision(command, np.zeros(3), 0.0, False, False, 0, 0, np.inf, path)
        self.interventions += 1
        ttc = (k + s) * self.dt
        status, du, current, m, active, path, normals = iterate(
            state,
            command,
            coef,
            self.dt,
            self.n_steps,
            self.sensitivities == "forward",
            self.fd,
            self._facet_arrays,
            self._surface_arrays,
            self.config.normal == "surface" and self.facets.surface is not None,
            self.detection_inflate,
            self.L,
            self.limits,
            self.config.max_constraints,
            self.config.margin,
            self.config.margin_mode == "offset",
            self.config.constraint_time == "deepest",
            self.config.fallback == "last",
            path,
            k,
            s,
            j,
            self._kind,
            self._map_arrays,
            self.verify_iterate and self.config.fallback == "brake",
            *self._fallback_switches(),
        )
        if self.config.fallback == "last" and status != 2:
            return self._decision(command, current, False, m, active, ttc, path)
        accepted = status == 0 or (
            status == 1 and self._within_tolerance(path) and self._verified(state, current, normals, coef)
        )
        if accepted and extremes:
            others = [model for model in [self.coef, *extremes] if model is not coef]
            accepted = all(self._verified(state, current, normals, model) for model in others)
        if accepted:
            if coef is not self.coef:  # report the estimate's path
                path = rollout_positions(state, current, self.coef, self.dt, self.n_steps)
            return self._decision(command, current, False, m, active, ttc, path)
        self.fallbacks += 1
        models = np.stack([self.coef, *extremes])
        current, path = self._fallback(state, command, current if status == 1 else None, list(normals), models)
        return self._decision(command, current, True, m, active, ttc, path)

    def accepts(self, path: np.ndarray) -> bool:
        """Whether a predicted path may be applied: free, or (see :meth:`_within_tolerance`) nearly so."""
        return self._hit(path)[2] < 0 or self._within_tolerance(path)

    def _within_tolerance(self, path: np.ndarray) -> bool:
        """Whether a path that still hits stays out of the facets grown by :attr:`tolerance_inflate`
        (r + 80% of the margin; "inflate" mode): it enters the margin layer by at most 20% of its depth,
        and the last iterate is applied instead of the fallback (the layer is a reserve, r is untouched)."""
        if self.tolerance_facets is None:
            return False
        # A start inside the tolerance layer counts however the path moves (no creeping deeper cycle by cycle).
        return self.tolerance_facets.first_hit(path, self.tolerance_inflate, -np.inf)[2] < 0

    def _decision(
        self,
        command: np.ndarray,
        applied: np.ndarray,
        fallback: bool,
        constraints: int,
        active: int,
        ttc: float,
        path: np.ndarray,
    ) -> Decision:
        du = applied - command
        return Decision(applied, du, float(du @ self.R @ du), True, fallback, constraints, active, ttc, path)

    # ------------------------------------------------------------------ fallback
    def _hit_directions(self, normals: list[np.ndarray] | np.ndarray) -> tuple[np.ndarray, float]:
        """From the hit normals: the unit horizontal direction away from the hit facets (the horizontal part
        of the sum of the normals; zero if none), and the full vertical speed (m/s) away from a floor or
        ceiling when the sum faces mostly up or down (0: none); :func:`aca_gym.shields.fallback.hit_directions`."""
        array = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
        return hit_directions(np.ascontiguousarray(array), float(self.limits[0]))

    def brake_candidates(self, state: np.ndarray, normals: list[np.ndarray]) -> list[np.ndarray]:
        """Commands that brake or escape: the horizontal choices x the vertical ones, each distinct command once.

        Horizontal: full tilt against the horizontal velocity, full tilt away from the hit facets (the
        horizontal part of the sum of their normals), both (the sum of the two unit directions), level; the
        brake turned by :attr:`fallback_turns` (default sideways, +-90 deg: slide past an edge that cannot
        be braked for); and with :attr:`fallback_corners` the tilt square's corner in the quadrant of each of
        the first three (full stick on both axes: the most thrust along an oblique direction).  A direction
        ``d`` maps to pitch = tilt_max d_x / |d|_inf, roll = -tilt_max d_y / |d|_inf (pitch tilts thrust
        toward +x, roll toward -y; the larger component at full stick).  Vertical: 0 (hold altitude); full
        speed against any vertical velocity (no dead band: a slow drift toward a ceiling or floor is braked
        at full authority too); full speed along the hit normals when they face mostly up or down (away from
        a floor or a ceiling); and always both full climb and full descent, so that the choice does not hang
        on the sign of a vertical velocity at the noise level.  See
        :func:`aca_gym.shields.fallback.candidates`; with :attr:`fallback_gentle` also the gentle ones
        (:func:`aca_gym.shields.fallback.with_gentle`).
        """
        return list(self.brake_plans(state, normals)[0])

    def brake_plans(self, state: np.ndarray, normals: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`brake_candidates` (K, 3) and how each is predicted to be flown: its plan (K, 2) (s; (0, 0) held
        and released by :func:`aca_gym.shields.fallback.braking_states`, (T, T_n) with T > 0 a re-planned brake
        with those time constants, :func:`aca_gym.shields.fallback.gentle_brake_states`)."""
        away, escape = self._hit_directions(normals)
        return self._candidates(np.asarray(state, dtype=np.float64), away, escape)

    def brake_times(self) -> np.ndarray:
        """The re-planned brakes among the fallback's candidates, (B, 2): their (tangential, normal) time
        constants (s; normal 0: one time constant for the whole velocity): the gentle brake's with
        :attr:`fallback_gentle`, and with it the firm ones with :attr:`fallback_firm` and the approach-first one
        with :attr:`fallback_approach`; (0, 2) without :attr:`fallback_gentle`.  The array is shared by every
        filter: read it, do not write it."""
        if not self.fallback_gentle:
            return _NO_BRAKE_TIMES
        return _BRAKE_TIMES[bool(self.fallback_firm), bool(self.fallback_approach)]

    def _candidates(self, state: np.ndarray, away: np.ndarray, escape: float) -> tuple[np.ndarray, np.ndarray]:
        """:func:`aca_gym.shields.fallback.fallback_candidates` with this filter's switches: the candidates (K, 3)
        and their plans (K, 2)."""
        return fallback_candidates(
            state,
            away,
            escape,
            self.limits,
            self.fallback_turns,
            self.fallback_corners,
            self.brake_times(),
            self.coef,
            self.fallback_gentle_vertical_trim,
        )

    def _predict_braking(
        self, state: np.ndarray, command: np.ndarray, plan: np.ndarray | None = None, away: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Predicted states (N + 1, 12) of a fallback candidate as the re-planning flies it, and its positions.

        Each braking axis is held only until the motion it cancels stops, then released (tilt levelled or
        trimmed, vertical command 0 or its trim), because the next cycles re-plan from there: held for all of
        tau, a full brake would be predicted to reverse into the surface behind it.  A re-planned brake (its
        ``plan`` of :meth:`brake_plans`; default (0, 0): held) has its tilt recomputed from the predicted
        velocity each cycle (an approach-first one along ``away``, the unit horizontal direction away from the
        hit facets).  See :func:`aca_gym.shields.fallback.candidate_states`.
        """
        command = np.asarray(command, dtype=np.float64)
        switches = (
            self.fallback_tied_vertical,
            self.fallback_trim,
            self.fallback_vertical_trim,
            self.fallback_gentle_replanned,
        )
        plan = np.zeros(2) if plan is None else np.asarray(plan, dtype=np.float64)
        away = np.zeros(2) if away is None else np.asarray(away, dtype=np.float64)
        states = candidate_states(state, command, plan, away, self.limits, *switches, self.coef, self.dt, self.n_steps)
        return states, np.ascontiguousarray(states[:, :3])

    def _verified(
        self, state: np.ndarray, command: np.ndarray, normals: np.ndarray, coef: np.ndarray | None = None
    ) -> bool:
        """Whether ``command`` may be applied by the rule of recursive feasibility under the model ``coef``
        (default :attr:`coef`; :func:`aca_gym.shields.fallback.verified`; always, with :attr:`verify_iterate` off)."""
        if not self.verify_iterate:
            return True
        away, escape = self._hit_directions(list(normals))
        return verified(state, command, away, escape, *self._braking_context(self.coef if coef is None else coef))

    def _fallback_switches(self) -> tuple:
        """The candidate switches of the compiled fallback calls, in their order: ``turns``, ``corners``,
        ``tied``, ``trim``, ``vtrim``, ``brake_times`` (:meth:`brake_times`), ``gentle_vtrim``,
        ``gentle_replanned`` (the ``fallback_*`` attributes)."""
        return (
            self.fallback_turns,
            self.fallback_corners,
            self.fallback_tied_vertical,
            self.fallback_trim,
            self.fallback_vertical_trim,
            self.brake_times(),
            self.fallback_gentle_vertical_trim,
            self.fallback_gentle_replanned,
        )

    def _braking_context(self, coef: np.ndarray) -> tuple:
        """The arguments after ``(..., away, escape)`` of the compiled fallback calls (``verified``: ``coef`` one
        model (11,); ``rate``: a stack of them (M, 11)): the limits, the candidate switches, the model(s) and
        the steps, and where the hits are searched."""
        return (
            self.limits,
            *self._fallback_switches(),
            coef,
            self.dt,
            self.n_steps,
            self._facet_arrays,
            self._kind,
            self._map_arrays,
            self.detection_inflate,
        )

    def _brake_exists(self, state: np.ndarray, normals: list[np.ndarray]) -> bool:
        """Whether some braking candidate from ``state`` is predicted free (a path that enters no inflated facet)."""
        away, escape = self._hit_directions(normals)
        cands, plans = self._candidates(np.asarray(state, dtype=np.float64), away, escape)
        return any(
            self._hit(self._predict_braking(state, c, plan, away)[1])[2] < 0
            for c, plan in zip(cands, plans, strict=True)
        )

    def _fallback(
        self,
        state: np.ndarray,
        command: np.ndarray,
        last: np.ndarray | None,
        normals: list[np.ndarray],
        models: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """A verified braking command, else the safest one.

        ``models`` (M, 11): the models a candidate must be free and verified under (default: :attr:`coef`
        alone; while the thrust scale is uncertain, its extremes too); the predicted paths are the first's.

        Candidates: :meth:`brake_plans` and the last iterate u + du (when the problem was feasible), each
        predicted by :meth:`_predict_braking` as it is flown.  Applied is, in this order of preference:

        1. the least change (du^T R du) among the *verified* candidates: the predicted path is free, and
           from the state predicted one control cycle later a braking candidate is still predicted free
           (recursive feasibility: no command is applied after which no brake is known to exist);
        2. the least change among the free candidates;
        3. the candidate whose predicted path keeps the largest exact clearance from the true surface
           (ties: the smaller change).

        Ties in the change go to the earlier candidate.  The rollouts and the first two rules run in one
        compiled call (:func:`aca_gym.shields.fallback.rate`).
        """
        away, escape = self._hit_directions(normals)
        cands, plans = self._candidates(state, away, escape)
        if last is not None:
            cands = np.concatenate([cands, np.asarray(last, dtype=np.float64)[None, :]], axis=0)
            plans = np.concatenate([plans, np.zeros((1, 2))], axis=0)
        cost = np.array([float(du @ self.R @ du) for du in cands - command])
        models = self.coef[None, :] if models is None else models
        states, _free, _evaluated, chosen = rate(
            state, cands, plans, cost, away, escape, *self._braking_context(models)
        )
        if chosen < 0:  # nothing free, all rolled out: the largest clearance, then the smaller change, the earlier
            clearance = [self.facets.clearance(np.ascontiguousarray(states[c, :, :3])) for c in range(len(cands))]
            chosen = min(range(len(cands)), key=lambda c: (-clearance[c], cost[c], c))
        return cands[chosen].copy(), np.ascontiguousarray(states[chosen, :, :3])
