"""Intervals for rates over clusters and sessions: Wilson's score interval for a proportion,
the bootstrap over clusters (a ratio of sums), the paired bootstrap over seeds and McNemar's
exact test for paired successes."""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import binom

Z95 = 1.959963984540054  # the normal quantile of 0.975
BOOTSTRAP_RESAMPLES = 4000


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson's score interval for successes out of n (0 to 1 when n is 0)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def bootstrap_ratio(numerators, denominators, seed: int = 0, resamples: int = BOOTSTRAP_RESAMPLES):
    """The 95% percentile interval of sum(numerators) / sum(denominators) with the units
    (clusters) resampled with replacement: berries of one cluster are not independent, so
    the cluster is what is drawn. None when there is nothing to resample."""
    num, den = np.asarray(numerators, float), np.asarray(denominators, float)
    if num.size == 0 or den.sum() == 0:
        return None
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, num.size, (resamples, num.size))
    totals = den[picks].sum(axis=1)
    ratios = num[picks].sum(axis=1)[totals > 0] / totals[totals > 0]
    low, high = np.percentile(ratios, [2.5, 97.5])
    return float(low), float(high)


def paired_bootstrap(a_num, a_den, b_num, b_den, seed: int = 0, resamples: int = BOOTSTRAP_RESAMPLES):
    """B's pooled rate less A's, and its 95% interval, resampling the paired units (seeds):
    unit k contributes a_num[k] / a_den[k] to A and b_num[k] / b_den[k] to B."""
    arrays = [np.asarray(x, float) for x in (a_num, a_den, b_num, b_den)]
    an, ad, bn, bd = arrays
    if an.size == 0 or ad.sum() == 0 or bd.sum() == 0:
        return None
    point = bn.sum() / bd.sum() - an.sum() / ad.sum()
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, an.size, (resamples, an.size))
    da, db = ad[picks].sum(axis=1), bd[picks].sum(axis=1)
    ok = (da > 0) & (db > 0)
    diffs = bn[picks].sum(axis=1)[ok] / db[ok] - an[picks].sum(axis=1)[ok] / da[ok]
    low, high = np.percentile(diffs, [2.5, 97.5])
    return float(point), float(low), float(high)


def mcnemar(only_a: int, only_b: int) -> float:
    """McNemar's exact two-sided p-value from the discordant pairs: units A got right and B
    did not, and the reverse (a binomial test of the smaller count at one half)."""
    n = only_a + only_b
    if n == 0:
        return 1.0
    return float(min(1.0, 2 * binom.cdf(min(only_a, only_b), n, 0.5)))
