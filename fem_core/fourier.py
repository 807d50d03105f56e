"""Fourier helpers for 2 pi-periodic quantities sampled at phi_k = 2 pi k / N, k = 0..N-1.

Convention (the paper's eq. 33): f(phi) = a_0 + sum_{m>=1} [a_m cos(m phi) + b_m sin(m phi)].
"""

from __future__ import annotations

import numpy as np


def sample_angles(n: int) -> np.ndarray:
    """phi_k = 2 pi k / n, k = 0..n-1."""
    return 2.0 * np.pi * np.arange(n) / n


def harmonics(samples: np.ndarray, n_orders: int | None = None, axis: int = 0):
    """Cosine and sine coefficients (a_m, b_m), m = 0..n_orders-1, of periodic samples.

    Parameters
    ----------
    samples : array, sampled along ``axis`` at phi_k = 2 pi k / N
    n_orders : number of orders to return (default: all up to the Nyquist order N/2)

    Returns
    -------
    cos, sin : arrays with ``axis`` replaced by the order m (b_0 = 0).
    """
    samples = np.moveaxis(np.asarray(samples, dtype=float), axis, 0)
    n = samples.shape[0]
    if n_orders is None:
        n_orders = n // 2 + 1
    if n_orders > n // 2 + 1:
        raise ValueError(f"n_orders = {n_orders} exceeds the Nyquist order of {n} samples")
    spec = np.fft.rfft(samples, axis=0)[:n_orders] / n
    cos = 2.0 * spec.real
    sin = -2.0 * spec.imag
    cos[0] *= 0.5
    sin[0] = 0.0
    if n % 2 == 0 and n_orders == n // 2 + 1:  # the Nyquist term is not doubled
        cos[-1] *= 0.5
        sin[-1] = 0.0
    return np.moveaxis(cos, 0, axis), np.moveaxis(sin, 0, axis)


def evaluate(cos: np.ndarray, sin: np.ndarray, phi) -> np.ndarray:
    """The truncated series sum_m a_m cos(m phi) + b_m sin(m phi) at angles ``phi``.

    ``cos`` and ``sin`` carry the order on axis 0; the result has shape (len(phi),) + rest.
    """
    phi = np.atleast_1d(np.asarray(phi, dtype=float))
    m = np.arange(cos.shape[0])
    arg = np.outer(phi, m)
    return np.tensordot(np.cos(arg), cos, axes=(1, 0)) + np.tensordot(np.sin(arg), sin, axes=(1, 0))


def truncate(samples: np.ndarray, n_harmonics: int, axis: int = 0) -> np.ndarray:
    """The samples of the series truncated after ``n_harmonics`` harmonics (same grid)."""
    samples = np.moveaxis(np.asarray(samples, dtype=float), axis, 0)
    n = samples.shape[0]
    spec = np.fft.rfft(samples, axis=0)
    spec[n_harmonics + 1 :] = 0.0
    return np.moveaxis(np.fft.irfft(spec, n=n, axis=0), 0, axis)


def derivative(samples: np.ndarray, order: int = 1, method: str = "five-point", axis: int = 0):
    """phi-derivative of periodic samples.

    ``five-point``: the paper's eq. (27), central differences with error O(h^4), h = 2 pi / N.
    ``spectral``: exact differentiation of the trigonometric interpolant (the Nyquist term is
    dropped for odd orders). Spectral is exact for band-limited data but amplifies noise in the
    highest harmonics; five-point is the paper's choice and robust.
    """
    samples = np.moveaxis(np.asarray(samples, dtype=float), axis, 0)
    n = samples.shape[0]
    h = 2.0 * np.pi / n
    if method == "five-point":
        roll = lambda k: np.roll(samples, -k, axis=0)  # noqa: E731  f_{j+k}
        if order == 1:
            out = (-roll(2) + 8.0 * roll(1) - 8.0 * roll(-1) + roll(-2)) / (12.0 * h)
        elif order == 2:
            out = (-roll(2) + 16.0 * roll(1) - 30.0 * samples + 16.0 * roll(-1) - roll(-2)) / (12.0 * h * h)
        else:
            raise ValueError("five-point differences are implemented for orders 1 and 2")
    elif method == "spectral":
        spec = np.fft.rfft(samples, axis=0)
        k = np.arange(spec.shape[0]).reshape((-1,) + (1,) * (samples.ndim - 1))
        factor = (1j * k) ** order
        if n % 2 == 0 and order % 2 == 1:
            factor = factor.copy()
            factor[-1] = 0.0
        out = np.fft.irfft(spec * factor, n=n, axis=0)
    else:
        raise ValueError(f"derivative method = {method!r}: use 'five-point' or 'spectral'")
    return np.moveaxis(out, 0, axis)


def tail_fraction(samples: np.ndarray, n_harmonics: int, axis: int = 0) -> float:
    """The share of the samples' content (L2 over one period and every entry) in harmonics above
    ``n_harmonics``: sqrt(sum_{m > n} |X_m|^2 / sum_m |X_m|^2), 0 for a zero signal. By
    Parseval this is the relative L2 error of :func:`truncate` at ``n_harmonics``."""
    spectrum = np.abs(np.fft.rfft(samples, axis=axis)) ** 2
    spectrum = np.moveaxis(spectrum, axis, 0).reshape(spectrum.shape[axis], -1).sum(axis=1)
    spectrum[1:] *= 2.0  # each harmonic m >= 1 stands for +m and -m
    if samples.shape[axis] % 2 == 0:
        spectrum[-1] /= 2.0  # the Nyquist term is its own mirror
    total = float(spectrum.sum())
    return 0.0 if total == 0.0 else float(np.sqrt(spectrum[n_harmonics + 1 :].sum() / total))
