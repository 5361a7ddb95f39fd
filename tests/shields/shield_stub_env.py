"""A tiny env that provides the shield's protocol without PyBullet, for the shield's unit tests.

The plant is the shield's own model equations (docs/shield.md, "The model") with their own "true"
coefficients, which the tests can make differ from the shield's, integrated with RK4 at 1/250 s inside each
0.02 s control step.
A collision is the bounding sphere touching a surface, checked exactly (``RoomConfig.clearance``) at every
substep.  Observation: ``[p, v, r, w, goal - p]`` (float32, 15).  Action: normalised ``(vz, roll, pitch)``.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from aca_gym.room import RoomConfig
from aca_gym.shield_config import ModelConfig
from aca_gym.shields.model import rollout_states

#: The stub plant's coefficients (the tests' "truth"); close to the default vehicle's.
TRUE_MODEL = ModelConfig(vehicle="stub", k_drag=0.35, k_p1=3.0, k_p2=120.0, k_p3=8.0, k_d=16.0)


class StubRoomEnv(gymnasium.Env):
    """A point-mass-with-attitude quadrotor in a box room, exposing the shield protocol."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        room: dict | RoomConfig | None = None,
        plant: ModelConfig = TRUE_MODEL,
        command_limits: tuple[float, float, float] = (1.0, 0.4, 0.4),
        robot_radius: float = 0.3,
        terminate_on_collision: bool = True,
        substeps: int = 5,
    ) -> None:
        self.room = RoomConfig.coerce(room or {"size": [6.0, 5.0, 3.0]})
        self.plant = plant
        self._coef = np.array(plant.coefficients)
        self.command_limits = np.asarray(command_limits, dtype=np.float64)
        self.robot_radius = float(robot_radius)
        self.vehicle_name = "stub"
        self.control_dt = 0.02
        self.terminate_on_collision = terminate_on_collision
        self.substeps = substeps
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (15,), np.float32)
        self.state = np.zeros(12)
        self.goal = np.zeros(3)
        self.last_action: Any = None

    @property
    def enclosure_facets(self) -> int:
        return self.room.enclosure_facets

    def obstacle_facets(self, inflate: float = 0.0) -> np.ndarray:
        return self.room.facets(inflate)

    def _obs(self) -> np.ndarray:
        return np.concatenate([self.state, self.goal - self.state[:3]]).astype(np.float32)

    def _info(self, collision: bool) -> dict[str, Any]:
        clearance = self.room.clearance(self.state[:3], self.robot_radius)
        return {
            "state": self.state.copy(),
            "collision": collision,
            "clearance": clearance,
            "is_success": bool(np.linalg.norm(self.goal - self.state[:3]) < 0.3),
            "cost": 1.0 if collision else 0.0,
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        size = np.array(self.room.size)
        lo, hi = np.full(3, 0.8), size - 0.8
        self.state = np.zeros(12)
        self.state[:3] = options.get("position", self.np_random.uniform(lo, hi))
        self.state[3:6] = options.get("velocity", np.zeros(3))
        self.goal = np.asarray(options.get("goal", self.np_random.uniform(lo, hi)), dtype=np.float64)
        return self._obs(), self._info(False)

    def step(self, action):
        self.last_action = action
        u = np.asarray(action, dtype=np.float64) * self.command_limits
        states = rollout_states(self.state, u, self._coef, self.control_dt / self.substeps, self.substeps)
        collision = any(self.room.clearance(s[:3], self.robot_radius) <= 0.0 for s in states[1:])
        self.state = states[-1].copy()
        info = self._info(collision)
        terminated = bool(collision and self.terminate_on_collision)
        return self._obs(), -float(np.linalg.norm(self.goal - self.state[:3])), terminated, False, info


def make_stub(max_steps: int = 1000, **kwargs: Any) -> gymnasium.Env:
    """The stub under a TimeLimit and OrderEnforcing, as ``gymnasium.make`` would wrap it."""
    env = StubRoomEnv(**kwargs)
    env = gymnasium.wrappers.OrderEnforcing(env)
    return gymnasium.wrappers.TimeLimit(env, max_episode_steps=max_steps)
