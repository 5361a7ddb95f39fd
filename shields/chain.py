"""Which wrappers may sit between :class:`~aca_gym.shields.ACAShield` and the env it shields.

The shield decides one control cycle at a time: it reads the state, changes the command, and the command it
returns must be the one the env flies for exactly one control step, in the room whose obstacles it read.  A
wrapper *inside* the shield (between it and ``env.unwrapped``) can break that contract in two ways:

* it changes or holds the command (``ActionWrapper`` s such as ``RescaleAction``, ``StickyAction``; action
  repeats such as ``RepeatAction``, ``MaxAndSkipObservation`` or aca-gym's ``ActionRepeat``): the env then
  flies a command the shield never checked, or holds one longer than the cycle the shield verified;
* it resets the env on its own (``Autoreset``): the room may change under the shield, which read its
  obstacles on its own reset.

Every inner wrapper is therefore one of:

==============  ==========================================================================================
transparent     passes each action unchanged to the env below, one env step per step, and resets the env
                below only when it is reset: gymnasium's observation and reward wrappers, ``TimeLimit``,
                ``OrderEnforcing``, ``PassiveEnvChecker``, ``RecordEpisodeStatistics``, ``RecordVideo``,
                rendering wrappers, ``NormalizeReward``, ``FrameStackObservation``, ``ClipAction`` (the
                shield's commands lie in the action space), SB3's ``Monitor``; any other wrapper whose
                ``step`` is gymnasium's own (one that changes only ``reset``, or only the observation or
                reward through gymnasium's hooks) and is no ``ActionWrapper``; and any class that declares
                ``shield_transparent = True`` no lower than its ``step`` (its author's promise of the three
                properties above; ``ACAShield`` does: a shield beneath another applies only commands it
                checked itself)
protected       ``Autoreset`` (its own ``step``): the env counts its resets (``reset_count``) and the
                shield, comparing the count on every step, re-reads its obstacles and restarts its filter as
                on its own reset; the same protects against a call of ``env.unwrapped.reset()`` between steps
refused         everything else, a subclass of a listed wrapper that overrides ``step`` included:
                ``ValueError`` at construction naming the wrapper; put it outside the shield
                (``Wrapper(ACAShield(env))``), where what it does is the operator's command, shielded each
                control step.  So is a layer between the shield and ``env.unwrapped`` that is no
                ``gymnasium.Wrapper`` (the shield cannot see what it does)
==============  ==========================================================================================

Outside the shield any wrapper is fine: the shield sees what reaches it as the operator's command.
"""

from __future__ import annotations

from typing import Any

import gymnasium
from gymnasium import wrappers as gw

__all__ = ["inner_wrappers", "check_inner_chain"]

#: Wrappers that pass actions, steps and resets through unchanged (see the module docstring).
_TRANSPARENT: tuple[type, ...] = (
    gw.TimeLimit,
    gw.OrderEnforcing,
    gw.PassiveEnvChecker,
    gw.RecordEpisodeStatistics,
    gw.RecordVideo,
    gw.HumanRendering,
    gw.RenderCollection,
    gw.NormalizeReward,
    gw.FrameStackObservation,
    gw.ClipAction,
)

#: Wrappers that hold or repeat a command: the env would fly it longer than the cycle the shield checked.
_HOLDING: tuple[type, ...] = (gw.StickyAction, gw.RepeatAction, gw.MaxAndSkipObservation)

#: Other libraries' wrappers that pass everything through (matched by module and name: no import needed).
_TRANSPARENT_BY_NAME = {("stable_baselines3.common.monitor", "Monitor")}

#: Why a wrapper inside is refused.
_WHERE = {
    "hold": "it holds or repeats a command for more than the one control step the shield checked",
    "action": "it changes the command the shield returns before the env flies it",
    "unknown": "the shield cannot tell whether it passes each command unchanged for one control step and "
    "resets the env below only on reset (a wrapper that does can set the class attribute "
    "shield_transparent = True)",
}


def inner_wrappers(env: Any) -> list[Any]:
    """The wrappers from ``env`` (outermost) down to, not including, ``env.unwrapped``."""
    chain = []
    while isinstance(env, gymnasium.Wrapper):
        chain.append(env)
        env = env.env
    return chain


def _is_transparent(wrapper: Any) -> bool:
    cls = type(wrapper)
    if _declared_transparent(cls) or (cls.__module__, cls.__name__) in _TRANSPARENT_BY_NAME or cls in _TRANSPARENT:
        return True
    if isinstance(wrapper, (_HOLDING, gymnasium.ActionWrapper)):
        return False
    if cls.__module__.startswith("gymnasium.") and isinstance(
        wrapper, (gymnasium.ObservationWrapper, gymnasium.RewardWrapper)
    ):
        return True  # gymnasium's own transform only what they name
    # Anyone else's: transparent while its step() is one of gymnasium's (a subclass of a listed wrapper, an
    # observation or reward wrapper, a wrapper that changes only reset()); an overridden step() may do more.
    return not _overrides(cls, "step")


def _declared_transparent(cls: type) -> bool:
    """Whether ``shield_transparent = True`` is declared by ``cls`` or a base, no lower than its step()."""
    for klass in cls.__mro__:
        if "shield_transparent" in klass.__dict__:
            return klass.__dict__["shield_transparent"] is True
        if "step" in klass.__dict__:
            return False  # a step() below the declaration is not covered by it
    return False


def _overrides(cls: type, name: str) -> bool:
    """Whether ``cls`` defines ``name`` below gymnasium's own classes."""
    for klass in cls.__mro__:
        if klass.__module__.startswith("gymnasium."):
            return False
        if name in klass.__dict__:
            return True
    return False


def _reason(wrapper: Any) -> str:
    if isinstance(wrapper, _HOLDING):
        return _WHERE["hold"]
    if isinstance(wrapper, gymnasium.ActionWrapper):
        return _WHERE["action"]
    return _WHERE["unknown"]


def check_inner_chain(env: Any, counts_resets: bool) -> None:
    """Check the wrappers between the shield and ``env.unwrapped`` (module docstring).

    Parameters
    ----------
    env : gymnasium.Env
        The env the shield wraps.
    counts_resets : bool
        Whether ``env.unwrapped`` has ``reset_count``, by which the shield sees a reset beneath it.

    Raises
    ------
    ValueError
        Naming the first wrapper that the shield can neither pass nor protect, and where to put it instead; or
        if a layer that is no ``gymnasium.Wrapper`` stands between the shield and ``env.unwrapped``.
    """
    chain = inner_wrappers(env)
    innermost = chain[-1].env if chain else env
    if innermost is not env.unwrapped:
        raise ValueError(
            f"ACAShield cannot see through {type(innermost).__name__}: it stands between the shield and "
            f"env.unwrapped ({type(env.unwrapped).__name__}) but is no gymnasium.Wrapper, so what it does to the "
            "commands is unknown; make it a gymnasium.Wrapper or put it outside the shield"
        )
    for wrapper in chain:
        name = type(wrapper).__name__
        if isinstance(wrapper, gw.Autoreset) and not _overrides(type(wrapper), "step"):
            if not counts_resets:
                raise ValueError(
                    f"ACAShield cannot sit outside {name}: the env below has no reset_count, so the shield "
                    f"would not see the resets {name} makes and would keep the old room; put {name} outside "
                    f"the shield ({name}(ACAShield(env)))"
                )
        elif not _is_transparent(wrapper):
            raise ValueError(
                f"ACAShield cannot sit outside {name}: {_reason(wrapper)}; put {name} outside the shield "
                f"({name}(ACAShield(env), ...)), where what it does is the operator's command, shielded each "
                "control step (docs/api.md, 'Wrappers inside and outside the shield')"
            )
