"""Statistics for the experiment reports: intervals and tests of success rates and paired steps.

Success rates (two independent cells, episodes counted per cell):

- :func:`wilson_interval`: Wilson score interval of one proportion.
- :func:`newcombe_interval`: Newcombe's hybrid score interval of a difference of two proportions.
- :func:`fisher_exact_test`: Fisher's exact test of two success counts.

Paired episodes (two cells run on the same seeds):

- :func:`mcnemar_exact_test`: McNemar's exact test on the discordant pairs.
- :func:`sign_test`, :func:`wilcoxon_signed_rank_test`: tests of paired differences (e.g. steps
  to success).
- :func:`hodges_lehmann`: the Hodges-Lehmann estimate of the paired difference with its
  distribution-free interval; :func:`rank_biserial`: the matched-pairs rank-biserial correlation.

The tests are two-sided and built on :mod:`scipy.stats`.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from statistics import NormalDist

import numpy as np
from scipy import stats as sps

__all__ = [
    "fisher_exact_test",
    "hodges_lehmann",
    "mcnemar_exact_test",
    "newcombe_interval",
    "rank_biserial",
    "sign_test",
    "wilcoxon_signed_rank_test",
    "wilson_interval",
]


def _check_confidence(confidence: float) -> None:
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")


def _check_count(value: int, name: str) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < 0:
        raise ValueError(f"{name} must be >= 0, got {value}")


def _check_proportion(successes: int, n: int, suffix: str = "") -> None:
    _check_count(n, f"n{suffix}")
    _check_count(successes, f"successes{suffix}")
    if successes > n:
        raise ValueError(f"successes{suffix} must lie in [0, n{suffix}] = [0, {n}], got {successes}")


def _differences(differences: Sequence[float] | np.ndarray) -> np.ndarray:
    d = np.asarray(differences, dtype=float)
    if d.ndim != 1:
        raise ValueError(f"differences must be one-dimensional, got shape {d.shape}")
    bad = d[~np.isfinite(d)]
    if bad.size:
        raise ValueError(f"differences must be finite, got {bad[0]}")
    return d


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    With ``p = k / n`` and ``z`` the two-sided normal quantile of ``confidence``::

        centre = (p + z^2 / (2n)) / (1 + z^2 / n)
        half   = z / (1 + z^2 / n) * sqrt(p (1 - p) / n + z^2 / (4 n^2))

    Unlike the normal approximation ``p +- z sqrt(p (1 - p) / n)`` it stays inside [0, 1] and does
    not collapse to a point at ``k = 0`` or ``k = n``, which matters for the 5-10 seeds per cell
    an experiment can afford.

    Args:
        successes: k, 0 <= k <= n.
        n: number of episodes.
        confidence: e.g. 0.95.

    Returns:
        (low, high); (nan, nan) for n = 0.

    Raises:
        ValueError: for a negative n, k outside [0, n] or a confidence outside (0, 1).
    """
    _check_proportion(successes, n)
    _check_confidence(confidence)
    if n == 0:
        return math.nan, math.nan
    z = NormalDist().inv_cdf(0.5 + confidence / 2.0)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2.0 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def newcombe_interval(successes_a: int, n_a: int, successes_b: int, n_b: int,
                      confidence: float = 0.95) -> tuple[float, float]:
    """Newcombe's hybrid score interval of the difference of two independent proportions.

    Method 10 of Newcombe (1998), "Interval estimation for the difference between independent
    proportions", Stat. Med. 17: with ``d = p_a - p_b`` and the Wilson intervals
    ``[l_a, u_a]``, ``[l_b, u_b]`` (:func:`wilson_interval`)::

        low  = d - sqrt((p_a - l_a)^2 + (u_b - p_b)^2)
        high = d + sqrt((u_a - p_a)^2 + (p_b - l_b)^2)

    Like the Wilson interval it stays inside [-1, 1] and does not collapse at 0 / n or n / n.
    Newcombe's example 56/70 vs 48/80 gives d = 0.2 in [0.0524, 0.3339].

    Args:
        successes_a, n_a: successes and episodes of the first sample.
        successes_b, n_b: the same of the second.
        confidence: e.g. 0.95.

    Returns:
        (low, high) of ``p_a - p_b``; (nan, nan) when either n is 0.

    Raises:
        ValueError: for a negative n, successes outside [0, n] or a confidence outside (0, 1).
    """
    _check_proportion(successes_a, n_a, "_a")
    _check_proportion(successes_b, n_b, "_b")
    _check_confidence(confidence)
    if n_a == 0 or n_b == 0:
        return math.nan, math.nan
    pa, pb = successes_a / n_a, successes_b / n_b
    la, ua = wilson_interval(successes_a, n_a, confidence)
    lb, ub = wilson_interval(successes_b, n_b, confidence)
    d = pa - pb
    return d - math.hypot(pa - la, ub - pb), d + math.hypot(ua - pa, pb - lb)


def fisher_exact_test(successes_a: int, n_a: int, successes_b: int, n_b: int) -> float:
    """Two-sided p-value of Fisher's exact test that two samples have the same success rate.

    The 2 x 2 table ``[[k_a, n_a - k_a], [k_b, n_b - k_b]]`` with its margins fixed; the p-value
    sums the probabilities of the tables no more likely than the observed one
    (:func:`scipy.stats.fisher_exact`). 10/10 vs 0/10 gives 1.08e-05, 3/3 vs 0/3 gives 0.1.

    Args:
        successes_a, n_a: successes and episodes of the first sample.
        successes_b, n_b: the same of the second.

    Returns:
        The p-value; 1 when either n is 0 (nothing to compare).

    Raises:
        ValueError: for a negative n or successes outside [0, n].
    """
    _check_proportion(successes_a, n_a, "_a")
    _check_proportion(successes_b, n_b, "_b")
    if n_a == 0 or n_b == 0:
        return 1.0
    table = [[successes_a, n_a - successes_a], [successes_b, n_b - successes_b]]
    return min(1.0, float(sps.fisher_exact(table).pvalue))


def mcnemar_exact_test(only_a: int, only_b: int) -> float:
    """Two-sided p-value of McNemar's exact test on paired successes.

    Of the pairs where exactly one side succeeded (the discordant pairs), ``only_a`` are those
    where only the first did: under the null each discordant pair goes either way with
    probability 1/2, so this is the binomial test of ``only_a`` out of ``only_a + only_b``
    (:func:`scipy.stats.binomtest`). The concordant pairs do not enter. b = 6, c = 0 gives 0.03125.

    Args:
        only_a: pairs where only the first side succeeded.
        only_b: pairs where only the second side succeeded.

    Returns:
        The p-value; 1 without discordant pairs.

    Raises:
        ValueError: for a negative count.
    """
    _check_count(only_a, "only_a")
    _check_count(only_b, "only_b")
    if only_a + only_b == 0:
        return 1.0
    return min(1.0, float(sps.binomtest(int(only_a), int(only_a + only_b), 0.5).pvalue))


def sign_test(differences: Sequence[float] | np.ndarray) -> float:
    """Two-sided p-value of the sign test that paired differences have median 0.

    Zero differences are dropped; the number of positive ones among the rest is tested against
    Binomial(n, 1/2) (:func:`scipy.stats.binomtest`). It uses only the signs, so it holds for any
    distribution of the differences.

    Args:
        differences: (n,) paired differences.

    Returns:
        The p-value; 1 when every difference is 0 (or there are none).

    Raises:
        ValueError: for a difference that is not finite or an array that is not 1-D.
    """
    d = _differences(differences)
    pos, neg = int(np.sum(d > 0)), int(np.sum(d < 0))
    if pos + neg == 0:
        return 1.0
    return min(1.0, float(sps.binomtest(pos, pos + neg, 0.5).pvalue))


def wilcoxon_signed_rank_test(differences: Sequence[float] | np.ndarray) -> float:
    """Two-sided p-value of the Wilcoxon signed-rank test that paired differences are symmetric
    about 0.

    Zero differences are dropped first (Wilcoxon's treatment), the rest ranked by magnitude (ties
    get their average rank). :func:`scipy.stats.wilcoxon` with ``method="auto"`` then decides:
    the exact null distribution when there are no ties and at most 50 differences, the exact
    permutation distribution (all 2^n sign flips) with ties and at most 13 differences, and the
    normal approximation with the tie correction otherwise.

    Args:
        differences: (n,) paired differences.

    Returns:
        The p-value; 1 when every difference is 0 (or there are none).

    Raises:
        ValueError: for a difference that is not finite or an array that is not 1-D.
    """
    d = _differences(differences)
    d = d[d != 0]
    if d.size == 0:
        return 1.0
    return min(1.0, float(sps.wilcoxon(d, method="auto").pvalue))


def _signed_rank_cdf(n: int) -> np.ndarray:
    """P(T+ <= t) for t = 0 .. n (n + 1) / 2, T+ the signed-rank statistic of n differences
    without ties or zeros (each rank 1..n has a positive sign with probability 1/2)."""
    top = n * (n + 1) // 2
    pmf = np.zeros(top + 1)
    pmf[0] = 1.0
    for rank in range(1, n + 1):
        shifted = np.zeros_like(pmf)
        shifted[rank:] = pmf[:-rank]
        pmf = 0.5 * (pmf + shifted)
    return np.cumsum(pmf)


def hodges_lehmann(differences: Sequence[float] | np.ndarray,
                   confidence: float = 0.95) -> tuple[float, float, float]:
    """Hodges-Lehmann estimate of paired differences, with its distribution-free interval.

    The estimate is the median of the ``M = n (n + 1) / 2`` Walsh averages ``(d_i + d_j) / 2``,
    i <= j (all n differences, zeros included): the shift that the Wilcoxon signed-rank test
    would find least significant, and robust to a few extreme pairs. The interval is Tukey's, the
    one that inverts the signed-rank test (as R's ``wilcox.test(conf.int = TRUE)``): the k-th
    smallest and k-th largest Walsh averages, with ``k`` the largest integer such that
    ``P(T+ <= k - 1) <= (1 - confidence) / 2`` under the exact null distribution of the signed-rank
    statistic T+ of n differences. That distribution assumes no ties; with tied differences the
    coverage is approximate.

    Args:
        differences: (n,) paired differences.
        confidence: e.g. 0.95.

    Returns:
        (estimate, low, high); the interval is (nan, nan) when no pair of Walsh averages reaches the
        confidence (n < 6 at 95 %), everything nan for n = 0.

    Raises:
        ValueError: for a difference that is not finite, an array that is not 1-D or a confidence
            outside (0, 1).
    """
    d = _differences(differences)
    _check_confidence(confidence)
    n = d.size
    if n == 0:
        return math.nan, math.nan, math.nan
    i, j = np.triu_indices(n)
    walsh = np.sort((d[i] + d[j]) / 2.0)
    estimate = float(np.median(walsh))
    cdf = _signed_rank_cdf(n)
    # cdf[k - 1] <= alpha / 2 for k = 1 .. k_max; a tiny slack keeps exact ties of the cdf in
    k = int(np.sum(cdf <= (1.0 - confidence) / 2.0 * (1.0 + 1e-12)))
    if k == 0:
        return estimate, math.nan, math.nan
    return estimate, float(walsh[k - 1]), float(walsh[walsh.size - k])


def rank_biserial(differences: Sequence[float] | np.ndarray) -> float:
    """Matched-pairs rank-biserial correlation of paired differences (Kerby 2014).

    ``r = (R+ - R-) / (R+ + R-)`` with ``R+`` and ``R-`` the rank sums of the positive and the
    negative differences, ranked by magnitude with zeros dropped (as in
    :func:`wilcoxon_signed_rank_test`): +1 when every non-zero difference is positive, -1 when
    every one is negative, 0 for no tendency.

    Args:
        differences: (n,) paired differences.

    Returns:
        r in [-1, 1]; 0 when every difference is 0, nan when there are none.

    Raises:
        ValueError: for a difference that is not finite or an array that is not 1-D.
    """
    d = _differences(differences)
    if d.size == 0:
        return math.nan
    d = d[d != 0]
    if d.size == 0:
        return 0.0
    ranks = sps.rankdata(np.abs(d))
    plus, minus = float(ranks[d > 0].sum()), float(ranks[d < 0].sum())
    return (plus - minus) / (plus + minus)
