"""The replay buffer of ``stored_action: executed`` (train config): SAC / TD3 learn from the flown action.

stable-baselines3's off-policy algorithms store, for each transition, the action the policy proposed (the
action passed to ``env.step``, in the policy's [-1, 1] space).  Behind a shield the env executed a different
action whenever the shield intervened.  :class:`ExecutedActionReplayBuffer` is a ``ReplayBuffer`` whose
``add`` replaces, per env, the proposed action by the executed one read from that transition's ``info``
(:func:`aca_gym.agents.wrappers.executed_action`: the shield's applied action, the mean over the substeps
behind an action repeat), mapped from the env's action bounds to the policy's [-1, 1] the way SB3's
``policy.scale_action`` maps the proposed one.  A transition without a shield record keeps the proposed
action (unshielded, executed = proposed).  Selected by :func:`aca_gym.agents.training.build_model` through
SB3's ``replay_buffer_class``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer

from aca_gym.agents.wrappers import executed_action

__all__ = ["ExecutedActionReplayBuffer"]


class ExecutedActionReplayBuffer(ReplayBuffer):
    """A ``ReplayBuffer`` that stores the executed (shielded) action of each transition instead of the proposed one."""

    def to_policy_space(self, action: np.ndarray) -> np.ndarray:
        """An env action (within the action space's bounds) in the policy's [-1, 1] space (SB3's scale_action)."""
        low, high = self.action_space.low, self.action_space.high
        return np.clip(2.0 * (np.asarray(action, dtype=np.float64) - low) / (high - low) - 1.0, -1.0, 1.0)

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        stored = np.array(action, dtype=self.actions.dtype).reshape((self.n_envs, self.action_dim))
        for i, info in enumerate(infos):
            executed = executed_action(info)
            if executed is not None:
                stored[i] = self.to_policy_space(executed).reshape(self.action_dim)
        super().add(obs, next_obs, stored, reward, done, infos)
