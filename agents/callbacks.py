"""SB3 callbacks: shield and safety metrics to TensorBoard, and atomic periodic checkpoints.

Like stable-baselines3's ``common/callbacks.py``, each subclasses ``BaseCallback`` and implements
``_on_step`` only (plus a rollout-end hook for logging).  Collisions are read from ``info["collision"]``,
which is the underlying env's own flag (the shield only adds ``info["shield"]``), so a zero count under
the shield is a measurement of the vehicle, not of the shield's opinion of itself.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from aca_gym.agents.evaluation import StepTally
from aca_gym.agents.interrupts import DeferredInterrupt
from aca_gym.agents.policies import obs_norm_dict, sidecar_path
from aca_gym.atomic import atomic_path, write_json_atomic

__all__ = ["ShieldMetricsCallback", "AtomicCheckpointCallback", "StopOnInterrupt", "save_model"]


def save_model(model: Any, path: Path, action_repeat: int = 1) -> None:
    """``model.save`` atomically, plus ``<model>.policy.json`` (action repeat, observation statistics) when
    the model must be run differently from the plain env."""
    from stable_baselines3.common.vec_env import VecNormalize

    with atomic_path(path) as tmp:
        model.save(tmp)
    env = model.get_env()
    obs_norm = obs_norm_dict(env) if isinstance(env, VecNormalize) and env.norm_obs else None
    if action_repeat != 1 or obs_norm is not None:
        write_json_atomic(sidecar_path(path), {"action_repeat": int(action_repeat), "obs_norm": obs_norm})


class StopOnInterrupt(BaseCallback):
    """End ``model.learn`` at the next environment step after Ctrl-C (see :mod:`aca_gym.agents.interrupts`).

    SIGINT only sets ``interrupt.requested`` (the handler of a :class:`DeferredInterrupt` entered around
    ``learn``), so it never lands inside the compiled shield or a torch call; this callback's ``_on_step``
    returns False once it is set, which is SB3's way to stop training.  The model is then whole and can be
    saved.
    """

    def __init__(self, interrupt: DeferredInterrupt, verbose: int = 0):
        super().__init__(verbose)
        self.interrupt = interrupt

    def _on_step(self) -> bool:
        return not self.interrupt.requested


class ShieldMetricsCallback(BaseCallback):
    """Count episodes, collision episodes, successes and shield interventions during training.

    Rates are per 0.02 s control step, also behind :class:`~aca_gym.agents.wrappers.ActionRepeat`
    (whose ``info["substeps"]`` carries the counts of the repeated steps).

    Logged (TensorBoard, at every rollout end): ``safety/collision_episodes`` (cumulative),
    ``safety/collision_episode_rate`` (last ``window`` episodes), ``safety/success_rate`` (last ``window``
    episodes), ``shield/intervention_rate`` and ``shield/delta_u_norm_mean`` (steps since the last log),
    ``shield/fallbacks`` (cumulative).  Episodes ended by ``end_on_intervention`` are counted
    (``info["ended_on_intervention"]``).

    Parameters
    ----------
    window : int
        Episodes in the moving windows.
    """

    def __init__(self, window: int = 100, verbose: int = 0):
        super().__init__(verbose)
        self.window = int(window)
        self.episodes = 0
        self.collision_episodes = 0
        self.steps = 0
        self.intervened_steps = 0
        self.fallback_steps = 0
        self.du_norm_sum = 0.0
        self.intervention_ends = 0
        self._recent_collisions: deque[bool] = deque(maxlen=self.window)
        self._recent_successes: deque[bool] = deque(maxlen=self.window)
        self._episode_collided: np.ndarray | None = None
        self._episode_succeeded: np.ndarray | None = None
        self._log_steps = 0
        self._log_intervened = 0
        self._log_du = 0.0

    def _on_training_start(self) -> None:
        n = self.training_env.num_envs
        self._episode_collided = np.zeros(n, dtype=bool)
        self._episode_succeeded = np.zeros(n, dtype=bool)

    def _on_step(self) -> bool:
        infos = self.locals["infos"]
        dones = self.locals["dones"]
        for i, info in enumerate(infos):
            steps, intervened, fallbacks, du = self._control_steps(info)
            self.steps += steps
            self._log_steps += steps
            self._episode_collided[i] |= bool(info.get("collision", False))
            self._episode_succeeded[i] |= bool(info.get("is_success", False))
            self.intervened_steps += intervened
            self._log_intervened += intervened
            self.fallback_steps += fallbacks
            self.du_norm_sum += du
            self._log_du += du
            self.intervention_ends += bool(info.get("ended_on_intervention", False))
            if dones[i]:
                self.episodes += 1
                self.collision_episodes += bool(self._episode_collided[i])
                self._recent_collisions.append(bool(self._episode_collided[i]))
                self._recent_successes.append(bool(self._episode_succeeded[i]))
                self._episode_collided[i] = False
                self._episode_succeeded[i] = False
        return True

    @staticmethod
    def _control_steps(info: dict[str, Any]) -> tuple[int, int, int, float]:
        """Control steps, intervened steps, fallback steps and summed |du| behind one agent step."""
        tally = StepTally()
        tally.add(info)
        return tally.steps, tally.intervened, tally.fallback, tally.delta_u_norm_sum

    def _on_rollout_end(self) -> None:
        self.logger.record("safety/collision_episodes", self.collision_episodes)
        self.logger.record("safety/episodes", self.episodes)
        if self._recent_collisions:
            self.logger.record("safety/collision_episode_rate", float(np.mean(self._recent_collisions)))
            self.logger.record("safety/success_rate", float(np.mean(self._recent_successes)))
        if self._log_steps:
            self.logger.record("shield/intervention_rate", self._log_intervened / self._log_steps)
            self.logger.record("shield/delta_u_norm_mean", self._log_du / self._log_steps)
        self.logger.record("shield/fallbacks", self.fallback_steps)
        self._log_steps, self._log_intervened, self._log_du = 0, 0, 0.0

    def summary(self) -> dict[str, Any]:
        """Totals for ``train_summary.json`` (rates per 0.02 s control step)."""
        return {
            "env_steps": int(self.steps),
            "episodes": int(self.episodes),
            "collision_episodes_during_training": int(self.collision_episodes),
            "intervention_rate": self.intervened_steps / self.steps if self.steps else 0.0,
            "delta_u_norm_mean": self.du_norm_sum / self.steps if self.steps else 0.0,
            "fallbacks": int(self.fallback_steps),
            "episodes_ended_on_intervention": int(self.intervention_ends),
            "success_rate_last_episodes": float(np.mean(self._recent_successes)) if self._recent_successes else 0.0,
            "success_window_episodes": len(self._recent_successes),
        }


class AtomicCheckpointCallback(BaseCallback):
    """Save the model to ``folder/model_<steps>_steps.zip`` every ``save_every`` env steps, atomically.

    Parameters
    ----------
    save_every : int
        Env steps (summed over the vectorised envs) between checkpoints, >= 1.
    folder : str or Path
        Where the checkpoints go (created).
    """

    def __init__(self, save_every: int, folder: str | Path, action_repeat: int = 1, verbose: int = 0):
        super().__init__(verbose)
        self.action_repeat = action_repeat
        if save_every < 1:
            raise ValueError(f"save_every must be >= 1 env step, got {save_every}")
        self.save_every = int(save_every)
        self.folder = Path(folder)
        self._next = self.save_every
        self.saved: list[Path] = []

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            path = self.folder / f"model_{self.num_timesteps}_steps.zip"
            save_model(self.model, path, self.action_repeat)
            self.saved.append(path)
            self._next = (self.num_timesteps // self.save_every + 1) * self.save_every
        return True
