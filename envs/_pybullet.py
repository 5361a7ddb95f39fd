"""PyBullet, connected without its banner.

Importing pybullet and its first ``connect`` print ``pybullet build time: ...`` on the C-level standard
streams (stderr in this build), which would land in the middle of the CLI's tables, in anything piped
from it and at the top of every pytest run.  The module is imported, and the env connects through
:func:`connect_quietly`, with file descriptors 1 and 2 pointed at /dev/null (C's buffers flushed before
they are restored).  Nothing else runs in those blocks: a Python exception raised there propagates and
is printed after the streams are back.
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
def _c_output_discarded() -> Iterator[None]:
    """Point file descriptors 1 and 2 at /dev/null for the block (C buffers flushed on both sides)."""
    sys.stdout.flush()
    sys.stderr.flush()
    _flush_c_stdio()
    saved: list[tuple[int, int]] = []
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in (1, 2):
            try:
                saved.append((fd, os.dup(fd)))
            except OSError:  # no such stream: nothing to protect
                continue
            os.dup2(devnull, fd)
        yield
        _flush_c_stdio()
    finally:
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


with _c_output_discarded():
    import pybullet


def connect_quietly(mode: int) -> int:
    """``pybullet.connect(mode)`` with its banner discarded; returns the physics client id."""
    with _c_output_discarded():
        return pybullet.connect(mode)
