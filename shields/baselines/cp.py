"""``cp``: PX4-style collision prevention, on this vehicle's (vz, roll, pitch) commands.

PX4's Collision Prevention (position mode) limits the *velocity setpoint* with a map of range bins around the
vehicle.  The facts carried over (PX4 user guide, "Collision Prevention"; ``CollisionPrevention.cpp``):

* range bins: ``cp_bins`` horizontal directions (PX4: 72 of 5 deg) plus, here, straight up and down;
* per bin, the distance that may still be flown is ``stop = max(0, d - cp_dist - v_par cp_delay)``
  (``CP_DIST``, ``CP_DELAY``; ``v_par`` = the current velocity's component toward the bin, >= 0), and the
  speed toward it is capped at ``min(cp_position_gain stop, sqrt(2 cp_accel stop))`` (``MPC_XY_P``, the
  stopping speed under the deceleration ``MPC_ACC_HOR``);
* the setpoint keeps its direction and is scaled down until its component toward every bin in front of it
  (``cos > 0.01``) respects that bin's cap; a bin without data (nothing within ``cp_range``) in the
  setpoint's direction blocks it unless ``cp_go_no_data`` (``CP_GO_NO_DATA``);
* guidance (``CP_GUIDE_ANG``): the setpoint's direction may turn by up to ``cp_guide_angle`` toward the bin
  of least cost ``0.5 cp_dist |bin offset| - mean(d of it and its 2 neighbours) - d``; here only while the
  setpoint is being limited, so that the filter passes commands through in free space as the others do.

Distances ``d`` (m) come from the env's geometry: rays from the vehicle's centre along each bin direction to
the facets grown by r (+ margin), i.e. how far the bounding sphere can move that way (0 inside the layer).

Mapping to this vehicle.  The command's velocity setpoint is its steady state under the model:
``vz_sp = u1`` and, horizontally, the speed at which drag balances the commanded tilt's acceleration,
``|v_sp| = g tan(tilt) / k_drag`` (``g sin(tilt)`` for the paper's Eq. 13), along the tilt's direction.
When the limited setpoint ``v_lim`` differs from it, the command becomes: ``u1 = vz_lim``; the tilt
``atan(|a| / g)`` along ``a = k_drag v_lim + cp_velocity_gain (v_lim - v)`` (feed-forward of the steady
state plus a P law on the velocity error), each of roll and pitch clipped to tilt_max.  Unlimited axes keep
the operator's command.
"""

from __future__ import annotations

import math

import numpy as np

from aca_gym.shields.baselines.common import BaselineFilter
from aca_gym.shields.filter import Decision

__all__ = ["CPFilter", "ray_distances", "bin_directions"]

_MIN_DRAG = 1e-3  # 1/s: floor of k_drag in the steady-state speed
_EPS = 1e-9


def bin_directions(n_bins: int) -> np.ndarray:
    """Unit directions (n_bins + 2, 3): ``n_bins`` horizontal ones from +x counter-clockwise, then up, down."""
    angles = np.arange(n_bins) * (2.0 * math.pi / n_bins)
    horizontal = np.stack([np.cos(angles), np.sin(angles), np.zeros(n_bins)], axis=1)
    return np.vstack([horizontal, [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]])


def ray_distances(
    origin: np.ndarray, directions: np.ndarray, v0: np.ndarray, e1: np.ndarray, e2: np.ndarray, behind: float
) -> np.ndarray:
    """Distance (m) along each ray to the first front-facing triangle it crosses (inf if none).

    A crossing up to ``behind`` (m) behind the origin counts as 0 (the origin lies inside that facet's layer).

    Parameters
    ----------
    origin : numpy.ndarray, shape (3,)
    directions : numpy.ndarray, shape (B, 3)
        Unit ray directions.
    v0, e1, e2 : numpy.ndarray, shape (F, 3)
        Triangles ``(v0, v0 + e1, v0 + e2)``, normals ``e1 x e2`` into free space.
    behind : float
        Depth (m) of the layer behind a facet within which the origin still counts as in front.
    """
    if v0.shape[0] == 0:
        return np.full(directions.shape[0], np.inf)
    pvec = np.cross(directions[:, None, :], e2[None, :, :])  # (B, F, 3)
    det = np.einsum("fi,bfi->bf", e1, pvec)  # > 0: the ray meets the facet's front
    front = det > _EPS
    inv = np.where(front, 1.0 / np.where(front, det, 1.0), 0.0)
    tvec = origin[None, :] - v0  # (F, 3)
    u = np.einsum("fi,bfi->bf", tvec, pvec) * inv
    qvec = np.cross(tvec, e1)  # (F, 3)
    v = directions @ qvec.T * inv
    t = (e2 * qvec).sum(axis=1)[None, :] * inv
    hit = front & (u >= -1e-9) & (v >= -1e-9) & (u + v <= 1.0 + 1e-9) & (t >= -behind)
    return np.where(hit, np.maximum(t, 0.0), np.inf).min(axis=1)


class CPFilter(BaselineFilter):
    """The ``cp`` baseline (module docstring); settings ``cp_*`` of the config."""

    def set_facets(
        self,
        facets: np.ndarray,
        surface: np.ndarray | None = None,
        tolerance: np.ndarray | None = None,
        enclosure_facets: int = 0,
    ) -> None:
        """As :meth:`ACAFilter.set_facets`; also keeps the grown facets' edges for the range bins."""
        super().set_facets(facets, surface, tolerance, enclosure_facets)
        self._directions = bin_directions(self.config.cp_bins)
        self._v0 = self.facets.v0
        self._e1 = self.facets.e1
        self._e2 = self.facets.e2

    # ------------------------------------------------------------------ pieces
    def distances(self, state: np.ndarray) -> np.ndarray:
        """Range of every bin (cp_bins + 2,) (m): free distance of the centre, inf beyond ``cp_range``."""
        d = ray_distances(
            np.asarray(state[:3], dtype=np.float64),
            self._directions,
            self._v0,
            self._e1,
            self._e2,
            self.detection_inflate,
        )
        return np.where(d <= self.config.cp_range, d, np.inf)

    def _compensated(self) -> bool:
        return self.coef.shape[0] > 6 and self.coef[6] != 0.0

    def velocity_setpoint(self, command: np.ndarray) -> np.ndarray:
        """The steady-state velocity (3,) (m/s) of a command (module docstring)."""
        roll, pitch = float(command[1]), float(command[2])
        tilt = math.hypot(roll, pitch)
        if tilt < _EPS:
            return np.array([0.0, 0.0, float(command[0])])
        g, k_drag = float(self.coef[5]), max(float(self.coef[0]), _MIN_DRAG)
        accel = g * (math.tan(tilt) if self._compensated() else math.sin(tilt))
        speed = accel / k_drag
        return np.array([speed * pitch / tilt, -speed * roll / tilt, float(command[0])])

    def _caps(self, velocity: np.ndarray, dist: np.ndarray) -> np.ndarray:
        """Speed cap (m/s) toward each bin; inf for bins without data."""
        cfg = self.config
        v_par = np.maximum(0.0, self._directions @ velocity)
        stop = np.maximum(0.0, dist - cfg.cp_dist - v_par * cfg.cp_delay)
        with np.errstate(invalid="ignore"):
            caps = np.minimum(cfg.cp_position_gain * stop, np.sqrt(2.0 * cfg.cp_accel * stop))
        return np.where(np.isfinite(dist), caps, np.inf)

    def _limit_horizontal(self, sp: np.ndarray, caps: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, int]:
        """The limited horizontal setpoint (2,) and the number of bins that cap it."""
        cfg = self.config
        n = cfg.cp_bins
        speed = float(np.hypot(sp[0], sp[1]))
        if speed < _EPS:
            return sp[:2].copy(), 0
        direction = sp[:2] / speed

        def scaled(u: np.ndarray) -> tuple[float, int]:
            cos = self._directions[:n, :2] @ u
            ahead = cos > 0.01
            allowed = speed
            blocked = 0
            if np.any(ahead):
                limits = caps[:n][ahead] / cos[ahead]
                blocked = int(np.count_nonzero(limits < speed))
                allowed = min(speed, float(limits.min()))
            index = int(round(math.atan2(u[1], u[0]) / (2.0 * math.pi / n))) % n
            if not np.isfinite(dist[index]) and not cfg.cp_go_no_data:
                return 0.0, blocked + 1
            return allowed, blocked

        allowed, blocked = scaled(direction)
        if blocked and cfg.cp_guide_angle > 0.0:
            direction, allowed, blocked = self._guided(direction, speed, dist, scaled, allowed, blocked)
        return direction * allowed, blocked

    def _guided(self, direction, speed, dist, scaled, allowed, blocked):
        """PX4's guidance: the bin of least cost within +-cp_guide_angle of the setpoint's."""
        cfg = self.config
        n = cfg.cp_bins
        width = 2.0 * math.pi / n
        index = int(round(math.atan2(direction[1], direction[0]) / width)) % n
        reach = int(math.floor(cfg.cp_guide_angle / width + 1e-9))
        filled = np.where(np.isfinite(dist[:n]), dist[:n], cfg.cp_dist)
        best, best_cost = index, np.inf
        for offset in range(-reach, reach + 1):
            i = (index + offset) % n
            if not np.isfinite(dist[i]):
                continue
            mean = (filled[(i - 1) % n] + filled[i] + filled[(i + 1) % n]) / 3.0
            cost = 0.5 * cfg.cp_dist * abs(offset) - mean - dist[i]
            if cost < best_cost:
                best, best_cost = i, cost
        if best == index:
            return direction, allowed, blocked
        turned = self._directions[best, :2].copy()
        new_allowed, new_blocked = scaled(turned)
        return turned, new_allowed, max(new_blocked, 1)

    def _limit_vertical(self, vz: float, caps: np.ndarray) -> float:
        n = self.config.cp_bins
        cap = caps[n] if vz > 0.0 else caps[n + 1]
        return float(np.clip(vz, -cap, cap))

    def _tilt_for(self, state: np.ndarray, v_lim: np.ndarray) -> tuple[float, float]:
        """(roll, pitch) (rad) that tracks the horizontal velocity ``v_lim`` (module docstring)."""
        k_drag = max(float(self.coef[0]), 0.0)
        a = k_drag * v_lim + self.config.cp_velocity_gain * (v_lim - state[3:5])
        norm = float(np.hypot(a[0], a[1]))
        if norm < _EPS:
            return 0.0, 0.0
        tilt = math.atan(norm / float(self.coef[5]))
        roll = float(np.clip(-tilt * a[1] / norm, -self.limits[1], self.limits[1]))
        pitch = float(np.clip(tilt * a[0] / norm, -self.limits[2], self.limits[2]))
        return roll, pitch

    # ------------------------------------------------------------------ the cycle
    def decide(self, state: np.ndarray, command: np.ndarray) -> Decision:
        """Limit the command's velocity setpoint by the range bins; map a limited one back to a command."""
        ttc, path = self.time_to_collision(state, command)
        dist = self.distances(state)
        caps = self._caps(np.asarray(state[3:6], dtype=np.float64), dist)
        sp = self.velocity_setpoint(command)
        horizontal, blocked = self._limit_horizontal(sp, caps, dist)
        vz = self._limit_vertical(float(sp[2]), caps)
        applied = command.copy()
        limited = 0
        if blocked:
            applied[1], applied[2] = self._tilt_for(state, horizontal)
            limited += blocked
        if vz != sp[2]:
            applied[0] = vz
            limited += 1
        if not limited:
            return self.decision(state, command, None, ttc, path)
        return self.decision(state, command, applied, ttc, path, constraints=limited, active=int(limited > 0))
