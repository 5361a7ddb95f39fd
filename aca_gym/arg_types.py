"""argparse ``type=`` parsers shared by every ``aca-gym`` subcommand (imports nothing but argparse).

Each turns a command-line string into a number or raises ``argparse.ArgumentTypeError`` with a message that
says what was wrong and what is allowed.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

__all__ = ["int_at_least", "float_at_least", "positive_float", "non_negative_float"]


def int_at_least(low: int) -> Callable[[str], int]:
    """A parser of integers >= ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{value} must be >= {low}")
        return value

    return parse


def float_at_least(low: float, *, strict: bool) -> Callable[[str], float]:
    """A parser of finite numbers > ``low`` (``strict``) or >= ``low``."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not (value > low if strict else value >= low) or value == float("inf"):
            raise argparse.ArgumentTypeError(f"{text} must be a finite number {'>' if strict else '>='} {low:g}")
        return value

    return parse


positive_float = float_at_least(0.0, strict=True)
non_negative_float = float_at_least(0.0, strict=False)
