"""Are the coefficients of eq. (32) resolved? (docs/formulation.md section 7.1)

Lambda, C and P are sampled at N_FFT crank angles and, in the paper's method, truncated after
N1 harmonics. Both steps can silently change the equations. Where two retained modes veer
sharply (their frequencies nearly cross at some crank angle), the modes rotate fast inside their
common subspace; the subspace itself stays smooth, so the multipliers do not care, but C and P
carry a sharp spike there. Truncating that spike (N1 too small) or aliasing it (N_FFT too small)
changes the multipliers. Measured on the steel crank-rocker with a 5.6 mm coupler: with
N_FFT 1024 and N1 = 16, Floquet gives max|mu| = 11.8 at 100 rad/s. Converged (N_FFT 4096,
N1 = 512), the speed is stable, and 51 % of the 5-600 rad/s window is unstable rather than 91 %.

The check measures the L2 share of the coefficients' content above a harmonic
(:func:`fem_core.fourier.tail_fraction`): above N1 (the truncation) and above N_FFT / 4 (the
sampling: a resolved series has decayed well before the Nyquist order). ``RESOLUTION_TOLERANCE``
= 1 % of the content. On the paper's cases the truncation tail at N1 = 16 is 2e-3 (case 4),
3e-2 (case 3), 0.5 (case 1: its 2-mode critical speeds still agree with N1 = 64 to 1e-4 below
15 rad/s, so this is a warning, not a refusal); the sampling tail is below 1e-3 for all of them.
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import fourier
from ..errors import FourbarInputError

#: The L2 share of the coefficients' content that may lie beyond the harmonics used.
RESOLUTION_TOLERANCE = 1e-2
#: The smallest truncation ever proposed: the paper's N1.
MIN_COEF_HARMONICS = 16


class UnresolvedCoefficientsError(FourbarInputError):
    """N_FFT does not resolve the coefficients of eq. (32): no verdict is possible."""


def _tail(modal, n_harmonics: int) -> float:
    return max(fourier.tail_fraction(getattr(modal, name), n_harmonics) for name in ("lam", "c", "p"))


@dataclass(frozen=True)
class SeriesResolution:
    """How much of Lambda, C, P lies above N1 (``truncation_tail``) and above N_FFT / 4
    (``sampling_tail``), as L2 shares of their content (the largest of the three)."""

    n_fft: int
    n_coef_harmonics: int
    truncation_tail: float
    sampling_tail: float
    tolerance: float = RESOLUTION_TOLERANCE

    @property
    def sampled(self) -> bool:
        return self.sampling_tail <= self.tolerance

    @property
    def truncation_ok(self) -> bool:
        return self.truncation_tail <= self.tolerance

    def describe(self) -> str:
        return (
            f"coefficients: {100 * self.truncation_tail:.3g} % of their content above N1 = {self.n_coef_harmonics}, "
            f"{100 * self.sampling_tail:.3g} % above N_FFT / 4 = {self.n_fft // 4}"
        )


def series_resolution(modal, n_coef_harmonics: int | None) -> SeriesResolution:
    """The resolution of ``modal``'s coefficients when truncated after ``n_coef_harmonics``
    (None: the whole sampled series)."""
    n_fft = modal.phi2.size
    quarter = n_fft // 4
    n1 = n_fft // 2 if n_coef_harmonics is None else int(n_coef_harmonics)
    return SeriesResolution(n_fft, n1, _tail(modal, n1), _tail(modal, quarter))


def adequate_coef_harmonics(modal, tolerance: float = RESOLUTION_TOLERANCE, minimum: int = MIN_COEF_HARMONICS):
    """The smallest N1 = minimum x 2^k (up to N_FFT / 4) whose truncation tail is within
    ``tolerance``, or None if even N_FFT / 4 is not enough (the sampling does not resolve it)."""
    n1, top = int(minimum), modal.phi2.size // 4
    while n1 <= top:
        if _tail(modal, n1) <= tolerance:
            return n1
        n1 *= 2
    return None
