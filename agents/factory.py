"""Build the env the agents fly in: ``ACARoom-v0``, optionally behind the ACA shield.

One function serves evaluation, training (through :func:`env_factory`, a picklable callable for
``SubprocVecEnv``) and the experiments, so that "shielded" means the same thing everywhere.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym

import aca_gym  # noqa: F401  (registers ACARoom-v0)
from aca_gym.constants import CONTROL_DT

__all__ = ["make_env", "env_factory", "shield_settings"]


def shield_settings(
    config: str | Path | Mapping[str, Any] | None = None,
    tau: float | None = None,
    intervention_penalty: float | None = None,
    perception: str | None = None,
) -> Any:
    """The shield's settings: ``ShieldConfig.load(config)`` (the one config loader) with overrides.

    Parameters
    ----------
    config : str, Path or mapping, optional
        ``configs/shields/<name>.yaml``, a YAML path or a mapping; the bundled ``default`` if None.
    tau : float, optional
        Time horizon (s) overriding the config's.
    intervention_penalty : float, optional
        lambda (reward -= lambda du^T R du) overriding the config's.
    perception : {"oracle", "sensed"}, optional
        Where the shield's obstacles come from, overriding the config's (sensed: the env needs a sensor).
    """
    from aca_gym.shields.config import ShieldConfig

    cfg = ShieldConfig.load(config)
    overrides = (("tau", tau), ("intervention_penalty", intervention_penalty), ("perception", perception))
    changes = {k: v for k, v in overrides if v is not None}
    return cfg.replace(**changes) if changes else cfg


def make_env(
    scenario: str = "default",
    *,
    shield: bool = True,
    shield_config: Any = None,
    episode_seconds: float | None = None,
    render_mode: str | None = None,
    monitor: bool = False,
    action_repeat: int = 1,
    end_on_intervention: bool = False,
    **env_kwargs: Any,
) -> gym.Env:
    """``gymnasium.make("ACARoom-v0", ...)``, wrapped in :class:`~aca_gym.shields.ACAShield` if asked.

    Parameters
    ----------
    scenario : str
        Bundled scenario name or YAML path.
    shield : bool
        Wrap the env in the ACA shield.
    shield_config : ShieldConfig, str, Path or mapping, optional
        The shield's settings (see :func:`shield_settings`); ``configs/shields/default.yaml`` if None.
    episode_seconds : float, optional
        Flight time (s) before truncation; the registered 30 s if None.
    render_mode : str, optional
        ``"rgb_array"`` to record frames.
    monitor : bool
        Wrap the outermost env in SB3's ``Monitor`` (episode returns for the training logs).
    action_repeat : int
        Hold each action for this many control steps (:class:`~aca_gym.agents.wrappers.ActionRepeat`,
        outside the shield, which still filters every control step).
    end_on_intervention : bool
        End the episode (terminated) on the first control step on which the shield intervened
        (:class:`~aca_gym.agents.wrappers.EndOnIntervention`, directly outside the shield); needs ``shield``.
    **env_kwargs
        Further arguments of the env (``room``, ``vehicle``, ``terminate_on_collision``, ...).
    """
    if end_on_intervention and not shield:
        raise ValueError("end_on_intervention=True needs the shield (it ends the episode when the shield intervenes)")
    make_kwargs: dict[str, Any] = {"scenario": scenario, "render_mode": render_mode, **env_kwargs}
    if episode_seconds is not None:
        if not episode_seconds > 0:
            raise ValueError(f"episode_seconds = {episode_seconds} s must be > 0")
        make_kwargs["max_episode_steps"] = max(1, int(round(episode_seconds / CONTROL_DT)))
    env = gym.make("ACARoom-v0", **make_kwargs)
    if shield:
        from aca_gym.shields import ACAShield

        env = ACAShield(env, config=shield_settings(shield_config))
        if end_on_intervention:
            from aca_gym.agents.wrappers import EndOnIntervention

            env = EndOnIntervention(env)
    if action_repeat != 1:
        from aca_gym.agents.wrappers import ActionRepeat

        env = ActionRepeat(env, action_repeat)
    if monitor:
        from stable_baselines3.common.monitor import Monitor

        env = Monitor(env, info_keywords=("is_success",))
    return env


def env_factory(scenario: str = "default", **kwargs: Any) -> Callable[[], gym.Env]:
    """A picklable zero-argument callable that builds :func:`make_env` (for SB3 vectorised envs)."""
    return functools.partial(make_env, scenario, **kwargs)
