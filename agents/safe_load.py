"""Load an SB3 model zip for evaluation without unpickling anything from it.

An SB3 zip holds ``data`` (JSON; entries SB3 could not write as JSON are cloudpickle blobs under a
``":serialized:"`` key, which ``BaseAlgorithm.load`` would unpickle, running whatever code they name) and
the network weights as ``*.pth`` (read by ``torch.load(weights_only=True)``, which loads tensors only).
:func:`load_model` reads ``data`` as JSON and gives SB3 a ``custom_objects`` entry for every pickled key,
so SB3's ``json_to_data`` unpickles none of them:

* ``policy_class``: the algorithm's ``MlpPolicy`` class, after checking that the zip names its module;
* ``observation_space``, ``action_space``: the env's, after checking the JSON description (shape, dtype;
  the action bounds) against them;
* ``learning_rate``, ``lr_schedule``, ``clip_range``, ``clip_range_vf``, ``train_freq``: fixed
  placeholders (an evaluation does not train; a model loaded here is for ``predict`` only);
* every other pickled entry (rollout state, episode buffers, action noise, the replay buffer class): None.

A zip whose ``policy_kwargs`` is pickled (custom network classes) is refused.
"""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from aca_gym.constants import ALGOS

__all__ = ["read_model_data", "zip_algo", "safe_custom_objects", "load_model"]

#: The module of each algorithm's ``MlpPolicy`` as stored in ``data["policy_class"]["__module__"]``.
_POLICY_MODULES = {
    "ppo": "stable_baselines3.common.policies",
    "sac": "stable_baselines3.sac.policies",
    "td3": "stable_baselines3.td3.policies",
}
_PLACEHOLDERS: dict[str, Any] = {
    "learning_rate": 0.0,
    "lr_schedule": 0.0,
    "clip_range": 0.2,
    "clip_range_vf": None,
    "train_freq": (1, "step"),
}


def _is_pickled(item: Any) -> bool:
    return isinstance(item, dict) and ":serialized:" in item


def read_model_data(path: str | Path) -> dict[str, Any]:
    """The JSON ``data`` entry of an SB3 model zip (pickled entries left as their JSON description).

    Raises
    ------
    ValueError
        If the file is not a zip or has no readable ``data`` entry.
    """
    try:
        with zipfile.ZipFile(path) as zf:
            data = json.loads(zf.read("data"))
    except (zipfile.BadZipFile, KeyError, ValueError, OSError) as exc:
        raise ValueError(f"{path} is not a stable-baselines3 model zip ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} is not a stable-baselines3 model zip (its data entry is not a JSON object)")
    return data


def zip_algo(path: str | Path, data: dict[str, Any] | None = None) -> str:
    """The algorithm (``ppo``, ``sac`` or ``td3``) whose ``MlpPolicy`` an SB3 zip stores.

    Raises
    ------
    ValueError
        If the policy class is not the ``MlpPolicy`` module of one of :data:`aca_gym.constants.ALGOS`.
    """
    data = read_model_data(path) if data is None else data
    policy = data.get("policy_class")
    module = policy.get("__module__") if isinstance(policy, dict) else None
    for algo, expected in _POLICY_MODULES.items():
        if module == expected:
            return algo
    raise ValueError(
        f"cannot tell the algorithm of {path} (policy module {module!r}); aca-gym loads the "
        f"MlpPolicy of {', '.join(ALGOS)} only"
    )


def _array(text: Any) -> np.ndarray | None:
    """A numpy array from its printed form (``"[-1. -1. -1.]"``), or None if it cannot be read back."""
    if not isinstance(text, str) or "..." in text:
        return None
    try:
        return np.array([float(t) for t in re.sub(r"[\[\]\n,]", " ", text).split()])
    except ValueError:
        return None


def _check_box(path: Any, what: str, stored: Any, space: Any, *, bounds: bool) -> None:
    """Compare a zip's JSON description of a Box with the env's space."""
    if not isinstance(stored, dict) or "Box" not in str(stored.get(":type:", "")):
        kind = stored.get(":type:") if isinstance(stored, dict) else stored
        raise ValueError(f"{path}: its {what} space is not a gymnasium Box ({kind!r})")
    shape = tuple(stored.get("_shape") or ())
    if shape != tuple(space.shape) or str(stored.get("dtype")) != str(space.dtype):
        raise ValueError(
            f"{path} expects {what} of shape {shape} ({stored.get('dtype')}), the env gives "
            f"{tuple(space.shape)} ({space.dtype}) (trained on another scenario or vehicle?)"
        )
    if bounds:
        for key in ("low", "high"):
            values = _array(stored.get(key))
            expected = np.asarray(getattr(space, key), dtype=np.float64).reshape(-1)
            if values is None or values.shape != expected.shape or not np.allclose(values, expected):
                raise ValueError(
                    f"{path}: its {what} bounds ({key} {stored.get(key)!r}) differ from the env's ({expected.tolist()})"
                )


def _box(path: Any, what: str, stored: Any) -> Any:
    """A gymnasium Box rebuilt from a zip's JSON description of it (no unpickling)."""
    import gymnasium as gym

    try:
        shape = tuple(int(n) for n in stored["_shape"])
        low, high = _array(stored.get("low")), _array(stored.get("high"))
        dtype = np.dtype(str(stored["dtype"]))
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"{path}: cannot read its {what} space from the zip's description") from None
    size = int(np.prod(shape))
    low = low.reshape(shape) if low is not None and low.size == size else np.full(shape, -np.inf)
    high = high.reshape(shape) if high is not None and high.size == size else np.full(shape, np.inf)
    low, high = low.astype(dtype), high.astype(dtype)
    return gym.spaces.Box(low=low, high=high, shape=shape, dtype=dtype)


def safe_custom_objects(path: str | Path, data: dict[str, Any], algo: str, env: Any = None) -> dict[str, Any]:
    """``custom_objects`` for ``SB3.load`` that replace every pickled entry of ``data`` (module docstring).

    Parameters
    ----------
    data : dict
        :func:`read_model_data` of ``path``.
    algo : str
        The algorithm the zip holds (:func:`zip_algo`).
    env : gymnasium.Env, optional
        The env the model will fly; its spaces replace the stored ones.  Without it the spaces are rebuilt
        from the zip's JSON description.
    """
    import stable_baselines3 as sb3

    if _is_pickled(data.get("policy_kwargs")):
        raise ValueError(
            f"{path}: its policy_kwargs are pickled (custom classes); aca-gym loads only models "
            f"whose policy_kwargs are plain JSON"
        )
    if env is None:
        observation_space = _box(path, "observation", data.get("observation_space"))
        action_space = _box(path, "action", data.get("action_space"))
    else:
        observation_space, action_space = env.observation_space, env.action_space
    _check_box(path, "observations", data.get("observation_space"), observation_space, bounds=False)
    _check_box(path, "actions", data.get("action_space"), action_space, bounds=True)
    objects: dict[str, Any] = {key: None for key, item in data.items() if _is_pickled(item)}
    objects.update({k: v for k, v in _PLACEHOLDERS.items() if k in data})
    objects["policy_class"] = getattr(sb3, algo.upper()).policy_aliases["MlpPolicy"]
    objects["observation_space"] = observation_space
    objects["action_space"] = action_space
    return objects


def load_model(path: str | Path, env: Any = None, algo: str | None = None) -> Any:
    """Load an SB3 zip on the CPU for ``predict`` in ``env``, unpickling nothing (module docstring).

    Parameters
    ----------
    path : str or Path
        The model zip.
    env : gymnasium.Env, optional
        The env it will fly (its spaces are checked against the zip's); see :func:`safe_custom_objects`.
    algo : str, optional
        The algorithm the caller expects; a zip holding another one is refused, naming both.

    Raises
    ------
    ValueError
        Not an SB3 zip, another algorithm than ``algo``, spaces that do not fit the env, pickled
        ``policy_kwargs``, or weights that do not fit the network.
    """
    import stable_baselines3 as sb3

    data = read_model_data(path)
    stored = zip_algo(path, data)
    if algo is not None and algo != stored:
        raise ValueError(f"{path} holds a {stored.upper()} model, not {str(algo).upper()}")
    objects = safe_custom_objects(path, data, stored, env)
    try:
        return getattr(sb3, stored.upper()).load(str(path), device="cpu", custom_objects=objects)
    except (RuntimeError, KeyError, AssertionError) as exc:
        reason = " ".join(str(exc).split())[:300]
        raise ValueError(f"{path}: cannot load its {stored.upper()} network ({reason})") from None
