"""Training hyper-parameters for ``aca-gym train``: one validated, frozen dataclass per algorithm.

Loaded from ``configs/train/<algo>.yaml`` (keys equal the fields; an unknown key, say a PPO key in the
SAC file, is an error that names it)::

    cfg = load_train_config("ppo")                   # the bundled configs/train/ppo.yaml
    cfg = load_train_config("sac", "my_sac.yaml")    # a YAML path
    model = PPO(cfg.policy, env, **cfg.sb3_kwargs())
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

from aca_gym.config import Config, param
from aca_gym.constants import ALGOS

__all__ = ["STORED_ACTIONS", "TrainConfig", "PPOConfig", "SACConfig", "TD3Config", "TRAIN_CONFIGS", "load_train_config"]


#: Values of ``stored_action``: what an off-policy learner's replay buffer holds for each transition.
STORED_ACTIONS = ("proposed", "executed")


@dataclass(frozen=True)
class TrainConfig(Config):
    """Settings every algorithm shares.

    ``SB3_KEYS`` names the fields passed verbatim to the stable-baselines3 constructor.
    """

    SB3_KEYS: ClassVar[tuple[str, ...]] = ("learning_rate", "gamma", "batch_size")
    config_kind: ClassVar[str | None] = "train"

    algo: str = param("ppo", choices=ALGOS, doc="algorithm this file configures")
    policy: str = param(
        "MlpPolicy",
        choices=("MlpPolicy",),
        doc="stable-baselines3 policy class name (MlpPolicy fits the flat observation)",
    )
    net_arch: tuple[int, ...] = param(
        (64, 64), unit="-", low=1, high=4096, doc="hidden layer sizes of the policy and value networks"
    )
    learning_rate: float = param(3e-4, unit="-", low=0.0, high=1.0, low_open=True, doc="optimiser step size")
    gamma: float = param(0.99, unit="-", low=0.0, high=1.0, doc="discount factor per control step")
    batch_size: int = param(64, unit="-", low=1, high=1_000_000, doc="minibatch size")
    episode_seconds: float = param(
        30.0, unit="s", low=0.02, high=3600.0, doc="episode length before truncation during training"
    )
    checkpoint_every: int = param(
        50_000, unit="steps", low=0, high=10**9, doc="env steps between checkpoints in DIR/checkpoints (0: none)"
    )
    action_repeat: int = param(
        1, unit="steps", low=1, high=50, doc="control steps (0.02 s) each action is held: the agent decides at 50/k Hz"
    )
    normalize_observations: bool = param(
        False,
        doc="running mean/std normalisation of observations "
        "(SB3 VecNormalize); the statistics are saved beside the model",
    )
    normalize_reward: bool = param(False, doc="scale rewards by a running estimate of the return's std")
    stored_action: str = param(
        "proposed",
        choices=STORED_ACTIONS,
        doc="action an off-policy learner (SAC, TD3) stores in its replay buffer: the policy's proposed action "
        "(SB3's behaviour) or the shield's executed one (aca_gym.agents.replay); PPO: proposed only",
    )
    end_on_intervention: bool = param(
        False,
        choices=(False, True),
        doc="end each training episode (terminated) on the first control step on which the shield intervened; "
        "needs the shield",
    )

    ALGO: ClassVar[str] = ""

    def sb3_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of the stable-baselines3 constructor (besides policy, env, seed, verbose)."""
        kwargs = {k: getattr(self, k) for k in self.SB3_KEYS}
        kwargs["policy_kwargs"] = {"net_arch": list(self.net_arch)}
        return kwargs


@dataclass(frozen=True)
class PPOConfig(TrainConfig):
    """PPO (on-policy); see stable-baselines3 ``PPO`` for the meaning of each field."""

    ALGO: ClassVar[str] = "ppo"
    default_config: ClassVar[str | None] = "ppo"
    SB3_KEYS: ClassVar[tuple[str, ...]] = TrainConfig.SB3_KEYS + (
        "n_steps",
        "n_epochs",
        "gae_lambda",
        "clip_range",
        "ent_coef",
        "vf_coef",
        "max_grad_norm",
    )

    algo: str = param("ppo", choices=("ppo",), doc="algorithm this file configures")
    n_steps: int = param(2048, unit="steps", low=8, high=1_000_000, doc="rollout length per env per update")
    n_epochs: int = param(10, unit="-", low=1, high=1000, doc="passes over each rollout")
    gae_lambda: float = param(0.95, unit="-", low=0.0, high=1.0, doc="GAE lambda")
    clip_range: float = param(0.2, unit="-", low=0.0, high=1.0, low_open=True, doc="PPO ratio clip")
    ent_coef: float = param(0.0, unit="-", low=0.0, high=1.0, doc="entropy bonus weight")
    vf_coef: float = param(0.5, unit="-", low=0.0, high=10.0, doc="value loss weight")
    max_grad_norm: float = param(0.5, unit="-", low=0.0, high=100.0, low_open=True, doc="gradient clip")
    log_std_init: float = param(
        0.0, unit="-", low=-5.0, high=2.0, doc="initial log std of the Gaussian policy (normalised action units)"
    )

    def _validate(self) -> None:
        super()._validate()
        if self.stored_action != "proposed":
            raise ValueError(
                f"PPOConfig.stored_action = {self.stored_action!r}: PPO supports 'proposed' only. Its ratio "
                "pi_new(a)/pi_old(a) and its log-probabilities belong to the action the policy sampled; the "
                "executed action was drawn from the shield's remapping of pi_old, not from pi_old, so training "
                "on it would bias the ratio. Use sac or td3 for stored_action: executed"
            )

    def sb3_kwargs(self) -> dict[str, Any]:
        kwargs = super().sb3_kwargs()
        kwargs["policy_kwargs"]["log_std_init"] = self.log_std_init
        return kwargs


@dataclass(frozen=True)
class _OffPolicyConfig(TrainConfig):
    """Fields SAC and TD3 share (replay buffer, update schedule, target-network averaging)."""

    SB3_KEYS: ClassVar[tuple[str, ...]] = TrainConfig.SB3_KEYS + (
        "buffer_size",
        "learning_starts",
        "train_freq",
        "gradient_steps",
        "tau",
    )

    batch_size: int = param(256, unit="-", low=1, high=1_000_000, doc="minibatch size")
    buffer_size: int = param(300_000, unit="steps", low=1, high=10**8, doc="replay buffer capacity")
    learning_starts: int = param(5_000, unit="steps", low=0, high=10**8, doc="random steps before learning")
    train_freq: int = param(1, unit="steps", low=1, high=100_000, doc="env steps between updates")
    gradient_steps: int = param(
        1, unit="-", low=-1, high=100_000, doc="gradient steps per update (-1: as many as steps)"
    )
    tau: float = param(0.005, unit="-", low=0.0, high=1.0, low_open=True, doc="Polyak averaging of the targets")
    net_arch: tuple[int, ...] = param((256, 256), unit="-", low=1, high=4096, doc="hidden layer sizes")


@dataclass(frozen=True)
class SACConfig(_OffPolicyConfig):
    """SAC; ``ent_coef`` is a number or 'auto' (learned)."""

    ALGO: ClassVar[str] = "sac"
    default_config: ClassVar[str | None] = "sac"
    SB3_KEYS: ClassVar[tuple[str, ...]] = _OffPolicyConfig.SB3_KEYS + ("ent_coef",)

    algo: str = param("sac", choices=("sac",), doc="algorithm this file configures")
    ent_coef: str = param("auto", doc="entropy weight: 'auto', 'auto_0.1' or a number written as a string")

    def _validate(self) -> None:
        super()._validate()
        if not self.ent_coef.startswith("auto"):
            try:
                value = float(self.ent_coef)
            except ValueError:
                raise ValueError(
                    f"SACConfig.ent_coef = {self.ent_coef!r} must be 'auto', 'auto_<init>' or a number >= 0"
                ) from None
            if value < 0:
                raise ValueError(f"SACConfig.ent_coef = {value:g} must be >= 0")

    def sb3_kwargs(self) -> dict[str, Any]:
        kwargs = super().sb3_kwargs()
        if not self.ent_coef.startswith("auto"):
            kwargs["ent_coef"] = float(self.ent_coef)
        return kwargs


@dataclass(frozen=True)
class TD3Config(_OffPolicyConfig):
    """TD3; exploration by Gaussian action noise of ``action_noise_std`` (normalised action units)."""

    ALGO: ClassVar[str] = "td3"
    default_config: ClassVar[str | None] = "td3"
    SB3_KEYS: ClassVar[tuple[str, ...]] = _OffPolicyConfig.SB3_KEYS + ("policy_delay",)

    algo: str = param("td3", choices=("td3",), doc="algorithm this file configures")
    policy_delay: int = param(2, unit="-", low=1, high=100, doc="critic updates per actor update")
    action_noise_std: float = param(
        0.1, unit="-", low=0.0, high=1.0, doc="std of the Gaussian exploration noise (normalised action)"
    )


#: algorithm name -> its config class.
TRAIN_CONFIGS: dict[str, type[TrainConfig]] = {"ppo": PPOConfig, "sac": SACConfig, "td3": TD3Config}


def load_train_config(algo: str, path: str | Path | None = None, **overrides: Any) -> TrainConfig:
    """The training config of an algorithm: the bundled ``configs/train/<algo>.yaml`` or a YAML path.

    Parameters
    ----------
    algo : str
        ``ppo``, ``sac`` or ``td3``.
    path : str or Path, optional
        A YAML file (keys = fields of the algorithm's config class); the bundled one if None.
    **overrides
        Fields to change after loading (validated again), e.g. ``batch_size``.
    """
    if algo not in TRAIN_CONFIGS:
        raise ValueError(f"unknown algo {algo!r}; known: {', '.join(TRAIN_CONFIGS)}")
    cls = TRAIN_CONFIGS[algo]
    cfg = cls.load(None if path is None else Path(path))
    known = {f.name for f in fields(cls)}
    for key in overrides:
        if key not in known:
            raise ValueError(f"{cls.__name__}: unknown key {key!r}; known keys: {', '.join(sorted(known))}")
    return cfg.replace(**overrides) if overrides else cfg
