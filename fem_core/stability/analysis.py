"""The whole stability pipeline for a mechanism: sweep, modal reduction, harmonic balance for
both periods, and the Floquet classification of every interval between critical speeds.

The paper's rule (two bounds of the same period enclose an unstable range) fails with several
modes: a gap between two 4 pi bounds of different tongues can be stable, and overlapping tongues
give ranges with mixed bounds. So every interval between consecutive critical speeds is
classified by the Floquet multiplier at its midpoint instead, and reported with both bounds,
their period types, its order, width, predominant link and that multiplier.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..assembly import ReducedSystem
from ..mechanism import LINK_NAMES
from ..modal import ModalModel, modal_model
from .floquet import Floquet
from .harmonic_balance import HarmonicBalance
from .periodic import PeriodicSystem
from .results import STABILITY_TOLERANCE, CriticalSpeeds


@dataclass
class SpeedInterval:
    """An interval between consecutive critical speeds (upper None: unbounded above)."""

    lower: float
    upper: float | None
    lower_period: str
    upper_period: str | None
    order: int
    predominant_link: str
    link_share: np.ndarray
    midpoint: float
    midpoint_multiplier: float
    tolerance: float = STABILITY_TOLERANCE

    @property
    def unstable(self) -> bool:
        return self.midpoint_multiplier > 1.0 + self.tolerance

    @property
    def width(self) -> float | None:
        return None if self.upper is None else self.upper - self.lower

    def as_dict(self) -> dict:
        return {
            "order": int(self.order),
            "lower_rad_s": float(self.lower),
            "upper_rad_s": None if self.upper is None else float(self.upper),
            "lower_period": self.lower_period,
            "upper_period": self.upper_period,
            "width_rad_s": None if self.upper is None else float(self.width),
            "predominant_link": self.predominant_link,
            "midpoint_rad_s": float(self.midpoint),
            "midpoint_multiplier": float(self.midpoint_multiplier),
        }


@dataclass
class StabilityAnalysis:
    """Result of :func:`stability_analysis`."""

    modal: ModalModel
    system: PeriodicSystem
    critical: CriticalSpeeds
    intervals: list[SpeedInterval]
    settings: dict = field(default_factory=dict)

    @property
    def unstable_ranges(self) -> list[SpeedInterval]:
        return [iv for iv in self.intervals if iv.unstable]

    @property
    def stable_gaps(self) -> list[SpeedInterval]:
        return [iv for iv in self.intervals if not iv.unstable]


def classify_intervals(
    system: PeriodicSystem,
    critical: CriticalSpeeds,
    link_share: np.ndarray,
    e: float = 1.0,
    floquet: Floquet | None = None,
    top_factor: float = 2.0,
):
    """Floquet-classify each interval between consecutive critical speeds.

    The interval above the highest critical speed is unbounded; it is tested at
    ``top_factor`` times that speed. ``link_share`` (n_modes, 3) converts the modal weights of
    the bounding periodic solutions into kinetic-energy shares per link.
    """
    floquet = floquet or Floquet()
    speeds, labels, orders, weights = critical.merged()
    if speeds.size == 0:
        return []
    upper = np.concatenate([speeds[1:], [np.inf]])
    finite = np.isfinite(upper)
    mids = np.where(finite, 0.5 * (speeds + np.where(finite, upper, 0.0)), top_factor * speeds)
    # The integrator is symplectic, so its error only shifts the boundaries: by about
    # rtol / (1 + w_n / w) relative (the monodromy's sensitivity to w grows with the number of
    # oscillations per revolution). Resolve each interval to 1 % of its own half-width; the
    # floor leaves only tongues narrower than ~1e-10 (growth < 1e-8 per revolution) unresolved.
    half_width = np.where(finite, 0.5 * (np.where(finite, upper, 0.0) - speeds) / mids, 0.5)
    w_modal = np.sqrt(np.max(np.mean(np.diagonal(system.lam, axis1=1, axis2=2), axis=0)))
    rtol = np.clip(0.01 * half_width * (1.0 + w_modal / mids), 1e-12, 1e-6)
    result = floquet.stability(system, mids, e, rtol=rtol)
    mult = result.max_multiplier
    out = []
    for i in range(speeds.size):
        w_lo = weights[i]
        w_hi = weights[i + 1] if i + 1 < speeds.size else weights[i]
        share = 0.5 * (w_lo + w_hi) @ link_share
        out.append(
            SpeedInterval(
                lower=float(speeds[i]),
                upper=float(upper[i]) if np.isfinite(upper[i]) else None,
                lower_period=str(labels[i]),
                upper_period=str(labels[i + 1]) if i + 1 < speeds.size else None,
                order=int(orders[i]),
                predominant_link=LINK_NAMES[int(np.argmax(share))],
                link_share=share,
                midpoint=float(mids[i]),
                midpoint_multiplier=float(mult[i]),
                tolerance=result.tolerance,
            )
        )
    return out


def stability_analysis(
    system: ReducedSystem,
    n_modes: int = 2,
    n_fft: int = 1024,
    n_harmonics: int = 33,
    n_coef_harmonics: int = 16,
    derivative: str = "five-point",
    axial_force_scale: float = 1.0,
    e: float = 1.0,
    modal: ModalModel | None = None,
) -> StabilityAnalysis:
    """Critical running speeds and Floquet-classified ranges of a mechanism (paper sections 4-5).

    Parameters follow the paper: ``n_modes`` modal coordinates (2), ``n_fft`` configurations
    (1024), ``n_harmonics`` = N2 in the periodic solutions (33), ``n_coef_harmonics`` = N1 in
    the coefficient series (16). The Floquet classification uses the same truncated
    coefficients as the harmonic balance, so the two methods analyse the same equations.
    """
    modal = modal or modal_model(system, n_modes, n_fft, derivative, axial_force_scale)
    periodic = PeriodicSystem(modal.lam, modal.c, modal.p, n_coef_harmonics)
    critical = HarmonicBalance(n_harmonics, n_coef_harmonics).critical_speeds(periodic, e)
    intervals = classify_intervals(periodic, critical, modal.link_energy_share, e)
    settings = {
        "modes": n_modes,
        "nfft": n_fft,
        "harmonics": n_harmonics,
        "coef_harmonics": n_coef_harmonics,
        "derivative": derivative,
        "axial_force_scale": axial_force_scale,
        "e": e,
        "element": system.element_name,
        "mesh": list(system.mechanism.mesh),
    }
    return StabilityAnalysis(modal=modal, system=periodic, critical=critical, intervals=intervals, settings=settings)
