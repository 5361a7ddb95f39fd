"""PyBullet, connected without its banner.

The first ``pybullet.connect`` of a process prints ``pybullet build time: ...`` on the C-level standard
output, which would land in the middle of the CLI's tables and in anything piped from it.  The env
connects through :func:`connect_quietly`, which runs the connect with file descriptor 1 pointed at
/dev/null and flushes C's buffers before restoring it.
"""

from __future__ import annotations

import ctypes
import contextlib
import os
import sys
from typing import Iterator

__all__ = ["pybullet", "connect_quietly"]


def _flush_c_stdio() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def _c_stdout_discarded() -> Iterator[None]:
    """Point file descriptor 1 at /dev/null for the block (C buffers flushed on both sides)."""
    sys.stdout.flush()
    _flush_c_stdio()
    try:
        saved = os.dup(1)
    except OSError:  # no usable stdout: nothing to protect
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
        _flush_c_stdio()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


with _c_stdout_discarded():
    import pybullet


def connect_quietly(mode: int) -> int:
    """``pybullet.connect(mode)`` with its banner discarded; returns the physics client id."""
    with _c_stdout_discarded():
        return pybullet.connect(mode)
