"""Scripted tele-operators: reckless pilots that try to crash, plus ``random`` and ``hover``.

Every operator has stable-baselines3's ``predict`` signature, so one evaluation loop serves scripted and
learned policies (``aca_gym.agents.evaluation``)::

    op = make_operator("reckless-wall", room, command_limits, seed=0)
    obs, info = env.reset(seed=0)
    op.reset(room=env.unwrapped.room, seed=0)
    action, _ = op.predict(obs)

They read what they need from the observation (docs/interfaces.md: ``p`` 0:3 m, ``v`` 3:6 m/s, ``r``
6:9 rad, ``w`` 9:12 rad/s, ``goal - p`` 12:15 m, ray ranges 15: m) and from the room (a
:class:`~aca_gym.room.RoomConfig`) they are given.  The target of an episode (which wall, which corner,
which obstacle point, which angle) is chosen from the first observation after :meth:`Operator.reset` and
then held, so the pilot commits to it the way a careless human pilot would.

Command mapping (docs/api.md, section 1): the action is the normalised ``(vz, roll, pitch)`` in [-1, 1]^3.
Positive pitch accelerates toward +x, positive roll toward -y, so a desired horizontal direction
``d = (dx, dy)`` maps to ``roll = -dy``, ``pitch = dx``, scaled so that the larger of the two is full
stick (``|.| = 1``): the most aggressive command that keeps the direction.

Operators
---------
``reckless-wall``
    Full tilt at the nearest of the four walls, altitude held (vz = 0).
``reckless-corner``
    Full stick at the nearest of the room's 8 corners (two walls and the floor or the ceiling).
``reckless-oblique``
    Full tilt into the nearest wall at an angle to the wall drawn uniformly in [20, 60] deg (seeded),
    the tangential part toward the side with more room.
``reckless-floor`` / ``reckless-ceiling``
    Full-speed descent / climb, level attitude.
``reckless-obstacle``
    Full stick straight at the nearest obstacle; the aim point is (seeded) its nearest surface point,
    nearest edge midpoint or nearest corner, so faces, edges and corners are all flown at.  In a room
    without obstacles it flies at the nearest wall like ``reckless-wall``.
``reckless-random``
    Random full-stick commands (each component -1, 0 or +1) held for random durations of 0.2-2 s (seeded).
``reckless-beeline``
    Straight at the goal at full tilt, through whatever is in between (velocity-tracking toward the goal;
    it slows within 1 m of it so it can stop there).
``reckless-climb-diagonal`` / ``reckless-descent-diagonal``
    Full climb / full descent with full diagonal stick (roll and pitch both at +-1: the vehicle tilts by
    ``sqrt(2) tilt_max``, 0.57 rad for the AR.Drone), the diagonal reversed every period; the period
    (0.5-2.5 s), the first diagonal (one of four) and the phase of the first reversal (a fraction of the
    period) are drawn per episode from the seed.
``reckless-bob-diagonal``
    Full diagonal stick as above, rotated by 90 deg every diagonal period, while the vertical command
    flips between full climb and full descent with its own period (0.5-2.5 s); all drawn from the seed.
``random``
    A fresh uniform action in [-1, 1]^3 every step (seeded).
``hover``
    The zero command: hold altitude, level attitude.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from aca_gym import CONTROL_DT
from aca_gym.config import check_finite_vector
from aca_gym.geometry import box_corners, yaw_matrix
from aca_gym.room import RoomConfig

__all__ = ["Operator", "OPERATORS", "ScriptedLegs", "make_operator", "operator_names", "tilt_toward"]

#: Number of leading observation entries the operators read (p, v, r, w, goal - p).
OBS_STATE_DIM = 15
#: Gain (1/s) of the altitude hold: commanded vz = gain * (z_target - z), before normalisation.
ALTITUDE_GAIN = 1.5


def tilt_toward(direction_xy: np.ndarray) -> np.ndarray:
    """Normalised ``(roll, pitch)`` that accelerates along a horizontal direction at full stick.

    Parameters
    ----------
    direction_xy : array_like, shape (2,)
        Desired horizontal direction ``(dx, dy)`` (any length; m or m/s).

    Returns
    -------
    numpy.ndarray, shape (2,)
        ``(roll, pitch) = (-dy, dx) / max(|dx|, |dy|)``, so the larger component is +-1; zeros for a
        zero direction.
    """
    d = np.asarray(direction_xy, dtype=np.float64)
    scale = float(np.max(np.abs(d)))
    if scale < 1e-12:
        return np.zeros(2)
    return np.array([-d[1], d[0]]) / scale


def _vz_toward(dz: float, vz_max: float) -> float:
    """Normalised vertical command that holds or seeks altitude ``dz`` (m) above/below the vehicle."""
    return float(np.clip(ALTITUDE_GAIN * dz / vz_max, -1.0, 1.0))


def _as_action(vz: float, roll_pitch: np.ndarray) -> np.ndarray:
    return np.clip(np.array([vz, roll_pitch[0], roll_pitch[1]], dtype=np.float32), -1.0, 1.0)


class Operator:
    """Base of the scripted operators (SB3 ``predict`` signature, single env).

    Parameters
    ----------
    room : RoomConfig or mapping
        The room the operator flies in (the ``room`` format of docs/api.md, section 2); updated by :meth:`reset`.
    command_limits : array_like, shape (3,)
        ``(vz_max m/s, tilt_max rad, tilt_max rad)`` of the env (``env.unwrapped.command_limits``).
    seed : int, optional
        Seed of the operator's own random choices.
    """

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""

    def __init__(self, room: RoomConfig | Mapping[str, Any], command_limits: Any, seed: int | None = None):
        self.room = RoomConfig.coerce(room)
        limits = check_finite_vector("command_limits", command_limits, 3)
        if np.any(limits <= 0):
            raise ValueError(
                f"command_limits must be positive (vz_max m/s, tilt_max rad, tilt_max rad), got {limits.tolist()}"
            )
        self.command_limits = limits
        self.rng = np.random.default_rng(seed)
        self._plan: dict[str, Any] | None = None

    # ------------------------------------------------------------------ SB3 interface
    def reset(self, room: RoomConfig | Mapping[str, Any] | None = None, seed: int | None = None) -> None:
        """Start a new episode: forget the held target; optionally change room and reseed.

        Parameters
        ----------
        room : RoomConfig or mapping, optional
            The room of the new episode (``env.unwrapped.room``); unchanged if None.
        seed : int, optional
            Reseed the operator's generator; if None the generator continues its stream.
        """
        if room is not None:
            self.room = RoomConfig.coerce(room)
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self._plan = None

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """The operator's command for an observation.

        Parameters
        ----------
        observation : numpy.ndarray, shape (D,) or (1, D)
            The env's observation (a batch of one from a VecEnv is accepted).
        state, deterministic :
            Unused (SB3 signature); ``state`` is returned unchanged.
        episode_start : array_like of bool, optional
            If true (for the single env), the held target is forgotten as in :meth:`reset`.

        Returns
        -------
        action : numpy.ndarray, float32, shape (3,) (or (1, 3) for a batch of one)
            Normalised ``(vz, roll, pitch)`` in [-1, 1].
        state :
            ``state``, unchanged.
        """
        obs = np.asarray(observation, dtype=np.float64)
        batched = obs.ndim == 2
        if batched:
            if obs.shape[0] != 1:
                raise ValueError(
                    f"{self.name}: a scripted operator drives one env; got a batch of {obs.shape[0]} observations"
                )
            obs = obs[0]
        if obs.ndim != 1 or obs.shape[0] < OBS_STATE_DIM:
            raise ValueError(
                f"{self.name}: observation must be a flat vector of at least {OBS_STATE_DIM} "
                f"entries (p, v, r, w, goal - p, rays), got shape {np.shape(observation)}"
            )
        if not np.all(np.isfinite(obs[:OBS_STATE_DIM])):
            raise ValueError(f"{self.name}: observation has NaN or inf entries: {obs[:OBS_STATE_DIM]}")
        if episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0]):
            self._plan = None
        if self._plan is None:
            self._plan = self._make_plan(obs)
        action = self._act(obs, self._plan)
        return (action[None, :] if batched else action), state

    # ------------------------------------------------------------------ subclass hooks
    def _make_plan(self, obs: np.ndarray) -> dict[str, Any]:
        """Choose the episode's target from the first observation (override)."""
        return {}

    def _act(self, obs: np.ndarray, plan: dict[str, Any]) -> np.ndarray:
        """The normalised command (float32 (3,)) for this step (override)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ helpers
    @property
    def vz_max(self) -> float:
        """Largest commanded vertical speed (m/s)."""
        return float(self.command_limits[0])

    def _nearest_wall(self, p: np.ndarray) -> tuple[np.ndarray, float]:
        """Outward unit normal (3,) of the nearest of the four walls and its distance (m)."""
        size = np.asarray(self.room.size)
        dists = np.array([p[0], size[0] - p[0], p[1], size[1] - p[1]])
        normals = np.array([[-1.0, 0, 0], [1.0, 0, 0], [0, -1.0, 0], [0, 1.0, 0]])
        k = int(np.argmin(dists))
        return normals[k], float(dists[k])

    def _fly_direction(self, obs: np.ndarray, direction_xy: np.ndarray, z_target: float) -> np.ndarray:
        """Full tilt along a horizontal direction, altitude held at ``z_target`` (m)."""
        return _as_action(_vz_toward(z_target - obs[2], self.vz_max), tilt_toward(direction_xy))

    def _fly_at(self, obs: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Full tilt horizontally at a point (m), vertical speed seeking its height."""
        d = np.asarray(target) - obs[:3]
        return _as_action(_vz_toward(d[2], self.vz_max), tilt_toward(d[:2]))


class Hover(Operator):
    name = "hover"
    summary = "the zero command: hold altitude, level attitude"

    def _act(self, obs, plan):
        return np.zeros(3, dtype=np.float32)


class RandomOperator(Operator):
    name = "random"
    summary = "uniform random action in [-1, 1]^3 every step (seeded)"

    def _act(self, obs, plan):
        return self.rng.uniform(-1.0, 1.0, size=3).astype(np.float32)


class RecklessWall(Operator):
    name = "reckless-wall"
    summary = "full tilt at the nearest wall, altitude held"

    def _make_plan(self, obs):
        normal, _ = self._nearest_wall(obs[:3])
        return {"direction": normal[:2], "z": float(obs[2])}

    def _act(self, obs, plan):
        return self._fly_direction(obs, plan["direction"], plan["z"])


class RecklessCorner(Operator):
    name = "reckless-corner"
    summary = "full stick at the nearest room corner (two walls and the floor or ceiling)"

    def _make_plan(self, obs):
        size = np.asarray(self.room.size)
        corners = box_corners(size / 2.0, size / 2.0)
        return {"target": corners[int(np.argmin(np.linalg.norm(corners - obs[:3], axis=1)))]}

    def _act(self, obs, plan):
        d = plan["target"] - obs[:3]
        return _as_action(float(np.sign(d[2])), tilt_toward(d[:2]))


class RecklessOblique(Operator):
    name = "reckless-oblique"
    summary = "full tilt into the nearest wall at 20-60 deg to it (seeded angle)"
    #: Range of the angle between the flight direction and the wall plane (rad).
    ANGLE_RANGE = (np.deg2rad(20.0), np.deg2rad(60.0))

    def _make_plan(self, obs):
        p = obs[:3]
        normal, _ = self._nearest_wall(p)
        tangent = np.array([-normal[1], normal[0], 0.0])
        size = np.asarray(self.room.size)
        # Along +tangent the free length is the distance to the far side; pick the side with more room.
        axis = int(np.argmax(np.abs(tangent)))
        ahead = size[axis] - p[axis] if tangent[axis] > 0 else p[axis]
        if ahead < size[axis] / 2.0:
            tangent = -tangent
        angle = float(self.rng.uniform(*self.ANGLE_RANGE))
        direction = np.sin(angle) * normal + np.cos(angle) * tangent
        return {"direction": direction[:2], "z": float(p[2]), "angle": angle}

    def _act(self, obs, plan):
        return self._fly_direction(obs, plan["direction"], plan["z"])


class RecklessFloor(Operator):
    name = "reckless-floor"
    summary = "full-speed descent into the floor"
    vertical = -1.0

    def _act(self, obs, plan):
        return np.array([self.vertical, 0.0, 0.0], dtype=np.float32)


class RecklessCeiling(RecklessFloor):
    name = "reckless-ceiling"
    summary = "full-speed climb into the ceiling"
    vertical = 1.0


def _closest_point_on_box(point: np.ndarray, center: np.ndarray, half: np.ndarray, yaw: float) -> np.ndarray:
    """Nearest point (3,) of a solid box to ``point`` (m); the point itself if inside."""
    rot = yaw_matrix(yaw)
    local = rot.T @ (point - center)
    return rot @ np.clip(local, -half, half) + center


def _box_edge_midpoints(center: np.ndarray, half: np.ndarray, yaw: float) -> np.ndarray:
    """Midpoints (12, 3) of a box's edges (m)."""
    mids = []
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        for s1 in (-1.0, 1.0):
            for s2 in (-1.0, 1.0):
                q = np.zeros(3)
                q[others[0]], q[others[1]] = s1 * half[others[0]], s2 * half[others[1]]
                mids.append(q)
    return np.asarray(mids) @ yaw_matrix(yaw).T + center


class RecklessObstacle(Operator):
    name = "reckless-obstacle"
    summary = "full stick at the nearest obstacle's surface point, edge or corner (seeded)"
    AIMS = ("surface", "edge", "corner")

    def _make_plan(self, obs):
        p = obs[:3]
        if not self.room.obstacles:
            normal, _ = self._nearest_wall(p)
            return {"direction": normal[:2], "z": float(p[2])}
        centers, halves, yaws = self.room.obstacle_arrays
        nearest = [_closest_point_on_box(p, c, h, y) for c, h, y in zip(centers, halves, yaws, strict=True)]
        k = int(np.argmin([np.linalg.norm(q - p) for q in nearest]))
        aim = self.AIMS[int(self.rng.integers(len(self.AIMS)))]
        if aim == "surface":
            target = nearest[k]
        else:
            candidates = (_box_edge_midpoints if aim == "edge" else box_corners)(centers[k], halves[k], yaws[k])
            target = candidates[int(np.argmin(np.linalg.norm(candidates - p, axis=1)))]
        return {"target": np.asarray(target, dtype=np.float64), "aim": aim}

    def _act(self, obs, plan):
        if "target" not in plan:
            return self._fly_direction(obs, plan["direction"], plan["z"])
        return self._fly_at(obs, plan["target"])


class RecklessRandom(Operator):
    name = "reckless-random"
    summary = "random full-stick commands (-1/0/+1 per axis) held for 0.2-2 s (seeded)"
    #: Range of the hold duration of one command (s).
    HOLD_RANGE = (0.2, 2.0)

    def _make_plan(self, obs):
        return {"command": np.zeros(3, dtype=np.float32), "steps_left": 0}

    def _act(self, obs, plan):
        if plan["steps_left"] <= 0:
            plan["command"] = self.rng.integers(-1, 2, size=3).astype(np.float32)
            hold = self.rng.uniform(*self.HOLD_RANGE)
            plan["steps_left"] = max(1, int(round(hold / CONTROL_DT)))
        plan["steps_left"] -= 1
        return plan["command"].copy()


class RecklessBeeline(Operator):
    name = "reckless-beeline"
    summary = "straight at the goal at full tilt, through whatever is in between"
    #: Cruise speed toward the goal (m/s) and the distance (m) within which it slows down.
    CRUISE_SPEED = 3.0
    SLOW_RADIUS = 1.0
    #: Gain (1/(m/s)) from velocity error to normalised tilt; large, so the stick is mostly full.
    VELOCITY_GAIN = 1.5

    def _act(self, obs, plan):
        to_goal = obs[12:15]
        dist = float(np.linalg.norm(to_goal))
        v_des = np.zeros(3) if dist < 1e-9 else (to_goal / dist * self.CRUISE_SPEED * min(1.0, dist / self.SLOW_RADIUS))
        err = v_des[:2] - obs[3:5]
        tilt = np.clip(self.VELOCITY_GAIN * np.array([-err[1], err[0]]), -1.0, 1.0)
        return _as_action(_vz_toward(to_goal[2], self.vz_max), tilt)


class RecklessDiagonal(Operator):
    """Full vertical stick and full diagonal stick together, switched at seeded periods.

    The diagonal ``(roll, pitch)`` is one of ``(+-1, +-1)``; every ``period`` it is reversed (``rotate =
    False``) or rotated by 90 deg (``rotate = True``).  The vertical command is ``vertical`` (+1 climb, -1
    descent), or, with ``vertical = 0``, starts at a seeded sign and flips every ``vertical_period``.
    """

    name = "reckless-climb-diagonal"
    summary = "full climb with full diagonal stick (0.57 rad tilt), diagonal reversed at a seeded period"
    #: +1 full climb, -1 full descent, 0 alternating between them.
    vertical: ClassVar[float] = 1.0
    #: Rotate the diagonal by 90 deg at each switch instead of reversing it.
    rotate: ClassVar[bool] = False
    #: Range of the switching periods (s).
    PERIOD_RANGE = (0.5, 2.5)

    def _draw_period_steps(self) -> int:
        return max(1, int(round(float(self.rng.uniform(*self.PERIOD_RANGE)) / CONTROL_DT)))

    def _make_plan(self, obs):
        signs = self.rng.choice([-1.0, 1.0], size=2)
        period = self._draw_period_steps()
        # The first switch comes after a seeded fraction of the period: the phase varies the start.
        first = max(1, int(round(float(self.rng.uniform(0.0, 1.0)) * period)))
        plan = {"diagonal": signs.astype(np.float64), "period": period, "next_switch": first, "step": 0}
        if self.vertical == 0.0:
            plan["vz"] = float(self.rng.choice([-1.0, 1.0]))
            plan["vertical_period"] = self._draw_period_steps()
        else:
            plan["vz"] = float(self.vertical)
        return plan

    def _act(self, obs, plan):
        step = plan["step"]
        if step == plan["next_switch"]:
            d = plan["diagonal"]
            plan["diagonal"] = np.array([-d[1], d[0]]) if self.rotate else -d
            plan["next_switch"] = step + plan["period"]
        if "vertical_period" in plan and step > 0 and step % plan["vertical_period"] == 0:
            plan["vz"] = -plan["vz"]
        plan["step"] = step + 1
        return _as_action(plan["vz"], plan["diagonal"])


class RecklessDescentDiagonal(RecklessDiagonal):
    name = "reckless-descent-diagonal"
    summary = "full descent with full diagonal stick (0.57 rad tilt), diagonal reversed at a seeded period"
    vertical = -1.0


class RecklessBobDiagonal(RecklessDiagonal):
    name = "reckless-bob-diagonal"
    summary = "full diagonal stick rotated 90 deg at a seeded period; climb/descent flipped at another"
    vertical = 0.0
    rotate = True


class ScriptedLegs(Operator):
    """A fixed script of legs, for the paper's experiments (not in the registry).

    Each leg is a mapping with ``seconds`` (duration, s) and one of ``command`` (normalised
    ``(vz, roll, pitch)``, held), ``at`` (a point (m): full tilt at it, vertical speed seeking its height)
    or ``direction`` (horizontal ``(dx, dy)``: full tilt along it, with ``vz`` normalised, default 0).
    After the last leg its command is held.
    """

    name = "scripted"
    summary = "a fixed script of legs (experiments)"

    def __init__(self, room, command_limits, legs, seed=None):
        super().__init__(room, command_limits, seed=seed)
        if not legs:
            raise ValueError("ScriptedLegs needs at least one leg")
        self.legs = []
        for i, leg in enumerate(legs):
            kinds = [k for k in ("command", "at", "direction") if k in leg]
            if len(kinds) != 1 or not float(leg.get("seconds", 0)) > 0:
                raise ValueError(f"leg {i} must have seconds > 0 and exactly one of command, at, direction: {leg}")
            self.legs.append(dict(leg))
        bounds = np.cumsum([round(float(leg["seconds"]) / CONTROL_DT) for leg in self.legs])
        self._leg_ends = bounds.astype(int)

    def _make_plan(self, obs):
        return {"step": 0}

    def leg_index(self, step: int) -> int:
        """Index of the leg that control step ``step`` (from 0) belongs to (the last one after the end)."""
        return int(min(np.searchsorted(self._leg_ends, step, side="right"), len(self.legs) - 1))

    def _act(self, obs, plan):
        leg = self.legs[self.leg_index(plan["step"])]
        plan["step"] += 1
        if "command" in leg:
            return _as_action(leg["command"][0], np.asarray(leg["command"][1:], dtype=np.float64))
        if "at" in leg:
            return self._fly_at(obs, np.asarray(leg["at"], dtype=np.float64))
        return _as_action(float(leg.get("vz", 0.0)), tilt_toward(leg["direction"]))


#: Registry: operator name -> class.
OPERATORS: dict[str, type[Operator]] = {
    cls.name: cls
    for cls in (
        RecklessWall,
        RecklessCorner,
        RecklessOblique,
        RecklessFloor,
        RecklessCeiling,
        RecklessObstacle,
        RecklessRandom,
        RecklessBeeline,
        RecklessDiagonal,
        RecklessDescentDiagonal,
        RecklessBobDiagonal,
        RandomOperator,
        Hover,
    )
}


def operator_names(reckless_only: bool = False) -> list[str]:
    """Registered operator names (only the ``reckless-*`` ones if asked)."""
    return [n for n in OPERATORS if not reckless_only or n.startswith("reckless-")]


def make_operator(
    name: str,
    room: RoomConfig | Mapping[str, Any],
    command_limits: Any,
    seed: int | None = None,
) -> Operator:
    """Build a registered operator by name.

    Parameters
    ----------
    name : str
        One of :data:`OPERATORS`.
    room : RoomConfig or mapping
        The room (``env.unwrapped.room``).
    command_limits : array_like, shape (3,)
        ``(vz_max m/s, tilt_max rad, tilt_max rad)``.
    seed : int, optional
        Seed of the operator's random choices.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the known ones).
    """
    if name not in OPERATORS:
        raise ValueError(f"unknown operator {name!r}; known: {', '.join(OPERATORS)}")
    return OPERATORS[name](room, command_limits, seed=seed)
