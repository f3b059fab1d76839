"""Gaussian noise with a power-law spectrum, the action noise of iCEM.

Written after the method of Timmer & Koenig (1995), "On generating power law noise": random
Fourier amplitudes scaled by ``f^(-beta/2)``, an inverse real FFT, and a normalisation to unit
variance. ``beta = 0`` is white noise; larger ``beta`` gives smoother sequences (lag-1
autocorrelation about 0.57 at beta 1, 0.88 at 2, 0.96 at 3 for 30 samples). The FFT makes the
noise circular: the first and last samples are correlated.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError

__all__ = ["colored_noise"]


def colored_noise(
    beta: float, shape: tuple[int, ...], rng: np.random.Generator
) -> NDArray[np.float64]:
    """Sample zero-mean, unit-variance noise with PSD proportional to ``1 / f^beta``.

    The spectrum runs along the LAST axis of ``shape``; all other axes are independent.

    Args:
        beta: spectral exponent (>= 0). 0 gives white noise.
        shape: output shape; ``shape[-1]`` is the number of time samples (>= 1).
        rng: the random generator.

    Returns:
        Array of ``shape`` with standard deviation 1 (in expectation) along every axis.

    Raises:
        ConfigError: if ``beta`` is negative or not finite, or ``shape`` is empty.
    """
    if not np.isfinite(beta) or beta < 0:
        raise ConfigError(f"noise exponent beta must be a finite number >= 0, got {beta!r}")
    if len(shape) == 0 or shape[-1] < 1:
        raise ConfigError(f"noise shape needs a time axis of length >= 1, got {shape!r}")
    n = int(shape[-1])
    if beta == 0.0 or n == 1:
        return rng.standard_normal(shape)
    freqs = np.fft.rfftfreq(n)
    # Floor the lowest frequencies (DC included) at 1/n, so the DC term stays finite.
    freqs = np.maximum(freqs, 1.0 / n)
    scale = freqs ** (-beta / 2.0)
    # Exact standard deviation of the inverse transform (DC and Nyquist terms are scaled by
    # sqrt(2) below and count once; the others count twice), used to normalise to unit variance.
    power = 2.0 * scale[0] ** 2 + 4.0 * np.sum(scale[1:] ** 2)
    if n % 2 == 0:
        power -= 2.0 * scale[-1] ** 2  # the Nyquist term counts once, like the DC term
    sigma = np.sqrt(power) / n

    lead = tuple(shape[:-1])
    real = rng.standard_normal((*lead, freqs.size)) * scale
    imag = rng.standard_normal((*lead, freqs.size)) * scale
    if n % 2 == 0:
        imag[..., -1] = 0.0  # Nyquist term of an even-length signal is real
        real[..., -1] *= np.sqrt(2.0)
    imag[..., 0] = 0.0  # DC term is real
    real[..., 0] *= np.sqrt(2.0)
    out = np.fft.irfft(real + 1j * imag, n=n, axis=-1) / sigma
    return np.asarray(out, dtype=np.float64)
