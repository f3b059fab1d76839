"""Colored noise: spectrum slope, unit variance, smoothness, the reference's normalisation, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from franka_icem.errors import ConfigError
from franka_icem.planners.colored_noise import colored_noise, colored_noise_variance


@pytest.mark.parametrize("beta", [0.0, 1.0, 2.0, 3.0])
def test_power_spectrum_slope_is_minus_beta(beta: float) -> None:
    rng = np.random.default_rng(1)
    x = colored_noise(beta, (3000, 256), rng)
    power = np.mean(np.abs(np.fft.rfft(x, axis=-1)) ** 2, axis=0)
    freqs = np.fft.rfftfreq(256)
    sel = slice(2, 100)  # away from the floored DC bin and the Nyquist bin
    slope = np.polyfit(np.log(freqs[sel]), np.log(power[sel]), 1)[0]
    assert slope == pytest.approx(-beta, abs=0.1)


def test_white_noise_is_uncorrelated_and_unit_variance() -> None:
    x = colored_noise(0.0, (20000, 30), np.random.default_rng(2))
    lag1 = np.mean(x[:, :-1] * x[:, 1:]) / np.mean(x**2)
    assert abs(lag1) < 0.02
    assert x.std() == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize(("beta", "lag1"), [(1.0, 0.57), (2.0, 0.88), (3.0, 0.96)])
def test_lag1_correlation_matches_reference(beta: float, lag1: float) -> None:
    # reference values for h = 30 from the iCEM notes (shared/reference/icem.md)
    x = colored_noise(beta, (20000, 30), np.random.default_rng(3))
    measured = np.mean(x[:, :-1] * x[:, 1:]) / np.mean(x**2)
    assert measured == pytest.approx(lag1, abs=0.015)
    assert x.std() == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("n", [1, 2, 7, 30, 31])
def test_shapes_and_finite(n: int) -> None:
    x = colored_noise(2.5, (5, 4, n), np.random.default_rng(4))
    assert x.shape == (5, 4, n)
    assert np.all(np.isfinite(x))


def test_same_seed_same_noise() -> None:
    a = colored_noise(3.0, (4, 30), np.random.default_rng(7))
    b = colored_noise(3.0, (4, 30), np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("beta", [-1.0, float("nan"), float("inf")])
def test_bad_beta_is_rejected(beta: float) -> None:
    with pytest.raises(ConfigError, match="beta"):
        colored_noise(beta, (3, 10), np.random.default_rng(0))


def test_empty_time_axis_is_rejected() -> None:
    with pytest.raises(ConfigError, match="time axis"):
        colored_noise(1.0, (3, 0), np.random.default_rng(0))


# --- the normalisation (issue 17): ours is unit variance, the colorednoise package's is larger ------
@pytest.mark.parametrize(("normalisation", "variance"), [
    ("unit", 1.0), ("colorednoise_v1", 1.208), ("colorednoise_v2", 1.417)])
def test_variance_at_beta3_h30(normalisation: str, variance: float) -> None:
    """The iCEM reference's colored noise (``colorednoise`` < 2.1, what its 2020 code installed)
    has variance 1.21 at beta 3, h 30 (std 1.10); the package from 2.1 on 1.42; ours 1."""
    x = colored_noise(3.0, (40000, 30), np.random.default_rng(5), normalisation)
    assert x.var() == pytest.approx(variance, rel=0.02)
    assert colored_noise_variance(3.0, 30, normalisation) == pytest.approx(variance, abs=0.001)


@pytest.mark.parametrize("n", [15, 16, 30, 31])
@pytest.mark.parametrize("beta", [1.0, 2.0, 2.5, 3.0])
@pytest.mark.parametrize("normalisation", ["colorednoise_v1", "colorednoise_v2"])
def test_expected_variance_matches_the_samples(normalisation: str, beta: float, n: int) -> None:
    x = colored_noise(beta, (20000, n), np.random.default_rng(6), normalisation)
    expected = colored_noise_variance(beta, n, normalisation)
    assert expected > 1.0
    assert x.var() == pytest.approx(expected, rel=0.03)


def test_normalisations_share_the_random_draws() -> None:
    """colorednoise_v2 is the unit noise times one scalar; v1 differs only in the DC and Nyquist
    terms, so its mean-free part has the same shape."""
    unit = colored_noise(3.0, (6, 30), np.random.default_rng(8))
    v2 = colored_noise(3.0, (6, 30), np.random.default_rng(8), "colorednoise_v2")
    np.testing.assert_allclose(v2, unit * np.sqrt(colored_noise_variance(3.0, 30, "colorednoise_v2")),
                               rtol=1e-12)
    v1 = colored_noise(3.0, (6, 30), np.random.default_rng(8), "colorednoise_v1")
    spectrum = np.fft.rfft(v1, axis=-1) / np.fft.rfft(v2, axis=-1)
    np.testing.assert_allclose(spectrum[:, 1:-1], 1.0, rtol=1e-9)  # all but DC and Nyquist
    np.testing.assert_allclose(spectrum[:, [0, -1]], 1 / np.sqrt(2.0), rtol=1e-9)


@pytest.mark.parametrize("normalisation", ["colorednoise_v1", "colorednoise_v2"])
def test_white_noise_and_one_sample_are_standard_normal_in_every_normalisation(normalisation: str) -> None:
    for beta, shape in ((0.0, (5, 30)), (3.0, (5, 1))):
        a = colored_noise(beta, shape, np.random.default_rng(9))
        b = colored_noise(beta, shape, np.random.default_rng(9), normalisation)
        np.testing.assert_array_equal(a, b)
        assert colored_noise_variance(beta, shape[-1], normalisation) == 1.0


def test_bad_normalisation_is_rejected() -> None:
    with pytest.raises(ConfigError, match="normalisation must be one of unit, colorednoise_v1"):
        colored_noise(3.0, (3, 10), np.random.default_rng(0), "pink")
    with pytest.raises(ConfigError, match="normalisation"):
        colored_noise_variance(3.0, 10, "pink")
