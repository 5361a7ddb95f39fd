"""Resolve a ``--policy`` argument: a scripted operator name, ``pretrained``, an SB3 model zip, or a recorded
flight (``FLIGHT.json`` from ``aca-gym fly --record``), flown open loop.

Everything returned has SB3's ``predict`` signature, so :mod:`aca_gym.agents.evaluation` treats all alike.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from aca_gym.agents.operators import OPERATORS, make_operator
from aca_gym.agents.safe_load import load_model, zip_algo
from aca_gym.constants import ALGOS

__all__ = [
    "ALGOS",
    "PRETRAINED",
    "policy_catalog",
    "format_policy_catalog",
    "pretrained_path",
    "load_policy",
    "detect_algo",
    "load_sb3_model",
    "check_policy",
    "sidecar_path",
    "obs_norm_dict",
    "TrainedPolicy",
    "flight_policy",
]

#: The name of the committed agent (``agents/pretrained/model.zip``).
PRETRAINED = "pretrained"


def pretrained_path() -> Path:
    """Path of the committed pretrained model (``aca_gym.agents.pretrained/model.zip``)."""
    return Path(__file__).resolve().parent / "pretrained" / "model.zip"


def policy_catalog() -> list[tuple[str, str]]:
    """``(name, one-line description)`` of every policy ``--policy`` accepts by name."""
    rows = [(name, cls.summary) for name, cls in OPERATORS.items()]
    status = "" if pretrained_path().is_file() else " (not committed yet)"
    rows.append((PRETRAINED, f"the committed SB3 agent trained under the shield on 'default'{status}"))
    rows.append(("PATH.zip", "an SB3 model saved by aca-gym train (algorithm read from the file, or --algo)"))
    rows.append(("FLIGHT.json", "a flight recorded by aca-gym fly --record, its commands replayed open loop"))
    return rows


def format_policy_catalog(rows: list[tuple[str, str]] | None = None) -> str:
    """The lines ``aca-gym policies`` prints: each name padded to the longest, so the descriptions align.

    Parameters
    ----------
    rows : list of (str, str), optional
        ``(name, description)`` pairs; :func:`policy_catalog` by default.
    """
    rows = policy_catalog() if rows is None else rows
    width = max((len(name) for name, _ in rows), default=0)
    return "\n".join(f"{name.ljust(width)}  {summary}" for name, summary in rows)


def detect_algo(path: str | Path) -> str:
    """The algorithm of an SB3 model zip (``ppo``, ``sac`` or ``td3``), read from its JSON ``data`` entry
    without unpickling anything (:func:`aca_gym.agents.safe_load.zip_algo`).

    Raises
    ------
    ValueError
        If the file is not an SB3 zip or does not hold the ``MlpPolicy`` of a known algorithm.
    """
    return zip_algo(path)


def sidecar_path(model_path: str | Path) -> Path:
    """``<model>.policy.json`` beside a model zip: how the model must be run (action repeat, observation
    normalisation), written by ``aca-gym train`` when either differs from the plain env."""
    model_path = Path(model_path)
    return model_path.with_name(model_path.stem + ".policy.json")


def obs_norm_dict(vec_normalize: Any) -> dict[str, Any]:
    """The observation statistics of an SB3 ``VecNormalize`` as plain JSON data."""
    return {
        "mean": vec_normalize.obs_rms.mean.tolist(),
        "var": vec_normalize.obs_rms.var.tolist(),
        "epsilon": float(vec_normalize.epsilon),
        "clip_obs": float(vec_normalize.clip_obs),
    }


class TrainedPolicy:
    """An SB3 model run the way it was trained: observations normalised, each action held for k steps.

    Normalisation is SB3's ``VecNormalize``: ``clip((obs - mean) / sqrt(var + epsilon), -clip_obs,
    clip_obs)``.  With ``action_repeat = k`` the model decides every k-th control step (0.02 s each) and its
    action is held in between; ``episode_start`` restarts the count.

    Parameters
    ----------
    model : stable_baselines3 BaseAlgorithm
    action_repeat : int
        Control steps per decision (>= 1).
    obs_norm : dict, optional
        ``mean``, ``var``, ``epsilon``, ``clip_obs`` (see :func:`obs_norm_dict`).
    """

    def __init__(self, model: Any, action_repeat: int = 1, obs_norm: dict[str, Any] | None = None):
        if not isinstance(action_repeat, int) or action_repeat < 1:
            raise ValueError(f"action_repeat must be an integer >= 1, got {action_repeat!r}")
        self.model = model
        self.observation_space = model.observation_space
        self.action_repeat = action_repeat
        self.obs_norm = obs_norm
        if obs_norm is not None:
            self.mean = np.asarray(obs_norm["mean"], dtype=np.float64)
            self.scale = np.sqrt(np.asarray(obs_norm["var"], dtype=np.float64) + float(obs_norm["epsilon"]))
            self.clip = float(obs_norm["clip_obs"])
            if self.mean.shape != model.observation_space.shape:
                raise ValueError(
                    f"observation statistics of shape {self.mean.shape} do not fit the model's "
                    f"observations {model.observation_space.shape}"
                )
        self._held: np.ndarray | None = None
        self._count = 0

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        if episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0]):
            self._held, self._count = None, 0
        if self._held is None or self._count % self.action_repeat == 0:
            obs = np.asarray(observation, dtype=np.float64)
            if self.obs_norm is not None:
                obs = np.clip((obs - self.mean) / self.scale, -self.clip, self.clip)
            self._held, state = self.model.predict(
                obs.astype(np.float32), state=state, episode_start=episode_start, deterministic=deterministic
            )
        self._count += 1
        return self._held, state


def load_sb3_model(path: str | Path, algo: str | None = None, env: Any = None) -> Any:
    """Load an SB3 model zip on the CPU for ``predict``, unpickling nothing from it
    (:func:`aca_gym.agents.safe_load.load_model`; ``algo``, if given, must be the one the zip holds).

    If ``<model>.policy.json`` lies beside it (see :func:`sidecar_path`), the model is wrapped in
    :class:`TrainedPolicy` so that it runs as it was trained.

    Parameters
    ----------
    env : gymnasium.Env, optional
        The env the model will fly; its spaces are checked against the zip's and replace them.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"model file {path} does not exist")
    model = load_model(path, env, algo)
    sidecar = sidecar_path(path)
    if sidecar.is_file():
        try:
            spec = json.loads(sidecar.read_text(encoding="utf-8"))
        except ValueError as exc:
            raise ValueError(f"{sidecar} is not valid JSON ({exc})") from None
        return TrainedPolicy(model, action_repeat=int(spec.get("action_repeat", 1)), obs_norm=spec.get("obs_norm"))
    return model


def check_policy(name: str, algo: str | None = None) -> Path | None:
    """Validate a ``--policy`` value before anything runs: None for an operator, else the model path.

    Raises
    ------
    ValueError
        Unknown name, a model file that is not there or not an SB3 zip, or an unknown ``algo``.
    """
    if name in OPERATORS:
        return None
    if name.endswith(".json"):
        from aca_gym.agents.flight import load_flight

        load_flight(name)
        if algo is not None:
            raise ValueError(f"algo = {algo!r} does not apply to a flight record ({name}): it is no model zip")
        return Path(name)
    if name == PRETRAINED:
        path = pretrained_path()
        if not path.is_file():
            raise ValueError(f"the pretrained model {path} is not there (train one with aca-gym train)")
    elif name.endswith(".zip"):
        path = Path(name)
        if not path.is_file():
            raise ValueError(f"model file {path} does not exist")
    else:
        raise ValueError(
            f"unknown policy {name!r}; known: {', '.join(OPERATORS)}, {PRETRAINED}, a PATH.zip or a FLIGHT.json "
            f"(see aca-gym policies)"
        )
    if algo is not None and algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; known: {', '.join(ALGOS)}")
    stored = detect_algo(path)
    if algo is not None and algo != stored:
        raise ValueError(f"{path} holds a {stored.upper()} model, not {algo.upper()}")
    return path


def load_policy(name: str, env: Any, *, algo: str | None = None, seed: int | None = None) -> Any:
    """The policy named by ``--policy``, ready to ``predict`` in ``env``.

    Parameters
    ----------
    name : str
        An operator name (:data:`~aca_gym.agents.operators.OPERATORS`), ``pretrained``, a ``.zip`` path or a
        flight record ``.json`` (:func:`flight_policy`).
    env : gymnasium.Env
        The env it will fly (operators read its room and command limits).
    algo : str, optional
        Algorithm of a model zip if it cannot be read from the file.
    seed : int, optional
        Seed of an operator's random choices (the evaluation loop reseeds it per episode).

    Raises
    ------
    ValueError
        Unknown name, missing file, or a model whose spaces do not match the env.
    """
    if name in OPERATORS:
        return make_operator(name, env.unwrapped.room, env.unwrapped.command_limits, seed=seed)
    if name.endswith(".json"):
        return flight_policy(name)
    path = check_policy(name, algo)
    return load_sb3_model(path, algo, env)


def flight_policy(path: str | Path) -> Any:
    """A recorded flight as an open-loop operator: its ``actions`` (the operator's commands, not the
    shield's output) one per control step from each episode's start, then hover (the zero command).

    Each episode of an evaluation starts where its own seed puts it, so a flight joins the batteries as
    "this stick input, from anywhere"; ``aca-gym replay FLIGHT.json`` flies it from its recorded start.
    """
    from aca_gym.agents.adversary import SequencePilot
    from aca_gym.agents.flight import flight_actions, load_flight

    return SequencePilot(flight_actions(load_flight(path)))
