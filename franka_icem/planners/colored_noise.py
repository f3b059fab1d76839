"""Gaussian noise with a power-law spectrum, the action noise of iCEM.

Written after the method of Timmer & Koenig (1995), "On generating power law noise": random
Fourier amplitudes scaled by ``f^(-beta/2)``, an inverse real FFT, and a normalisation.
``beta = 0`` is white noise; larger ``beta`` gives smoother sequences (lag-1 autocorrelation
about 0.57 at beta 1, 0.88 at 2, 0.96 at 3 for 30 samples). The FFT makes the noise circular:
the first and last samples are correlated.

The normalisation is a choice (``PlannerConfig.noise_normalisation``):

- ``"unit"`` (our default): divided by the exact standard deviation of the inverse transform,
  so every sample has variance 1.
- ``"colorednoise_v1"``: as the ``colorednoise`` package (Patzelt) before version 2.1, which the
  iCEM reference code of 2020 installed: the DC (and, for an even length, the Nyquist) amplitude
  is drawn with half the variance it needs, and the divisor leaves the DC term out and counts the
  Nyquist term a quarter. Variance 1.21 at beta 3 and 30 samples (std 1.10), 1.16 at beta 2.
- ``"colorednoise_v2"``: as the package from 2.1 on: DC and Nyquist amplitudes fixed (as in
  ``"unit"``), the same divisor as before. Variance 1.42 at beta 3 and 30 samples.

All three draw the same random numbers; they differ by the DC and Nyquist amplitudes and one
scalar divisor. White noise (``beta = 0``) and a single sample are standard normal in all three,
as in the reference (which draws ``randn`` for ``beta = 0``). :func:`colored_noise_variance`
gives the variance each normalisation yields.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError
from franka_icem.planners.config import NOISE_NORMALISATIONS

__all__ = ["colored_noise", "colored_noise_variance"]


def _scales(beta: float, n: int) -> NDArray[np.float64]:
    """Amplitude scale ``f^(-beta/2)`` of the ``n // 2 + 1`` real-FFT frequencies, the lowest
    ones (DC included) floored at ``1/n`` so the DC term stays finite."""
    freqs = np.maximum(np.fft.rfftfreq(n), 1.0 / n)
    return np.asarray(freqs ** (-beta / 2.0), dtype=np.float64)


def _unit_sigma(scale: NDArray[np.float64], n: int) -> float:
    """Exact standard deviation of the inverse transform of amplitudes ``scale`` with the DC and
    Nyquist terms fixed (scaled by sqrt(2), they count once; the others count twice)."""
    power = 2.0 * scale[0] ** 2 + 4.0 * np.sum(scale[1:] ** 2)
    if n % 2 == 0:
        power -= 2.0 * scale[-1] ** 2  # the Nyquist term counts once, like the DC term
    return float(np.sqrt(power) / n)


def _package_sigma(scale: NDArray[np.float64], n: int) -> float:
    """The ``colorednoise`` package's divisor: twice the root sum of squares of the amplitudes
    over n, without the DC term and with an even length's Nyquist amplitude halved."""
    w = scale[1:].copy()
    if n % 2 == 0:
        w[-1] *= 0.5
    return float(2.0 * np.sqrt(np.sum(w**2)) / n)


def _unfixed_sigma(scale: NDArray[np.float64], n: int) -> float:
    """Exact standard deviation of the inverse transform without the DC and Nyquist fix (those
    terms drawn with half their variance, as ``colorednoise`` < 2.1 draws them)."""
    sq = scale**2
    power = sq[0] + 4.0 * np.sum(sq[1:])
    if n % 2 == 0:
        power -= 3.0 * sq[-1]  # the Nyquist term counts once, with half its variance
    return float(np.sqrt(power) / n)


def _check(beta: float, normalisation: str) -> None:
    if not np.isfinite(beta) or beta < 0:
        raise ConfigError(f"noise exponent beta must be a finite number >= 0, got {beta!r}")
    if normalisation not in NOISE_NORMALISATIONS:
        raise ConfigError(f"noise normalisation must be one of {', '.join(NOISE_NORMALISATIONS)}, "
                          f"got {normalisation!r}")


def colored_noise_variance(beta: float, n: int, normalisation: str = "unit") -> float:
    """Expected variance of every sample of :func:`colored_noise` (``n`` time samples).

    Raises:
        ConfigError: for a bad ``beta``, ``n < 1`` or an unknown normalisation.
    """
    _check(beta, normalisation)
    if n < 1:
        raise ConfigError(f"noise needs a time axis of length >= 1, got {n!r}")
    if beta == 0.0 or n == 1 or normalisation == "unit":
        return 1.0
    scale = _scales(beta, n)
    actual = _unit_sigma(scale, n) if normalisation == "colorednoise_v2" else _unfixed_sigma(scale, n)
    return (actual / _package_sigma(scale, n)) ** 2


def colored_noise(
    beta: float, shape: tuple[int, ...], rng: np.random.Generator, normalisation: str = "unit"
) -> NDArray[np.float64]:
    """Sample zero-mean noise with PSD proportional to ``1 / f^beta``.

    The spectrum runs along the LAST axis of ``shape``; all other axes are independent.

    Args:
        beta: spectral exponent (>= 0). 0 gives white noise.
        shape: output shape; ``shape[-1]`` is the number of time samples (>= 1).
        rng: the random generator.
        normalisation: ``"unit"`` (variance 1), ``"colorednoise_v1"`` or ``"colorednoise_v2"``
            (the ``colorednoise`` package's scale, before and from version 2.1; see the module
            docstring and :func:`colored_noise_variance`).

    Returns:
        Array of ``shape``; with ``"unit"``, standard deviation 1 (in expectation) along every axis.

    Raises:
        ConfigError: if ``beta`` is negative or not finite, ``shape`` is empty or the
            normalisation is unknown.
    """
    _check(beta, normalisation)
    if len(shape) == 0 or shape[-1] < 1:
        raise ConfigError(f"noise shape needs a time axis of length >= 1, got {shape!r}")
    n = int(shape[-1])
    if beta == 0.0 or n == 1:
        return rng.standard_normal(shape)
    scale = _scales(beta, n)
    sigma = _unit_sigma(scale, n) if normalisation == "unit" else _package_sigma(scale, n)
    fix_magnitude = normalisation != "colorednoise_v1"

    lead = tuple(shape[:-1])
    real = rng.standard_normal((*lead, scale.size)) * scale
    imag = rng.standard_normal((*lead, scale.size)) * scale
    if n % 2 == 0:
        imag[..., -1] = 0.0  # Nyquist term of an even-length signal is real
        if fix_magnitude:
            real[..., -1] *= np.sqrt(2.0)
    imag[..., 0] = 0.0  # DC term is real
    if fix_magnitude:
        real[..., 0] *= np.sqrt(2.0)
    out = np.fft.irfft(real + 1j * imag, n=n, axis=-1) / sigma
    return np.asarray(out, dtype=np.float64)
