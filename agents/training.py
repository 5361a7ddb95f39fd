"""``aca-gym train``: stable-baselines3 PPO / SAC / TD3 on ACARoom-v0, behind the ACA shield by default.

Writes, in ``out``:

- ``model.zip``: the final model (also on Ctrl-C), written atomically, with ``model.policy.json`` beside it
  when the model needs an action repeat or observation statistics to run (read by ``--policy PATH.zip``);
- ``train_summary.json``: ``timesteps`` (agent decisions, SB3's count), ``env_steps`` (0.02 s control
  steps; equal unless ``action_repeat`` > 1), ``episodes``, ``collision_episodes_during_training``,
  ``intervention_rate`` (per control step), ``wall_s``, ``fps`` (decisions per second) and the settings
  (algo, scenario, shield, seed, n_envs, config, command, ...);
- ``tb/``: TensorBoard logs (SB3's plus the shield/safety metrics of
  :class:`~aca_gym.agents.callbacks.ShieldMetricsCallback`);
- ``checkpoints/model_<steps>_steps.zip`` every ``checkpoint_every`` steps of the train config.

Collision episodes are counted from the underlying env's ``info["collision"]``.
"""

from __future__ import annotations

import shlex
import sys
import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from aca_gym.agents.callbacks import AtomicCheckpointCallback, ShieldMetricsCallback, save_model
from aca_gym.agents.factory import env_factory, shield_settings
from aca_gym.atomic import write_json_atomic
from aca_gym.train_config import TD3Config, TrainConfig, load_train_config

__all__ = ["train", "build_model", "make_training_env"]


def make_training_env(scenario: str, *, shield: bool, shield_config: Any, episode_seconds: float,
                      n_envs: int, seed: int, action_repeat: int = 1) -> Any:
    """The vectorised training env: ``DummyVecEnv`` for one env, ``SubprocVecEnv`` for more."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    factory = env_factory(scenario, shield=shield, shield_config=shield_config, episode_seconds=episode_seconds,
                          action_repeat=action_repeat)
    return make_vec_env(factory, n_envs=n_envs, seed=seed,
                        vec_env_cls=SubprocVecEnv if n_envs > 1 else DummyVecEnv)


def build_model(cfg: TrainConfig, env: Any, seed: int, tensorboard_log: str | None) -> Any:
    """The SB3 algorithm object for a validated :class:`~aca_gym.train_config.TrainConfig`."""
    import stable_baselines3 as sb3
    import torch

    # Small MLPs train fastest on one thread, and the machine's cores are shared (and used by SubprocVecEnv).
    torch.set_num_threads(1)
    kwargs = cfg.sb3_kwargs()
    if isinstance(cfg, TD3Config):
        from stable_baselines3.common.noise import NormalActionNoise

        n = env.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n), np.full(n, cfg.action_noise_std))
    cls = getattr(sb3, cfg.ALGO.upper())
    return cls(cfg.policy, env, seed=seed, verbose=0, device="cpu", tensorboard_log=tensorboard_log, **kwargs)


def train(
    *,
    algo: str,
    timesteps: int,
    out: str | Path,
    shield: bool = True,
    scenario: str = "default",
    seed: int = 0,
    n_envs: int = 1,
    intervention_penalty: float | None = None,
    config: str | Path | None = None,
    tau: float | None = None,
    shield_config: str | Path | Mapping[str, Any] | None = None,
    progress: bool = False,
    command: str | None = None,
) -> dict[str, Any]:
    """Train, save ``out/model.zip`` and ``out/train_summary.json``; return the summary.

    Parameters
    ----------
    algo : str
        ``ppo``, ``sac`` or ``td3``.
    timesteps : int
        Env steps to train for (>= 1).
    out : str or Path
        Output folder (created).
    shield : bool
        Train behind the ACA shield.
    n_envs : int
        Parallel envs; more than one uses ``SubprocVecEnv``.
    intervention_penalty : float, optional
        lambda >= 0: the shielded reward is reduced by lambda du^T R du (the shield config's if None).
    config : str or Path, optional
        Hyper-parameter YAML; ``configs/train/<algo>.yaml`` if None.
    tau : float, optional
        Shield horizon (s).
    shield_config : optional
        Shield config name or path.
    progress : bool
        SB3's progress bar.
    command : str, optional
        The command line to record in the summary (``sys.argv`` if None).

    Returns
    -------
    dict
        The content of ``train_summary.json``; ``interrupted`` is true after Ctrl-C.
    """
    if not isinstance(timesteps, int) or timesteps < 1:
        raise ValueError(f"timesteps must be an integer >= 1, got {timesteps!r}")
    if not isinstance(n_envs, int) or n_envs < 1:
        raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
    if intervention_penalty is not None and not shield and intervention_penalty > 0:
        raise ValueError("--intervention-penalty needs the shield (it penalises du); drop --no-shield")
    cfg = load_train_config(algo, config)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a folder")
    settings = shield_settings(shield_config, tau=tau, intervention_penalty=intervention_penalty) if shield else None
    env = make_training_env(scenario, shield=shield, shield_config=settings,
                            episode_seconds=cfg.episode_seconds, n_envs=n_envs, seed=seed,
                            action_repeat=cfg.action_repeat)
    if cfg.normalize_observations or cfg.normalize_reward:
        from stable_baselines3.common.vec_env import VecNormalize

        env = VecNormalize(env, norm_obs=cfg.normalize_observations, norm_reward=cfg.normalize_reward,
                           gamma=cfg.gamma)
    out.mkdir(parents=True, exist_ok=True)
    metrics = ShieldMetricsCallback()
    callbacks: list[Any] = [metrics]
    if cfg.checkpoint_every > 0:
        callbacks.append(AtomicCheckpointCallback(cfg.checkpoint_every, out / "checkpoints", cfg.action_repeat))
    model = build_model(cfg, env, seed, str(out / "tb"))
    interrupted = False
    start = time.perf_counter()
    try:
        model.learn(total_timesteps=timesteps, callback=callbacks, progress_bar=progress,
                    tb_log_name=f"{algo}_{'shield' if shield else 'noshield'}")
    except KeyboardInterrupt:
        interrupted = True
    wall = time.perf_counter() - start
    save_model(model, out / "model.zip", cfg.action_repeat)
    try:
        env.close()
    except (BrokenPipeError, EOFError, ConnectionError):  # workers already gone after Ctrl-C
        pass
    summary = {
        "timesteps": int(model.num_timesteps),
        **metrics.summary(),
        "wall_s": wall,
        "fps": model.num_timesteps / wall if wall > 0 else 0.0,
        "env_steps_per_s": metrics.steps / wall if wall > 0 else 0.0,
        "action_repeat": cfg.action_repeat,
        "algo": algo,
        "scenario": scenario,
        "shield": bool(shield),
        "tau": settings.tau if settings is not None else None,
        "intervention_penalty": settings.intervention_penalty if settings is not None else None,
        "shield_config": settings.to_dict() if settings is not None else None,
        "seed": int(seed),
        "n_envs": int(n_envs),
        "requested_timesteps": int(timesteps),
        "interrupted": interrupted,
        "config": cfg.to_dict(),
        "command": command if command is not None else " ".join(shlex.quote(a) for a in sys.argv),
    }
    write_json_atomic(out / "train_summary.json", summary)
    return summary
