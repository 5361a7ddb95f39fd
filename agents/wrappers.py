"""Wrappers the agents add on top of the (shielded) env.

:class:`ActionRepeat` holds each action for ``k`` control steps (an agent deciding at 50 / k Hz).  It sits
*outside* the shield, so the shield still filters every 0.02 s control step; the substeps' safety
information is aggregated, never dropped: ``info["collision"]`` and ``info["is_success"]`` are true if
they were on any substep, and ``info["substeps"]`` counts the substeps, the ones the shield intervened on
and fell back on, and the sum of their |du|.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from aca_gym.agents.evaluation import StepTally

__all__ = ["ActionRepeat"]


class ActionRepeat(gym.Wrapper):
    """Repeat each action ``repeat`` times (fewer if the episode ends); rewards are summed.

    Parameters
    ----------
    env : gymnasium.Env
    repeat : int
        Control steps per agent step, >= 1.
    """

    def __init__(self, env: gym.Env, repeat: int):
        super().__init__(env)
        if not isinstance(repeat, int) or isinstance(repeat, bool) or repeat < 1:
            raise ValueError(f"action_repeat must be an integer >= 1, got {repeat!r}")
        self.repeat = repeat

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        total = 0.0
        tally = StepTally()
        for _ in range(self.repeat):
            obs, reward, terminated, truncated, info = self.env.step(action)
            total += float(reward)
            tally.add(info)
            if terminated or truncated:
                break
        info = dict(info)
        info["collision"] = tally.collision
        info["is_success"] = tally.success
        info["cost"] = 1.0 if tally.collision else 0.0
        info["substeps"] = tally.substeps()
        return obs, total, terminated, truncated, info
