"""Progress bars on stderr: one helper for the commands (``aca-gym compare``, ``attack``) and the long
benchmarks in ``benchmarks/`` (each with ``--no-progress``).

Importing this module imports nothing heavy (tqdm is imported when a bar opens).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

__all__ = ["step_bar", "add_progress_argument"]


def step_bar(enabled: bool, total: int, desc: str, unit: str = "ep") -> Callable[..., None]:
    """``step(n)`` advances a tqdm bar on stderr by ``n``; ``step(n, postfix="...")`` also sets the text
    after it; ``step(0, close=True)`` closes it (as ``aca-gym evaluate``'s bar: on unless ``--no-progress``).
    Disabled: does nothing."""
    if not enabled:
        return lambda n, close=False, postfix=None: None
    from tqdm import tqdm

    bar = tqdm(total=total, file=sys.stderr, unit=unit, leave=False, desc=desc)

    def step(n: int, close: bool = False, postfix: str | None = None) -> None:
        if postfix is not None:
            bar.set_postfix_str(postfix, refresh=False)
        bar.update(n)
        if close:
            bar.close()

    return step


def add_progress_argument(parser: argparse.ArgumentParser) -> None:
    """``--no-progress`` (``args.no_progress``): no progress bar on stderr."""
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
