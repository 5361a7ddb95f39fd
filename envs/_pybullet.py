"""PyBullet, imported and connected without its banner.

Importing pybullet prints ``pybullet build time: ...`` on the C-level standard streams (stderr in this
build; older builds print it on stdout at the first ``connect``), which would land in the middle of the
CLI's tables, in anything piped from it and at the top of every pytest run.

* The import runs with file descriptors 1 and 2 pointed at a temporary file; afterwards every line of it
  except the banner is written to stderr, so nothing else the import prints (a warning, an error) is lost.
* :func:`connect_quietly` runs the connect with file descriptor 1 pointed at /dev/null and leaves stderr
  alone: a failing GUI connect (no X server) prints its reason on stderr and then exits the process from
  C, so nothing captured there could be shown afterwards.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import tempfile
from collections.abc import Iterator

__all__ = ["pybullet", "connect_quietly"]

_BANNER = b"pybullet build time:"


def _flush_c_stdio() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def _redirected(fds: tuple[int, ...], target: int) -> Iterator[None]:
    """Point the file descriptors ``fds`` at ``target`` for the block (C and Python buffers flushed on both
    sides); descriptors that do not exist are left alone."""
    sys.stdout.flush()
    sys.stderr.flush()
    _flush_c_stdio()
    saved: list[tuple[int, int]] = []
    try:
        for fd in fds:
            try:
                saved.append((fd, os.dup(fd)))
            except OSError:  # no such stream: nothing to protect
                continue
            os.dup2(target, fd)
        yield
    finally:
        _flush_c_stdio()
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)


@contextlib.contextmanager
def _banner_filtered() -> Iterator[None]:
    """Capture fds 1 and 2 for the block; then write what was printed, minus the banner, to stderr."""
    with tempfile.TemporaryFile() as captured:
        try:
            with _redirected((1, 2), captured.fileno()):
                yield
        finally:
            captured.seek(0)
            rest = [line for line in captured.read().splitlines(keepends=True) if not line.startswith(_BANNER)]
            if rest:
                sys.stderr.write(b"".join(rest).decode(errors="replace"))
                sys.stderr.flush()


with _banner_filtered():
    import pybullet


def connect_quietly(mode: int) -> int:
    """``pybullet.connect(mode)`` with anything it prints on stdout discarded; returns the client id."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        with _redirected((1,), devnull):
            return pybullet.connect(mode)
    finally:
        os.close(devnull)
