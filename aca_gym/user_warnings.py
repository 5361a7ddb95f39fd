"""Warnings that point at the user's line, not at the library frame that raised them.

A warning raised deep inside a call chain (``ACAShield(env)`` -> the model registry -> the identification) with a
fixed ``stacklevel`` names a library file, so ``python -W error::UserWarning:my_script`` and the printed location
miss the user's code.  :func:`warn_user` walks out of this package's folders (``aca_gym``, ``aca_gym.shields``,
``aca_gym.agents``, ``aca_gym.envs``) and gymnasium's, and warns at the first frame outside them.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import sys
import warnings

__all__ = ["warn_user"]

_PACKAGES = ("aca_gym", "aca_gym.shields", "aca_gym.agents", "aca_gym.envs", "gymnasium")


@functools.lru_cache(maxsize=1)
def _library_folders() -> tuple[str, ...]:
    folders = []
    for name in _PACKAGES:
        try:
            spec = importlib.util.find_spec(name)
        except ModuleNotFoundError:
            continue
        for location in (spec.submodule_search_locations or []) if spec is not None else []:
            folders.append(os.path.join(os.path.realpath(location), ""))
    return tuple(folders)


def warn_user(message: str, category: type[Warning] = UserWarning) -> None:
    """``warnings.warn(message, category)`` at the first caller outside the library."""
    folders = _library_folders()
    frame = sys._getframe(1)  # warn_user's caller: stacklevel 2
    level = 2
    while frame is not None and os.path.realpath(frame.f_code.co_filename).startswith(folders):
        frame = frame.f_back
        level += 1
    warnings.warn(message, category, stacklevel=level)
