"""Tests of franka_icem.stats: intervals and tests against published values and scipy."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import stats as sps

from franka_icem.stats import (
    fisher_exact_test,
    hodges_lehmann,
    mcnemar_exact_test,
    newcombe_interval,
    rank_biserial,
    sign_test,
    wilcoxon_signed_rank_test,
    wilson_interval,
)


def test_fisher_exact_against_known_values() -> None:
    # 10/10 vs 0/10: 2 / C(20, 10) = 1.0825e-05; 3/3 vs 0/3: 2 / C(6, 3) = 0.1
    np.testing.assert_allclose(fisher_exact_test(10, 10, 0, 10), 2 / math.comb(20, 10), rtol=1e-9)
    np.testing.assert_allclose(fisher_exact_test(10, 10, 0, 10), 1.0825e-05, rtol=1e-4)
    np.testing.assert_allclose(fisher_exact_test(3, 3, 0, 3), 0.1, rtol=1e-9)
    assert fisher_exact_test(5, 10, 5, 10) == 1.0
    assert fisher_exact_test(0, 0, 3, 5) == 1.0  # nothing to compare


def test_newcombe_interval_textbook_example() -> None:
    # Newcombe (1998), Stat. Med. 17, table II, method 10: 56/70 - 48/80 = 0.2, [0.0524, 0.3339]
    np.testing.assert_allclose(newcombe_interval(56, 70, 48, 80), [0.0524, 0.3339], atol=5e-5)
    # and its other examples: 9/10 - 3/10 = 0.6, [0.1705, 0.8090]; 10/10 - 0/20 = 1, [0.6791, 1]
    np.testing.assert_allclose(newcombe_interval(9, 10, 3, 10), [0.1705, 0.8090], atol=5e-5)
    np.testing.assert_allclose(newcombe_interval(10, 10, 0, 20), [0.6791, 1.0], atol=5e-5)
    # antisymmetric in the two samples
    lo, hi = newcombe_interval(48, 80, 56, 70)
    np.testing.assert_allclose([lo, hi], [-0.3339, -0.0524], atol=5e-5)
    assert all(math.isnan(v) for v in newcombe_interval(0, 0, 1, 2))


def test_mcnemar_exact_is_the_binomial_test_of_discordant_pairs() -> None:
    np.testing.assert_allclose(mcnemar_exact_test(6, 0), 0.03125, rtol=1e-12)  # 2 / 2^6
    np.testing.assert_allclose(mcnemar_exact_test(0, 6), 0.03125, rtol=1e-12)
    np.testing.assert_allclose(mcnemar_exact_test(7, 2), sps.binomtest(7, 9).pvalue, rtol=1e-12)  # 0.1797
    np.testing.assert_allclose(mcnemar_exact_test(7, 2), 0.1796875, rtol=1e-9)
    assert mcnemar_exact_test(0, 0) == 1.0


def test_sign_and_wilcoxon_against_scipy_on_a_hand_made_example() -> None:
    # steps to success, cell minus reference, per seed; two ties at 0 (both failed) and tied
    # magnitudes (|-4| = |4|), so scipy runs the exact permutation distribution on the 8 others
    d = np.array([-12, -4, 4, -30, -7, 0, -3, -25, 0, -9], dtype=float)
    nonzero = d[d != 0]
    np.testing.assert_allclose(wilcoxon_signed_rank_test(d), sps.wilcoxon(nonzero).pvalue, rtol=1e-12)
    # 1 positive of 8 non-zero: 2 * 9 / 256
    np.testing.assert_allclose(sign_test(d), 2 * 9 / 256, rtol=1e-12)
    # ranks of |d| among the non-zero: 4 and 4 share ranks 2-3 (2.5 each), so R+ = 2.5, R- = 33.5
    np.testing.assert_allclose(rank_biserial(d), (2.5 - 33.5) / 36, rtol=1e-12)
    # without ties or zeros scipy's exact null distribution: R+ = 0 of 6 gives 2 / 64
    np.testing.assert_allclose(wilcoxon_signed_rank_test([-1, -2, -3, -4, -5, -6]), 2 / 64, rtol=1e-12)
    assert rank_biserial([-1, -2, -3]) == -1.0 and rank_biserial([2, 1]) == 1.0


def test_all_zero_differences() -> None:
    zeros = [0.0, 0.0, 0.0, 0.0]
    assert wilcoxon_signed_rank_test(zeros) == 1.0 and sign_test(zeros) == 1.0
    assert rank_biserial(zeros) == 0.0
    assert hodges_lehmann(zeros)[0] == 0.0
    assert wilcoxon_signed_rank_test([]) == 1.0 and math.isnan(rank_biserial([]))
    assert all(math.isnan(v) for v in hodges_lehmann([]))


def _brute_signed_rank_pvalue(d: np.ndarray) -> float:
    """Two-sided exact p of the signed-rank statistic by enumerating all 2^n sign patterns."""
    ranks = sps.rankdata(np.abs(d))
    observed = ranks[d > 0].sum()
    mean = ranks.sum() / 2
    totals = np.array([sum(r for r, s in zip(ranks, signs, strict=True) if s)
                       for signs in itertools.product((0, 1), repeat=d.size)])
    return float(np.mean(np.abs(totals - mean) >= abs(observed - mean) - 1e-9))


def test_hodges_lehmann_estimate_and_interval() -> None:
    # 1..10: Walsh averages 1..10, median 5.5; the 95 % interval is the 9th smallest and 9th largest
    # Walsh average (P(T+ <= 8) = 0.0244 <= 0.025 < P(T+ <= 9) = 0.0322 for n = 10): [3, 8]
    np.testing.assert_allclose(hodges_lehmann(np.arange(1.0, 11.0)), [5.5, 3.0, 8.0], atol=1e-12)
    # fewer than 6 pairs: no interval reaches 95 % (P(T+ = 0) = 1/32 > 0.025 at n = 5)
    est, lo, hi = hodges_lehmann([1, 2, 3, 4, 5])
    assert est == 3.0 and math.isnan(lo) and math.isnan(hi)
    assert not math.isnan(hodges_lehmann([1, 2, 3, 4, 5, 6])[1])


@pytest.mark.parametrize("seed", range(5))
def test_hodges_lehmann_interval_inverts_the_signed_rank_test(seed: int) -> None:
    # The interval is the set of shifts the exact signed-rank test (scipy, no ties) does not reject
    # at 5 %: just inside each end p > 0.05, just outside p <= 0.05. Seeded random data, n = 7..12.
    rng = np.random.default_rng(seed)
    d = rng.normal(-3.0, 5.0, size=int(rng.integers(7, 13)))
    est, lo, hi = hodges_lehmann(d)
    walsh = np.sort([(a + b) / 2 for i, a in enumerate(d) for b in d[i:]])
    np.testing.assert_allclose(est, np.median(walsh), atol=1e-12)
    eps = 1e-7
    for mu, rejected in ((lo - eps, True), (lo + eps, False), (hi - eps, False), (hi + eps, True)):
        p = sps.wilcoxon(d - mu, method="exact").pvalue
        assert (p <= 0.05) == rejected, (mu, p)
        np.testing.assert_allclose(p, _brute_signed_rank_pvalue(d - mu), atol=1e-12)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: fisher_exact_test(4, 3, 0, 3), r"successes_a must lie in \[0, n_a\] = \[0, 3\], got 4"),
        (lambda: fisher_exact_test(1, 3, 0, -2), "n_b must be >= 0, got -2"),
        (lambda: fisher_exact_test(1, 3, -1, 2), "successes_b must be >= 0, got -1"),
        (lambda: newcombe_interval(1, 3, 7, 5), r"successes_b must lie in \[0, n_b\] = \[0, 5\], got 7"),
        (lambda: newcombe_interval(1, 3, 1, 5, confidence=1.5), r"confidence must lie in \(0, 1\), got 1.5"),
        (lambda: wilson_interval(1, -1), "n must be >= 0, got -1"),
        (lambda: wilson_interval(1.5, 3), "successes must be an integer, got 1.5"),  # type: ignore[arg-type]
        (lambda: mcnemar_exact_test(-1, 3), "only_a must be >= 0, got -1"),
        (lambda: wilcoxon_signed_rank_test([1.0, math.nan]), "differences must be finite, got nan"),
        (lambda: sign_test([[1.0, 2.0]]), r"differences must be one-dimensional, got shape \(1, 2\)"),
        (lambda: hodges_lehmann([1.0], confidence=0.0), r"confidence must lie in \(0, 1\), got 0.0"),
    ],
)
def test_bad_input_names_the_value(call: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()  # type: ignore[operator]
