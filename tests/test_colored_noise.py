"""Colored noise: spectrum slope, unit variance, smoothness, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from franka_icem.errors import ConfigError
from franka_icem.planners.colored_noise import colored_noise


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
