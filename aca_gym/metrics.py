"""Episode statistics shared by the evaluation CLI, the benchmarks and the tests.

The safety claim of the project is a count: ``k`` collision episodes out of ``n``.  A count of zero is not
a probability of zero, so every report gives the one-sided 95% Clopper-Pearson upper confidence bound on
the per-episode collision probability alongside it (for ``k = 0`` this is ``1 - 0.05 ** (1 / n)``, about
``3 / n``: the "rule of three").
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

__all__ = ["binomial_upper_bound", "clopper_pearson_interval", "summarize", "format_fixed"]


def _binom_cdf(k: int, n: int, p: float) -> float:
    """P[X <= k] for X ~ Binomial(n, p)."""
    if p <= 0.0:
        return 1.0
    if p >= 1.0:
        return 1.0 if k >= n else 0.0
    log_p, log_q = math.log(p), math.log1p(-p)
    terms = [
        math.lgamma(n + 1) - math.lgamma(i + 1) - math.lgamma(n - i + 1) + i * log_p + (n - i) * log_q
        for i in range(k + 1)
    ]
    top = max(terms)
    return min(1.0, math.exp(top) * sum(math.exp(t - top) for t in terms))


def binomial_upper_bound(successes: int, trials: int, confidence: float = 0.95) -> float:
    """One-sided Clopper-Pearson upper confidence bound on a binomial probability.

    Parameters
    ----------
    successes : int
        Observed count ``k`` (e.g. collision episodes), ``0 <= k <= trials``.
    trials : int
        Number of trials ``n`` (episodes), ``n >= 1``.
    confidence : float
        Confidence level in (0, 1).

    Returns
    -------
    float
        The largest ``p`` with ``P[X <= k | p] >= 1 - confidence``; 1.0 when ``k == n``.
    """
    if not isinstance(trials, (int, np.integer)) or trials < 1:
        raise ValueError(f"trials must be an integer >= 1, got {trials!r}")
    if not isinstance(successes, (int, np.integer)) or not 0 <= successes <= trials:
        raise ValueError(f"successes must be an integer in [0, {trials}], got {successes!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    alpha = 1.0 - confidence
    if successes == trials:
        return 1.0
    if successes == 0:
        return 1.0 - alpha ** (1.0 / trials)
    lo, hi = successes / trials, 1.0
    for _ in range(100):  # bisection: the CDF falls monotonically in p
        mid = 0.5 * (lo + hi)
        if _binom_cdf(successes, trials, mid) > alpha:
            lo = mid
        else:
            hi = mid
    return hi


def clopper_pearson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Two-sided Clopper-Pearson confidence interval on a binomial probability.

    Each end is a one-sided bound at ``(1 + confidence) / 2`` (:func:`binomial_upper_bound`); the lower
    end is 0 when ``successes == 0`` and the upper end 1 when ``successes == trials``.

    Parameters
    ----------
    successes : int
        Observed count ``k``, ``0 <= k <= trials``.
    trials : int
        Number of trials ``n``, ``n >= 1``.
    confidence : float
        Confidence level in (0, 1).

    Returns
    -------
    tuple of float
        ``(lower, upper)``, probabilities in [0, 1].
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    one_sided = 0.5 * (1.0 + confidence)
    upper = binomial_upper_bound(successes, trials, one_sided)
    lower = 1.0 - binomial_upper_bound(trials - successes, trials, one_sided)
    return max(0.0, lower), upper


def summarize(values: Iterable[float]) -> dict[str, float]:
    """Mean, 95th percentile and maximum of a sample (0.0 for each if empty)."""
    arr = np.asarray(list(values), dtype=np.float64)
    if arr.size == 0:
        return {"mean": 0.0, "p95": 0.0, "max": 0.0}
    return {"mean": float(arr.mean()), "p95": float(np.percentile(arr, 95)), "max": float(arr.max())}


def format_fixed(value: float, digits: int = 3, width: int = 0) -> str:
    """``value`` with ``digits`` decimals, right-aligned in ``width``; a value that rounds to zero prints
    without a sign (``0.000``, never ``-0.000``)."""
    rounded = round(float(value), digits)
    if rounded == 0.0:
        rounded = 0.0  # drops the sign of -0.0
    return f"{rounded:>{width}.{digits}f}"
