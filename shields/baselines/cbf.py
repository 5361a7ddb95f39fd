"""``cbf``: a control-barrier-function QP, the minimal change of the command that keeps a distance barrier.

Barrier, per nearby obstacle ``i`` (the nearest point ``q_i`` of each solid obstacle, i.e. connected
component of the true facets, and each plane of the room): ``h_i(p) = sd_i(p) - r - margin`` with ``sd_i`` the
signed distance (m) and ``n_i = grad sd_i`` (unit, from ``q_i`` toward ``p``).  The condition
``h_dot >= -alpha h`` (``cbf_alpha``) does not contain the command: the command reaches the position through
the acceleration (relative degree 2), so it is enforced as a second-order barrier::

    psi_i = h_dot_i + alpha h_i,      psi_dot_i >= -alpha2 psi_i                  (cbf_alpha2)
    n_i^T (f + B (u + du)) + (alpha + alpha2) n_i^T v + alpha alpha2 h_i >= 0     (one halfspace on du)

on a double integrator with this vehicle's steady-state input gains, from the identified model:
``a = f + B u`` with ``f = (-k_drag v_x, -k_drag v_y, -k_p1 v_z)``, ``a_x = g u3`` (pitch), ``a_y = -g u2``
(roll), ``a_z = k_p1 u1``.  The curvature term ``v^T (d n / d p) v`` of ``h_ddot`` is dropped: it is >= 0
outside a convex obstacle, so dropping it is conservative.  The obstacles nearer than ``cbf_range`` (at
most ``cbf_max_constraints``, nearest first) each give one halfspace; the command bounds hold too.
``min du^T R du`` over them is the project's exact QP (:mod:`aca_gym.shields.solver`).  du = 0 exactly
when the command already satisfies every halfspace; an infeasible problem applies the brake
(:func:`~aca_gym.shields.baselines.common.brake_command`), reported as ``fallback``.

Why the double integrator and not the identified model: from the tilt commands to the position the model
has relative degree 4 (the attitude is a second-order loop), so a barrier on it needs a fourth-order cascade
whose rates compete with the attitude loop's (about 10 rad/s) and whose halfspace is dominated by the
attitude rates; the double integrator is the form in which CBF filters for multirotors are usually compared.
The attitude lag it ignores (about 0.15 s) is what ``margin`` and the rates must absorb (docs/shield.md).
"""

from __future__ import annotations

import numpy as np

from aca_gym.shields.baselines.common import BaselineFilter, brake_command
from aca_gym.shields.collision import closest_point_on_triangle
from aca_gym.shields.filter import Decision
from aca_gym.shields.solver import InfeasibleError, solve_min_change_unchecked

__all__ = ["CBFFilter"]

_TINY = 1e-9


class CBFFilter(BaselineFilter):
    """The ``cbf`` baseline (module docstring); settings ``cbf_alpha``, ``cbf_alpha2`` (1/s), ``cbf_range``
    (m), ``cbf_max_constraints`` and ``margin`` (m)."""

    def set_facets(
        self,
        facets: np.ndarray,
        surface: np.ndarray | None = None,
        tolerance: np.ndarray | None = None,
        enclosure_facets: int = 0,
    ) -> None:
        """As :meth:`ACAFilter.set_facets` (``surface``, the true facets, is required here)."""
        if surface is None and len(facets):
            raise ValueError("the cbf baseline needs the true surface facets (set_facets(..., surface=...))")
        super().set_facets(facets, surface, tolerance, enclosure_facets)
        fs = self.facets
        if len(fs) == 0:
            self._planes = np.zeros((0, 4))
            self._solid = np.zeros(0, dtype=np.int64)
            return
        # The room's planes once each (its triangles come in coplanar pairs): (n, offset of the true plane).
        planes = {}
        for f in np.flatnonzero(fs.enclosure):
            n = fs.normals[f]
            key = (*np.round(n, 9), round(float(n @ fs.s_v0[f]), 9))
            planes.setdefault(key, np.append(n, n @ fs.s_v0[f]))
        self._planes = np.array(list(planes.values())).reshape(-1, 4)
        self._solid = np.flatnonzero(~fs.enclosure)
        self._B = np.array([[0.0, 0.0, self.coef[5]], [0.0, -self.coef[5], 0.0], [self.coef[1], 0.0, 0.0]])

    def barriers(self, p: np.ndarray) -> list[tuple[float, np.ndarray]]:
        """(signed distance sd (m), unit gradient n) of every obstacle with sd - r < ``cbf_range``, nearest first."""
        fs = self.facets
        reach = self.config.cbf_range + self.robot_radius
        out: list[tuple[float, np.ndarray]] = []
        for row in self._planes:
            sd = float(row[:3] @ p - row[3])
            if sd < reach:
                out.append((sd, row[:3].copy()))
        if self._solid.size:
            lo, hi = fs.s_lo[self._solid], fs.s_hi[self._solid]
            gap = np.maximum(np.maximum(lo - p, p - hi), 0.0)
            near = self._solid[np.einsum("ij,ij->i", gap, gap) < reach * reach]
            best: dict[int, tuple[float, int, np.ndarray]] = {}
            for f in near:
                q = closest_point_on_triangle(p, fs.s_v0[f], fs.s_e1[f], fs.s_e2[f])
                d = float(np.linalg.norm(p - q))
                c = int(fs.component[f])
                if c not in best or d < best[c][0]:
                    best[c] = (d, f, q)
            for d, f, q in best.values():
                inside = float((p - q) @ fs.normals[f]) < 0.0
                if d > _TINY:
                    n = (p - q) / d * (-1.0 if inside else 1.0)
                else:
                    n = fs.normals[f].copy()
                sd = -d if inside else d
                if sd < reach:
                    out.append((sd, n))
        out.sort(key=lambda item: item[0])
        return out[: self.config.cbf_max_constraints]

    def halfspaces(self, state: np.ndarray, command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The barrier constraints ``A du >= b`` (m, 3) and (m,) at ``command`` (module docstring)."""
        cfg = self.config
        p, v = state[:3], state[3:6]
        f = np.array([-self.coef[0] * v[0], -self.coef[0] * v[1], -self.coef[1] * v[2]])
        accel = f + self._B @ command
        a1, a2 = cfg.cbf_alpha, cfg.cbf_alpha2
        rows, rhs = [], []
        for sd, n in self.barriers(np.asarray(p, dtype=np.float64)):
            h = sd - self.robot_radius - cfg.margin
            rows.append(self._B.T @ n)
            rhs.append(-(float(n @ accel) + (a1 + a2) * float(n @ v) + a1 * a2 * h))
        return np.array(rows, dtype=np.float64).reshape(-1, 3), np.array(rhs, dtype=np.float64)

    def decide(self, state: np.ndarray, command: np.ndarray) -> Decision:
        """The least du (in R) that satisfies every barrier halfspace and the command bounds."""
        ttc, path = self.time_to_collision(state, command)
        A, b = self.halfspaces(state, command)
        if b.size == 0 or np.all(b <= 0.0):
            return self.decision(state, command, None, ttc, path, constraints=int(b.size))
        try:
            du, active = solve_min_change_unchecked(
                np.ascontiguousarray(A), b, self.L, -self.limits - command, self.limits - command
            )
        except InfeasibleError:
            brake = brake_command(state, self.limits, self.config.stop_speed)
            return self.decision(state, command, brake, ttc, path, fallback=True, constraints=int(b.size))
        return self.decision(state, command, command + du, ttc, path, constraints=int(b.size), active=active)
