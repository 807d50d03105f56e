"""Stability of linear periodic systems f'' + (1/w^2) lam(phi) f + e c(phi) f' + e p(phi) f = 0.

Two interchangeable methods behind one small interface (``critical_speeds`` and
``stability``), each returning the same kinds of result:

* :class:`HarmonicBalance` - critical speeds from 2 pi / 4 pi periodic solutions (the paper's
  method), growth rates by Hill's method;
* :class:`Floquet` - multipliers from the monodromy matrix, critical speeds by scanning.

The two public functions below take plain sampled arrays, so they apply to any periodic system,
not only four-bars: :func:`critical_speeds` (harmonic balance) and :func:`floquet_multipliers`.
Their names differ from the submodules :mod:`.harmonic_balance` and :mod:`.floquet`, so that
every module stays importable by its dotted name.
"""

from __future__ import annotations

import numpy as np

from .floquet import Floquet
from .harmonic_balance import HarmonicBalance
from .periodic import PeriodicSystem
from .results import STABILITY_TOLERANCE, CriticalSpeeds, StabilityResult


def critical_speeds(
    lam,
    c,
    p,
    n_harmonics: int = 33,
    n_coef_harmonics: int = 16,
    e: float = 1.0,
    convergence_drop: int = 4,
    convergence_rtol: float = 1e-4,
) -> CriticalSpeeds:
    """Critical speeds of f'' + (1/w^2) lam(phi) f + e c(phi) f' + e p(phi) f = 0.

    ``lam``, ``c``, ``p``: arrays (N, n, n) sampled at phi = 2 pi k / N, k = 0..N-1 (2 pi
    periodic). Returns a :class:`CriticalSpeeds` whose ``period_2pi`` and ``period_4pi`` are
    sorted arrays of the critical w (rad/s, w = lambda^(-1/2)) that survived the convergence
    filter (harmonics ``n_harmonics`` vs ``n_harmonics - convergence_drop`` agree within a
    relative ``convergence_rtol``, and the solution's order is at most ``n_harmonics``).
    """
    method = HarmonicBalance(n_harmonics, n_coef_harmonics, convergence_drop, convergence_rtol)
    return method.critical_speeds(PeriodicSystem(lam, c, p), e)


def floquet_multipliers(lam, c, p, w, e: float = 1.0, n_harmonics: int | None = None) -> np.ndarray:
    """Floquet multipliers over one period 2 pi of phi, complex array of shape (2n,) for a scalar
    ``w`` or (len(w), 2n) for an array, of the same system as :func:`critical_speeds`.

    Between samples the coefficients are their trigonometric interpolant, truncated after
    ``n_harmonics`` harmonics if given.
    """
    system = PeriodicSystem(lam, c, p, n_harmonics)
    mult = Floquet().multipliers(system, w, e)
    return mult[0] if np.ndim(w) == 0 else mult


__all__ = [
    "STABILITY_TOLERANCE",
    "CriticalSpeeds",
    "Floquet",
    "HarmonicBalance",
    "PeriodicSystem",
    "StabilityResult",
    "critical_speeds",
    "floquet_multipliers",
]
