"""Wrappers the agents add on top of the (shielded) env.

:class:`ActionRepeat` holds each action for ``k`` control steps (an agent deciding at 50 / k Hz).  It sits
*outside* the shield, so the shield still filters every 0.02 s control step; the substeps' safety
information is aggregated, never dropped: ``info["collision"]`` and ``info["is_success"]`` are true if
they were on any substep, ``info["clearance"]`` (m) is the least over the substeps, ``info["substeps"]``
counts the substeps, the ones the shield intervened on and fell back on, and the sum of their |du|, and
``info["executed_action"]`` is the mean of the actions the substeps applied (what the agent's decision was,
on average, turned into).

:class:`EndOnIntervention` (the train config's ``end_on_intervention``) sits directly outside the shield and
ends the episode (``terminated``) on the first control step on which the shield intervened.

:func:`executed_action` is the one reader of "the action actually flown" for one agent step.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from aca_gym.agents.evaluation import StepTally

__all__ = ["ActionRepeat", "EndOnIntervention", "executed_action"]


def executed_action(info: dict[str, Any]) -> np.ndarray | None:
    """The normalised env action ([-1, 1]^3) that one agent step actually applied, or None without a shield.

    Behind :class:`ActionRepeat` it is the mean over the substeps (``info["executed_action"]``); on a plain
    shielded step it is the shield's applied action (``info["shield"]["action"]``, the proposed action itself
    on pass-through).  Without a shield record the executed action is the proposed one, and None is returned.
    """
    if "executed_action" in info:
        return np.asarray(info["executed_action"], dtype=np.float32)
    shield = info.get("shield")
    if shield is None:
        return None
    return np.asarray(shield["action"], dtype=np.float32)


class ActionRepeat(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Repeat each action ``repeat`` times (fewer if the episode ends); rewards are summed.

    Parameters
    ----------
    env : gymnasium.Env
    repeat : int
        Control steps per agent step, >= 1.
    """

    def __init__(self, env: gym.Env, repeat: int):
        gym.utils.RecordConstructorArgs.__init__(self, repeat=repeat)
        gym.Wrapper.__init__(self, env)
        if not isinstance(repeat, int) or isinstance(repeat, bool) or repeat < 1:
            raise ValueError(f"action_repeat must be an integer >= 1, got {repeat!r}")
        self.repeat = repeat

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        total = 0.0
        tally = StepTally()
        applied_sum = np.zeros(np.shape(action), dtype=np.float64)
        substeps = 0
        for _ in range(self.repeat):
            obs, reward, terminated, truncated, info = self.env.step(action)
            total += float(reward)
            tally.add(info)
            applied = executed_action(info)
            applied_sum += action if applied is None else applied
            substeps += 1
            if terminated or truncated:
                break
        info = dict(info)
        info["collision"] = tally.collision
        info["is_success"] = tally.success
        if "clearance" in info:  # the least over the substeps (the last substep's alone hid closer passes)
            info["clearance"] = tally.min_clearance
        info["cost"] = 1.0 if tally.collision else 0.0
        info["substeps"] = tally.substeps()
        if "shield" in info:
            info["executed_action"] = (applied_sum / substeps).astype(np.float32)
        return obs, total, terminated, truncated, info


class EndOnIntervention(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """End the episode (``terminated=True``) on the first control step on which the shield intervened.

    Wraps an :class:`~aca_gym.shields.ACAShield` (it reads ``info["shield"]["intervened"]``); the step's
    reward is passed on unchanged (the env's reward, less the shield's intervention penalty if one is set),
    and ``info["ended_on_intervention"]`` marks the step.  Terminated, not truncated: the option makes an
    intervention part of the task (an absorbing state worth nothing afterwards), so learners do not bootstrap
    past it; the foregone return is the penalty the learner sees.

    Raises
    ------
    ValueError
        At the first step, if the env below puts no ``info["shield"]`` record (no shield to end on).
    """

    def __init__(self, env: gym.Env):
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        shield = info.get("shield")
        if shield is None:
            raise ValueError("end_on_intervention needs the shield: the env below gives no info['shield']")
        if shield["intervened"]:
            info = dict(info)
            info["ended_on_intervention"] = True
            terminated = True
        return obs, reward, terminated, truncated, info
