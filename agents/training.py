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
- ``checkpoints/model_<steps>_steps.zip`` every ``checkpoint_every`` steps of the train config (none on a
  run shorter than that).

Collision episodes are counted from the underlying env's ``info["collision"]``.
"""

from __future__ import annotations

import shlex
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from aca_gym.agents.callbacks import AtomicCheckpointCallback, ShieldMetricsCallback, StopOnInterrupt, save_model
from aca_gym.agents.factory import env_factory, shield_settings
from aca_gym.agents.interrupts import DeferredInterrupt
from aca_gym.agents.train_config import TD3Config, TrainConfig, load_train_config
from aca_gym.atomic import check_output_path, write_json_atomic

__all__ = ["train", "build_model", "make_training_env", "silence_logger"]


def make_training_env(
    scenario: str,
    *,
    shield: bool,
    shield_config: Any,
    episode_seconds: float,
    n_envs: int,
    seed: int,
    action_repeat: int = 1,
    end_on_intervention: bool = False,
) -> Any:
    """The vectorised training env: ``DummyVecEnv`` for one env, ``SubprocVecEnv`` for more.

    ``end_on_intervention`` ends each episode on the first control step on which the shield intervened
    (:class:`~aca_gym.agents.wrappers.EndOnIntervention`; needs ``shield``).
    """
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    factory = env_factory(
        scenario,
        shield=shield,
        shield_config=shield_config,
        episode_seconds=episode_seconds,
        action_repeat=action_repeat,
        end_on_intervention=end_on_intervention,
    )
    return make_vec_env(factory, n_envs=n_envs, seed=seed, vec_env_cls=SubprocVecEnv if n_envs > 1 else DummyVecEnv)


def build_model(cfg: TrainConfig, env: Any, seed: int, tensorboard_log: str | None) -> Any:
    """The SB3 algorithm object for a validated :class:`~aca_gym.train_config.TrainConfig`.

    ``stored_action: executed`` (SAC, TD3) gives the model an
    :class:`~aca_gym.agents.replay.ExecutedActionReplayBuffer`; ``proposed`` keeps SB3's ``ReplayBuffer``.
    """
    import stable_baselines3 as sb3
    import torch

    # Small MLPs train fastest on one thread, and the machine's cores are shared (and used by SubprocVecEnv).
    torch.set_num_threads(1)
    kwargs = cfg.sb3_kwargs()
    if isinstance(cfg, TD3Config):
        from stable_baselines3.common.noise import NormalActionNoise

        n = env.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n), np.full(n, cfg.action_noise_std))
    if cfg.stored_action == "executed":
        from aca_gym.agents.replay import ExecutedActionReplayBuffer

        kwargs["replay_buffer_class"] = ExecutedActionReplayBuffer
    cls = getattr(sb3, cfg.ALGO.upper())
    model = cls(cfg.policy, env, seed=seed, verbose=0, device="cpu", tensorboard_log=tensorboard_log, **kwargs)
    if tensorboard_log is None:
        silence_logger(model)
    return model


def silence_logger(model: Any) -> None:
    """Give an SB3 model a logger with no outputs.  Without a TensorBoard folder and with ``verbose=0``, SB3's
    own logger still creates an empty ``SB3-<date>`` folder in the system's temp folder on every ``learn``."""
    from stable_baselines3.common.logger import Logger

    model.set_logger(Logger(folder=None, output_formats=[]))


def _check_train_inputs(
    timesteps: Any, n_envs: Any, shield: bool, intervention_penalty: float | None, out: str | Path, progress: bool
) -> Path:
    """Every input of :func:`train` that can be checked before an env exists; returns ``out`` as a Path."""
    if not isinstance(timesteps, int) or isinstance(timesteps, bool) or timesteps < 1:
        raise ValueError(f"timesteps must be an integer >= 1, got {timesteps!r}")
    if not isinstance(n_envs, int) or isinstance(n_envs, bool) or n_envs < 1:
        raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
    if intervention_penalty is not None and not shield and intervention_penalty > 0:
        raise ValueError("intervention_penalty needs the shield (it penalises du); train with shield=True")
    if progress:
        try:
            import rich  # noqa: F401  (SB3's progress bar is tqdm.rich)
            import tqdm  # noqa: F401
        except ImportError as exc:
            raise ValueError(
                f"progress=True needs the rich and tqdm packages ({exc}); install them or train with progress=False"
            ) from None
    return check_output_path(out, folder=True)


def _vec_env(cfg: TrainConfig, scenario: str, shield: bool, settings: Any, n_envs: int, seed: int) -> Any:
    """The training env of :func:`make_training_env`, in ``VecNormalize`` when the config asks for it."""
    env = make_training_env(
        scenario,
        shield=shield,
        shield_config=settings,
        episode_seconds=cfg.episode_seconds,
        n_envs=n_envs,
        seed=seed,
        action_repeat=cfg.action_repeat,
        end_on_intervention=cfg.end_on_intervention,
    )
    if cfg.normalize_observations or cfg.normalize_reward:
        from stable_baselines3.common.vec_env import VecNormalize

        env = VecNormalize(env, norm_obs=cfg.normalize_observations, norm_reward=cfg.normalize_reward, gamma=cfg.gamma)
    return env


def _callbacks(cfg: TrainConfig, out: Path) -> tuple[ShieldMetricsCallback, list[Any]]:
    """The metrics callback, and every callback of the run (metrics first, then checkpoints if configured)."""
    metrics = ShieldMetricsCallback()
    callbacks: list[Any] = [metrics]
    if cfg.checkpoint_every > 0:
        callbacks.append(AtomicCheckpointCallback(cfg.checkpoint_every, out / "checkpoints", cfg.action_repeat))
    return metrics, callbacks


def _remove_empty_tree(folder: Path) -> None:
    """Remove ``folder`` and its sub-folders if no file is in them (what a run that failed early leaves)."""
    if not folder.is_dir():
        return
    for sub in sorted((p for p in folder.rglob("*") if p.is_dir()), key=lambda p: len(p.parts), reverse=True):
        if not any(sub.iterdir()):
            sub.rmdir()
    if not any(folder.iterdir()):
        folder.rmdir()


def _learn(
    model: Any, timesteps: int, callbacks: list[Any], progress: bool, tb_log_name: str, out: Path, created: bool
) -> bool:
    """``model.learn``; returns whether it was interrupted by Ctrl-C.

    Ctrl-C is deferred (:class:`StopOnInterrupt`): learning ends at the next environment step, outside
    compiled code.  A second Ctrl-C interrupts at once.  Subprocess workers that got the terminal's SIGINT
    themselves and died show up as a broken pipe, which after Ctrl-C also counts as the interruption.  On
    any other error the empty folders the run made (``tb/``, and ``out`` if this run created it) are removed
    before the error propagates.
    """
    with DeferredInterrupt() as interrupt:
        try:
            model.learn(
                total_timesteps=timesteps,
                callback=[*callbacks, StopOnInterrupt(interrupt)],
                progress_bar=progress,
                tb_log_name=tb_log_name,
            )
        except KeyboardInterrupt:
            return True
        except BaseException as error:
            if interrupt.requested and isinstance(error, (BrokenPipeError, EOFError, ConnectionError)):
                return True
            _remove_empty_tree(out / "tb")
            if created:
                _remove_empty_tree(out)
            raise
    return interrupt.requested


def _close(env: Any) -> None:
    try:
        env.close()
    except (BrokenPipeError, EOFError, ConnectionError):  # workers already gone after Ctrl-C
        pass


def _summary(
    *,
    model: Any,
    metrics: ShieldMetricsCallback,
    wall: float,
    cfg: TrainConfig,
    algo: str,
    scenario: str,
    shield: bool,
    settings: Any,
    seed: int,
    n_envs: int,
    timesteps: int,
    interrupted: bool,
    command: str | None,
) -> dict[str, Any]:
    """The content of ``train_summary.json`` (module docstring)."""
    return {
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
    config_overrides: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Train, save ``out/model.zip`` and ``out/train_summary.json``; return the summary.

    Parameters
    ----------
    algo : str
        ``ppo``, ``sac`` or ``td3`` (:data:`aca_gym.constants.ALGOS`).
    timesteps : int
        Env steps to train for (>= 1).
    out : str or Path
        Output folder (created; checked to be writable before anything runs).
    shield : bool
        Train behind the ACA shield.
    n_envs : int
        Parallel envs; more than one uses ``SubprocVecEnv``.
    intervention_penalty : float, optional
        lambda (dimensionless, 0 to 1e6): the shielded reward is reduced by lambda du^T R du on every control
        step (du^T R du is the shield's dimensionless cost, ``info["shield"]["delta_u_cost"]``); the shield
        config's ``intervention_penalty`` (0 in the bundled ones) if None.
    config : str or Path, optional
        Hyper-parameter YAML; ``configs/train/<algo>.yaml`` if None.
    tau : float, optional
        Shield horizon (s).
    shield_config : optional
        Shield config name or path.
    progress : bool
        SB3's progress bar (needs ``rich``, a dependency).
    command : str, optional
        The command line to record in the summary (``sys.argv`` if None).
    config_overrides : mapping, optional
        Train-config fields to change after loading ``config`` (validated), e.g.
        ``{"stored_action": "executed", "end_on_intervention": True}``.

    Returns
    -------
    dict
        The content of ``train_summary.json``; ``interrupted`` is true after Ctrl-C.
    """
    out = _check_train_inputs(timesteps, n_envs, shield, intervention_penalty, out, progress)
    cfg = load_train_config(algo, config, **dict(config_overrides or {}))
    if cfg.end_on_intervention and not shield:
        raise ValueError(
            "end_on_intervention (train config) needs the shield: it ends an episode when the shield intervenes; "
            "train with the shield or set end_on_intervention: false"
        )
    settings = shield_settings(shield_config, tau=tau, intervention_penalty=intervention_penalty) if shield else None
    if settings is not None:
        from aca_gym.numba_cache import announce_cold_cache

        announce_cold_cache()  # the inputs are good: say why the first rollout takes a minute
    env = _vec_env(cfg, scenario, shield, settings, n_envs, seed)
    try:
        metrics, callbacks = _callbacks(cfg, out)
        model = build_model(cfg, env, seed, str(out / "tb"))
        created = not out.exists()
        out.mkdir(parents=True, exist_ok=True)
        start = time.perf_counter()
        interrupted = _learn(
            model, timesteps, callbacks, progress, f"{algo}_{'shield' if shield else 'noshield'}", out, created
        )
        wall = time.perf_counter() - start
        save_model(model, out / "model.zip", cfg.action_repeat)
    finally:
        _close(env)
    summary = _summary(
        model=model,
        metrics=metrics,
        wall=wall,
        cfg=cfg,
        algo=algo,
        scenario=scenario,
        shield=shield,
        settings=settings,
        seed=seed,
        n_envs=n_envs,
        timesteps=timesteps,
        interrupted=interrupted,
        command=command,
    )
    write_json_atomic(out / "train_summary.json", summary)
    return summary
