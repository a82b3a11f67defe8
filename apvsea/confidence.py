"""95 % confidence intervals of the campaign's rates (small pure functions on counts).

* a proportion ``k / n`` (miss, isolation, unsafe rates): Clopper-Pearson, the exact
  binomial interval ``[B(a/2; k, n-k+1), B(1-a/2; k+1, n-k)]`` with ``B`` the beta quantile;
* a rate of events per unit of exposure (false alarms per hour): the exact Poisson
  (Garwood) interval ``[chi2(a/2; 2k)/2, chi2(1-a/2; 2k+2)/2] / exposure``.

Both are conservative (coverage >= the level) and stay meaningful at ``k = 0``, where a
normal approximation collapses to ``[0, 0]``: 0 events in ``n`` trials still allow a rate up
to ``1 - (a/2)^(1/n)`` (about ``3.7 / n`` at 95 %).
"""
from __future__ import annotations

import math

from scipy.stats import beta, chi2

LEVEL = 0.95


def clopper_pearson(k: int, n: int, level: float = LEVEL) -> list[float]:
    """Exact ``level`` interval [low, high] of a binomial proportion with ``k`` successes in
    ``n`` trials (both [nan, nan] if ``n = 0``)."""
    if n <= 0:
        return [math.nan, math.nan]
    if not 0 <= k <= n:
        raise ValueError(f"k = {k} is not within 0..n = {n}")
    a = 1.0 - level
    low = 0.0 if k == 0 else float(beta.ppf(a / 2, k, n - k + 1))
    high = 1.0 if k == n else float(beta.ppf(1 - a / 2, k + 1, n - k))
    return [low, high]


def poisson_rate(k: int, exposure: float, level: float = LEVEL) -> list[float]:
    """Exact ``level`` interval [low, high] of a Poisson rate with ``k`` events in
    ``exposure`` (e.g. hours: the interval is then per hour; [nan, nan] if exposure is 0)."""
    if exposure <= 0:
        return [math.nan, math.nan]
    if k < 0:
        raise ValueError(f"k = {k} is negative")
    a = 1.0 - level
    low = 0.0 if k == 0 else float(chi2.ppf(a / 2, 2 * k)) / 2
    high = float(chi2.ppf(1 - a / 2, 2 * k + 2)) / 2
    return [low / exposure, high / exposure]
