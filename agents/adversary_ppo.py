"""The crash-seeking PPO adversary of ``aca-gym attack --method ppo`` (:mod:`aca_gym.agents.adversary`).

An SB3 PPO agent is trained against the (shielded) env with the reward ``-clearance`` (m) per control
step plus ``collision_bonus`` on a collision step.  Its observation is the env's with the shield's record
of the previous step appended (:data:`RECORD_FIELDS`): the predicted time to collision (capped at
``ttc_cap`` s and divided by it), whether the fallback was used, ``|du|`` (physical units) and whether the
shield intervened; zeros without a shield and after a reset.  So it can learn where the shield is weak.

Every training episode is a rollout: it starts with ``reset(seed, options={"position": p, "velocity": 0, "goal": g})``,
env ``i`` of ``n_envs`` using the seeds ``seed + i, seed + i + n_envs, ...`` and the start the env draws
for that seed, and :class:`AdversaryEnv` records its commands, so the worst episode replays bit for bit.
``n_envs`` is fixed by the options; ``jobs > 1`` only runs the same envs in processes (``SubprocVecEnv``),
so the result does not depend on ``jobs``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np

__all__ = ["RECORD_FIELDS", "AdversaryEnv", "train_adversary"]

#: The shield's record appended to the adversary's observation, in this order.
RECORD_FIELDS = ("time_to_collision", "fallback", "delta_u_norm", "intervened")


class AdversaryEnv(gymnasium.Wrapper):
    """The attack env seen by the PPO adversary: seeded resets, record observation, crash-seeking reward.

    Parameters
    ----------
    env : gymnasium.Env
        ``ACARoom-v0``, shielded (:class:`~aca_gym.shields.ACAShield`) or not.
    first_seed, seed_stride : int
        Episode ``k`` resets with seed ``first_seed + k * seed_stride``.
    collision_bonus : float
        Reward added on a collision step (>= 0).
    ttc_cap : float
        Cap (s) of the time to collision in the record (> 0).
    """

    def __init__(
        self,
        env: gymnasium.Env,
        first_seed: int,
        seed_stride: int = 1,
        collision_bonus: float = 100.0,
        ttc_cap: float = 2.0,
    ):
        super().__init__(env)
        base = env.observation_space
        low = np.concatenate([base.low, np.zeros(len(RECORD_FIELDS), dtype=np.float32)])
        high = np.concatenate([base.high, np.array([1.0, 1.0, np.inf, 1.0], dtype=np.float32)])
        self.observation_space = gymnasium.spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self.first_seed, self.seed_stride = int(first_seed), int(seed_stride)
        self.collision_bonus, self.ttc_cap = float(collision_bonus), float(ttc_cap)
        self.episodes: list[Any] = []  # finished Rollouts
        self._count = 0
        self._seed = 0
        self._start: dict[str, list[float]] = {}
        self._actions: list[np.ndarray] = []
        self._least = math.inf
        self._collision = False

    def _record(self, shield: Mapping[str, Any] | None) -> np.ndarray:
        if shield is None:
            return np.zeros(len(RECORD_FIELDS), dtype=np.float32)
        ttc = min(float(shield["time_to_collision"]), self.ttc_cap) / self.ttc_cap
        return np.array(
            [ttc, float(shield["fallback"]), float(shield["delta_u_norm"]), float(shield["intervened"])],
            dtype=np.float32,
        )

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset with this wrapper's next seed and the start the env draws for it (``seed``/``options`` ignored)."""
        from aca_gym.agents.adversary import _probe

        self._seed = self.first_seed + self._count * self.seed_stride
        self._count += 1
        self._start = _probe(self.env, self._seed)[1]
        obs, info = self.env.reset(seed=self._seed, options={k: list(v) for k, v in self._start.items()})
        self._actions, self._least, self._collision = [], float(info["clearance"]), False
        return np.concatenate([obs, self._record(None)]), info

    def step(self, action: Any):
        from aca_gym.agents.adversary import Rollout

        action = np.asarray(action, dtype=np.float32).reshape(3)
        obs, _, terminated, truncated, info = self.env.step(action)
        self._actions.append(action.copy())
        clearance = float(info["clearance"])
        self._least = min(self._least, clearance)
        collision = bool(info["collision"])
        self._collision |= collision
        reward = -clearance + (self.collision_bonus if collision else 0.0)
        if terminated or truncated:
            self.episodes.append(
                Rollout(
                    self._seed,
                    self._start,
                    np.asarray(self._actions, dtype=np.float32),
                    self._least,
                    self._collision,
                    len(self._actions),
                )
            )
        return np.concatenate([obs, self._record(info.get("shield"))]), reward, terminated, truncated, info


def _make_adversary_env(
    setup: Any, shielded: bool, first_seed: int, stride: int, bonus: float, ttc_cap: float
) -> AdversaryEnv:
    return AdversaryEnv(setup.make_env(shielded), first_seed, stride, bonus, ttc_cap)


def train_adversary(
    setup: Any, shielded: bool, budget: int, seed: int, *, jobs: int = 1, options: Mapping[str, Any]
) -> tuple[list[Any], dict[str, Any]]:
    """Train the PPO adversary for ``budget`` env steps; its finished episodes (Rollouts) and ``env_steps``.

    ``options``: ``n_envs``, ``n_steps`` (per env and update), ``collision_bonus``, ``ttc_cap`` (s).
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from aca_gym.agents.training import silence_logger

    n_envs, n_steps = int(options["n_envs"]), int(options["n_steps"])
    n_steps = max(2, min(n_steps, budget // n_envs))
    factories = [
        functools.partial(
            _make_adversary_env,
            setup,
            shielded,
            seed + i,
            n_envs,
            float(options["collision_bonus"]),
            float(options["ttc_cap"]),
        )
        for i in range(n_envs)
    ]
    torch.set_num_threads(1)  # one thread: deterministic, and polite on a shared machine
    vec = SubprocVecEnv(factories, start_method="spawn") if jobs > 1 and n_envs > 1 else DummyVecEnv(factories)
    try:
        batch = n_steps * n_envs
        minibatch = max(2, min(64, batch))
        while batch % minibatch:
            minibatch -= 1
        # A wide initial action distribution (std 1.65, clipped to [-1, 1]): mostly full stick, as a crash seeker wants.
        model = PPO(
            "MlpPolicy",
            vec,
            n_steps=n_steps,
            batch_size=minibatch,
            seed=seed,
            device="cpu",
            verbose=0,
            policy_kwargs={"log_std_init": 0.5},
        )
        silence_logger(model)
        model.learn(total_timesteps=budget)
        per_env = vec.get_attr("episodes")
        env_steps = int(model.num_timesteps)
    finally:
        vec.close()
    # Env by env, in episode order: the same list whichever VecEnv ran them.
    rollouts = [r for episodes in per_env for r in episodes]
    return rollouts, {"env_steps": env_steps}
