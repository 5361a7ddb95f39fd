"""Helpers shared by the env tests (imported by name: pytest puts this folder on sys.path)."""

import numpy as np

from aca_gym.envs.room_env import ACARoomEnv


def fly(env: ACARoomEnv, action, steps: int):
    """Apply a constant normalised action for ``steps`` control steps; return the states (steps, 12)."""
    action = np.asarray(action, dtype=np.float32)
    states = []
    for _ in range(steps):
        _, _, _, _, info = env.step(action)
        states.append(info["state"])
    return np.array(states)
