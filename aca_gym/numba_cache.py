"""A numba cache folder per version of the compiled sources, so that no stale machine code is ever loaded.

numba's on-disk cache (``@njit(cache=True)``) checks only the source file of the function it loads.  The
shield's kernels inline functions of other modules (the model's RK4 step into the iteration and the
fallback), so after an edit of ``shields/model.py`` the cached iteration kept the old model: wrong numbers
or a crash (``NRT_adapt_ndarray_to_python``), and once a red team's collisions that the code did not have.
:func:`use_versioned_cache` points numba at ``<cache>/<hash of every compiled source>`` before numba is
first imported, so any edit of any compiled file starts a fresh folder.  A ``NUMBA_CACHE_DIR`` set by the
user gets the same per-version subfolder.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path
from typing import Any

__all__ = ["use_versioned_cache", "compiled_sources_digest", "cache_is_cold", "announce_cold_cache"]

_ROOT = Path(__file__).resolve().parent.parent
#: The folders whose modules hold ``@njit(cache=True)`` kernels (installed as aca_gym.shields / aca_gym.envs).
_COMPILED_PACKAGES = ("shields", "envs")


def compiled_sources_digest() -> str:
    """A short hash of every module of the packages with compiled kernels (names and contents)."""
    import aca_gym

    digest = hashlib.sha256()
    for package in _COMPILED_PACKAGES:
        spec_dir = Path(aca_gym.__file__).resolve().parent / package
        folder = spec_dir if spec_dir.is_dir() else _ROOT / package
        for path in sorted(folder.rglob("*.py")):
            digest.update(path.relative_to(folder).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def use_versioned_cache() -> str | None:
    """Set ``NUMBA_CACHE_DIR`` to a folder of this version of the compiled sources; return it.

    Does nothing (returns None) once numba is imported, since it reads the variable only then.  The base is
    ``NUMBA_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/aca_gym/numba`` (``~/.cache/aca_gym/numba``)."""
    if "numba" in sys.modules:
        return None
    base = os.environ.get("NUMBA_CACHE_DIR") or str(
        Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "aca_gym" / "numba"
    )
    marker = "aca_gym-"
    if Path(base).name.startswith(marker):  # already versioned (e.g. a worker process inherits the variable)
        base = str(Path(base).parent)
    folder = str(Path(base) / f"{marker}{compiled_sources_digest()}")
    os.environ["NUMBA_CACHE_DIR"] = folder
    return folder


def _cache_folder() -> Path | None:
    folder = os.environ.get("NUMBA_CACHE_DIR")
    return Path(folder) if folder else None


def cache_is_cold() -> bool:
    """Whether the shield's kernels have no cached machine code yet: no numba index file (``*.nbi``) of a
    ``shields`` module in this version's cache folder (a directory listing, no numba import)."""
    folder = _cache_folder()
    if folder is None or not folder.is_dir():
        return True
    return not any(folder.glob("shields_*/*.nbi"))


def announce_cold_cache(stream: Any = None) -> bool:
    """Print once, on ``stream`` (stderr), that the shield's kernels compile now, if the cache is cold;
    return whether it printed.  Silent in child processes (backend and vector-env workers): the command's
    own process says it once."""
    global _ANNOUNCED
    import multiprocessing

    if _ANNOUNCED or multiprocessing.parent_process() is not None or not cache_is_cold():
        return False
    _ANNOUNCED = True
    (stream or sys.stderr).write(
        f"compiling the shield's kernels once (about a minute; cached afterwards in {_cache_folder()})\n"
    )
    return True


_ANNOUNCED = False
