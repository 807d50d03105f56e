"""Sensitivities of the critical running speeds to a design parameter (docs/formulation.md
section 21.2).

Two methods, meant to check each other:

* ``eigenvalue``: the critical speeds are w = lambda^(-1/2), lambda an eigenvalue of harmonic
  balance's (D + e B + lambda L) F = 0 (section 8). With right and left eigenvectors x, y,
  d lambda / dp = -y^H (dD + e dB + lambda dL) x / (y^H L x), and dw/dp = -(1/2) lambda^(-3/2)
  d lambda / dp. The matrix derivatives dB, dL come from the modal coefficients at p (1 +- h),
  with each mode's sign aligned to the base design's (a sign flip of a modal coordinate changes
  B but not the eigenvalues), so only the matrices are differenced, never the eigenvalues.
* ``pipeline``: central differences of the critical speeds themselves, the whole pipeline
  rerun at p (1 +- h), each base critical speed matched to the nearest of the same period.

Both need the modal basis to change smoothly with p: near a veering of two retained modes
(section 7.1) neither is reliable. The two bounds of a tongue narrower than 1e-5 (relative) get
their mean derivative: individually they are ill-conditioned (a near-double eigenvalue, or which
bound is which at p +- h), while the tongue moves as one. Measured on the steel crank-rocker
(coupler thickness, 124 critical speeds in 20-400 rad/s): the methods agree within 2e-6.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .assembly import ReducedSystem
from .design import DesignParameter
from .errors import FourbarInputError
from .mechanism import Mechanism
from .modal import ModalModel
from .settings import PAPER, StabilitySettings
from .stability import HarmonicBalance, PeriodicSystem
from .threads import single_threaded_blas


@dataclass(frozen=True)
class CriticalSpeedSensitivity:
    """d w_c / d p of one critical speed: ``derivative`` (rad/s per unit of p, SI) and
    ``elasticity`` = (p / w_c) d w_c / d p (dimensionless: 0.5 means w_c grows as sqrt(p))."""

    period: str
    speed: float
    order: int
    derivative: float
    elasticity: float


@dataclass(frozen=True)
class SensitivitySettings:
    """The pipeline's settings (those of ``fourbar critical-speeds``: its model, N2 and N1; its
    scan is not used), the element formulation (None: the default) and the relative step."""

    analysis: StabilitySettings = PAPER
    element: str | None = None
    relative_step: float = 1e-5


def _modal(mech: Mechanism, settings: SensitivitySettings) -> ModalModel:
    system = ReducedSystem(mech) if settings.element is None else ReducedSystem(mech, settings.element)
    return settings.analysis.model.build(system)


def _aligned(modal: ModalModel, reference: ModalModel, n_harmonics: int) -> PeriodicSystem:
    """``modal``'s coefficients with each mode's sign chosen to match ``reference`` (the overlap
    of the mode vectors at phi2 = 0), as a PeriodicSystem truncated after ``n_harmonics``."""
    a, b = modal.sweep.modes[0][:, : modal.n_modes], reference.sweep.modes[0][:, : reference.n_modes]
    s = np.sign(np.sum(a * b, axis=0))
    s[s == 0] = 1.0
    flip = np.outer(s, s)[None]
    return PeriodicSystem(modal.lam, modal.c * flip, modal.p * flip, n_harmonics)


def _matched(base: np.ndarray, moved: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Each target's counterpart in ``moved``: by rank in the sorted list of all critical speeds
    (``base`` and ``moved``, before any filter) where both hold the same number, so that the
    two bounds of a narrow tongue keep one each; else the nearest (NaN if there are none)."""
    if moved.size == 0:
        return np.full(targets.size, np.nan)
    if base.size == moved.size:
        rank = np.argmin(np.abs(base[None, :] - targets[:, None]), axis=1)
        return moved[rank]
    return moved[np.argmin(np.abs(moved[None, :] - targets[:, None]), axis=1)]


@single_threaded_blas
def critical_speed_sensitivities(
    mech: Mechanism,
    parameter: DesignParameter,
    settings: SensitivitySettings | None = None,
    method: str = "eigenvalue",
    window: tuple[float, float] | None = None,
) -> list[CriticalSpeedSensitivity]:
    """d w_c / d p for every critical speed of ``mech`` (in ``window``, rad/s, if given), by
    ``method`` "eigenvalue" or "pipeline" (see the module docstring)."""
    if method not in ("eigenvalue", "pipeline"):
        raise ValueError(f"method = {method!r}")
    settings = settings or SensitivitySettings()
    if settings.analysis.e != 1.0:  # the eigenvalue derivative below is that of the mechanism, e = 1
        raise FourbarInputError(f"sensitivity: e = {settings.analysis.e!r}: only of the mechanism itself (e = 1)")
    p0 = parameter.value(mech)
    h = settings.relative_step * (abs(p0) if p0 != 0.0 else 1.0)
    n1 = settings.analysis.coef_harmonics
    hb = HarmonicBalance(settings.analysis.harmonics, n1)
    base = _modal(mech, settings)
    plus = _modal(parameter.apply(mech, p0 + h), settings)
    try:
        lowered = parameter.apply(mech, p0 - h)
    except FourbarInputError:  # p0 at the edge of what is allowed (a pin mass of 0): one-sided
        minus, span = base, h
    else:
        minus, span = _modal(lowered, settings), 2.0 * h
    systems = {k: _aligned(m, base, n1) for k, m in (("0", base), ("+", plus), ("-", minus))}
    crit = hb.critical_speeds(systems["0"])
    # the pipeline's differences: every critical speed of each system, both periods, before any filter
    every = {k: hb.critical_speeds_only(systems[k]) for k in systems} if method == "pipeline" else {}
    out = []
    for period, speeds, orders in (
        ("2pi", crit.period_2pi, crit.orders_2pi),
        ("4pi", crit.period_4pi, crit.orders_4pi),
    ):
        keep = np.ones(speeds.size, bool) if window is None else (speeds >= window[0]) & (speeds <= window[1])
        speeds, orders = speeds[keep], orders[keep]
        if speeds.size == 0:
            continue
        if method == "pipeline":
            index = 0 if period == "2pi" else 1
            up = _matched(every["0"][index], every["+"][index], speeds)
            down = _matched(every["0"][index], every["-"][index], speeds)
            deriv = (up - down) / span
        else:
            deriv = _eigen_derivatives(hb, systems, period, speeds, span)
        deriv = _tongue_means(speeds, deriv)
        for w, o, d in zip(speeds, orders, deriv, strict=True):
            out.append(CriticalSpeedSensitivity(period, float(w), int(o), float(d), float(d * p0 / w)))
    return sorted(out, key=lambda s: s.speed)


#: Two bounds of one period closer than this (relative) are one narrow tongue: it moves as one.
NARROW_TONGUE = 1e-5


def _tongue_means(speeds: np.ndarray, deriv: np.ndarray) -> np.ndarray:
    """The two bounds of a tongue narrower than :data:`NARROW_TONGUE` get their mean derivative.
    Their own derivatives are ill-conditioned (a near-double eigenvalue; for differences, which
    bound is which at p +- h), but the tongue's position is not."""
    deriv = deriv.copy()
    i = 0
    while i + 1 < speeds.size:
        if speeds[i + 1] - speeds[i] < NARROW_TONGUE * speeds[i]:
            deriv[i : i + 2] = 0.5 * (deriv[i] + deriv[i + 1])
            i += 2
        else:
            i += 1
    return deriv


def _eigen_derivatives(hb: HarmonicBalance, systems: dict, period: str, speeds: np.ndarray, span: float) -> np.ndarray:
    """dw/dp at ``speeds`` from first-order perturbation of the harmonic-balance eigenproblem."""
    import scipy.linalg

    n2 = hb.n_harmonics
    d0, b0, l0, _ = hb.matrices(systems["0"], period, n2)
    _, bp, lp, _ = hb.matrices(systems["+"], period, n2)
    _, bm, lm, _ = hb.matrices(systems["-"], period, n2)
    db, dl = (bp - bm) / span, (lp - lm) / span
    a = d0 + b0  # e = 1
    lam, left, right = scipy.linalg.eig(a, -l0, left=True, right=True)
    out = np.full(speeds.size, np.nan)
    real = np.isfinite(lam) & (np.abs(lam.imag) <= 1e-7 * np.abs(lam.real)) & (lam.real > 0)
    w_all = np.where(real, np.abs(lam) ** -0.5, np.nan)
    for k, w in enumerate(speeds):
        i = int(np.nanargmin(np.abs(w_all - w)))
        x, y, lm_i = right[:, i], left[:, i], lam[i].real
        dlam = -(y.conj() @ ((db + lm_i * dl) @ x)) / (y.conj() @ (l0 @ x))
        out[k] = float((-0.5 * lm_i**-1.5 * dlam).real)
    return out
