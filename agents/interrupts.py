"""Ctrl-C between steps: SIGINT is deferred while episodes are flown, so it never lands inside compiled code.

A KeyboardInterrupt raised inside a numba or torch call can surface as ``SystemError: ... returned a
result with an exception set``.  :class:`DeferredInterrupt` replaces the SIGINT handler by one that only
sets a flag; the episode loop calls :meth:`DeferredInterrupt.check` between steps, which raises
KeyboardInterrupt there, in plain Python.  A second Ctrl-C raises at once (the user insists).  The old
handler is restored on exit.  Outside the main thread (where handlers cannot be set) it does nothing.
"""

from __future__ import annotations

import signal
import threading
from types import FrameType, TracebackType
from typing import Any

__all__ = ["DeferredInterrupt", "active_interrupt"]

#: The installed DeferredInterrupts, innermost last (episode loops check the innermost, :func:`active_interrupt`).
_ACTIVE: list[DeferredInterrupt] = []


def active_interrupt() -> DeferredInterrupt | None:
    """The innermost installed :class:`DeferredInterrupt` of this process, or None: an episode loop given no
    ``interrupt`` checks this one, so a command that defers Ctrl-C stops between the steps of any episode."""
    return _ACTIVE[-1] if _ACTIVE else None


class DeferredInterrupt:
    """Context manager deferring SIGINT to the next :meth:`check` (see the module docstring).

    Parameters
    ----------
    signum : int
        The signal deferred (``signal.SIGINT``; ``aca-gym fly`` also defers ``signal.SIGTERM``).
    """

    def __init__(self, signum: int = signal.SIGINT) -> None:
        self.signum = signum
        self.requested = False
        self._old: Any = None
        self._installed = False

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self) -> DeferredInterrupt:
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(self.signum, self._handler)
            self._installed = True
            _ACTIVE.append(self)
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._installed:
            signal.signal(self.signum, self._old)
            self._installed = False
            _ACTIVE.remove(self)

    def check(self) -> None:
        """Raise KeyboardInterrupt if Ctrl-C was pressed since entering."""
        if self.requested:
            raise KeyboardInterrupt
