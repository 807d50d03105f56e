"""Floquet multipliers whose moduli, not the whole monodromy matrix, are converged in the step
count (docs/formulation.md section 9.2).

:meth:`Floquet.monodromy` doubles the steps until the monodromy matrix changes by at most 63
rtol (1e-10): that converges the phases of every stable multiplier too, which no growth rate,
verdict or multiplier modulus needs, and it costs 8 to 16 times the first guess of steps at 10
modes (case 1 at 65.6-300 rad/s: 2048-16384 steps against a first guess of 512-1024). A growth
rate is ln max|mu|, and with the canonical (symplectic) step a stable multiplier's modulus is 1 to
round-off at any step, so the quantities to converge are ln max|mu| and the sorted moduli
relative to the largest: here the steps double from half the first guess until both change by
at most ``growth_tol`` (the finer level's error is then about growth_tol / 63 by Richardson's
estimate for the sixth order step). Measured at 10 modes (cases 1, 3, 4, 11 speeds from 60 to 300 rad/s): the growth
of half the first guess equals the matrix-converged one to 1e-7, and this adaptation stops at
the first guess, 10 to 20 times sooner.

Weak spot: the phases (arguments) of the multipliers are only as good as the last level's step
(1e-3 to 1e-5 rad at the first guess, stable speeds worst); use :meth:`Floquet.multipliers` where
the phases themselves are the result. At a stability boundary a double multiplier's modulus
moves like the square root of the step error, and the adaptation then takes more doublings, as
it should.
"""

from __future__ import annotations

import numpy as np

from ..errors import FourbarInputError
from ..threads import single_threaded_blas
from .floquet import Floquet
from .periodic import PeriodicSystem
from .results import StabilityResult
from .scan import multipliers_at_steps

#: Accepted change of ln|mu| (per revolution) between two step counts.
GROWTH_TOL = 1e-7


def _change(fine: np.ndarray, coarse: np.ndarray) -> np.ndarray:
    """Per speed: the change of ln max|mu| and of the sorted moduli relative to the largest.
    Relative, because the eigenvalues of a monodromy matrix are known only to about eps times
    its norm: at 40 per revolution the small multipliers (e^-40) are round-off, and their
    logarithms would never settle."""
    top_f, top_c = np.max(np.abs(fine), axis=-1), np.max(np.abs(coarse), axis=-1)
    rel_f = np.sort(np.abs(fine), axis=-1) / top_f[:, None]
    rel_c = np.sort(np.abs(coarse), axis=-1) / top_c[:, None]
    return np.maximum(np.abs(np.log(top_f) - np.log(top_c)), np.max(np.abs(rel_f - rel_c), axis=-1))


@single_threaded_blas
def moduli_converged_multipliers(
    floquet: Floquet,
    system: PeriodicSystem,
    speeds,
    e: float = 1.0,
    growth_tol: float = GROWTH_TOL,
    damping: float = 0.0,
    damping_ratio=0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Multipliers (S, 2n) at ``speeds`` with ln max|mu| converged to ``growth_tol`` per
    revolution and every modulus to ``growth_tol`` times the largest (module docstring), and the
    steps per revolution used at each speed. Speeds are checked as
    :meth:`Floquet.check_speeds` does; an adaptation that reaches ``max_steps`` without
    converging raises FourbarInputError naming the speed."""
    if not (np.isfinite(growth_tol) and growth_tol > 0.0):
        raise FourbarInputError(f"growth_tol = {growth_tol!r}: must be positive (per revolution)")
    speeds = floquet.check_speeds(system, speeds, e)
    e = np.broadcast_to(np.asarray(e, dtype=float), speeds.shape)
    ratio = np.broadcast_to(np.asarray(damping_ratio, dtype=float), speeds.shape)
    steps = np.maximum(floquet.steps(system, speeds, float(np.max(np.abs(e)))) // 2, floquet.min_steps)
    previous = multipliers_at_steps(floquet, system, speeds, steps, e, ratio, damping)
    out = previous.copy()
    pending = np.arange(speeds.size)
    while pending.size:
        steps[pending] = np.minimum(2 * steps[pending], floquet.max_steps)
        out[pending] = multipliers_at_steps(
            floquet, system, speeds[pending], steps[pending], e[pending], ratio[pending], damping
        )
        change = _change(out[pending], previous[pending])
        converged = change <= growth_tol
        failed = ~converged & (steps[pending] >= floquet.max_steps)
        if np.any(failed):
            i = int(np.nonzero(failed)[0][0])
            raise FourbarInputError(
                f"speed = {speeds[pending[i]]:g} rad/s: the Floquet multipliers' moduli did not converge within "
                f"max_steps = {floquet.max_steps} steps per revolution (change {change[i]:.1e}, accepted "
                f"{growth_tol:.1e})"
            )
        previous[pending] = out[pending]
        pending = pending[~converged]
    return out, steps


def growth_stability(
    floquet: Floquet,
    system: PeriodicSystem,
    speeds,
    e: float = 1.0,
    growth_tol: float = GROWTH_TOL,
    damping: float = 0.0,
    damping_ratio=0.0,
) -> StabilityResult:
    """:meth:`Floquet.stability` with the moduli converged instead of the monodromy matrix
    (:func:`moduli_converged_multipliers`): the same verdicts, growth rates and moduli at a
    tenth of the cost, the phases coarser."""
    speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
    mult, _ = moduli_converged_multipliers(floquet, system, speeds, e, growth_tol, damping, damping_ratio)
    return floquet.result(system, speeds, mult, e, damping, damping_ratio)
