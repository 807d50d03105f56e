"""The Floquet scan of every interval between critical speeds (combination resonances;
docs/formulation.md section 12).

Harmonic balance finds the speeds at which eq. (32) has a 2 pi- or 4 pi-periodic solution: the
boundaries where a Floquet multiplier leaves the unit circle through +1 or -1. A multiplier can
also leave it as a complex pair (a Krein collision of two modes: a combination resonance near
w = (w_i + w_j) / k), and such a boundary is not a periodic solution, so harmonic balance cannot
see it and one Floquet evaluation at an interval's midpoint cannot rule it out (the steel
crank-rocker of ``tests/data/steel.toml`` has a band 332.7-334.0 rad/s, max|mu| = 1.053, inside
the interval 326.2-337.1 rad/s between two 2 pi critical speeds).

So every interval is scanned: Floquet multipliers on a geometric grid of relative spacing
``resolution`` inside it (with the interval's midpoint among the points), each change of state
(stable / unstable) between neighbouring points refined by bisection to ``bisection_rtol``, and
the interval split there. A band narrower than the grid spacing can still be missed; the
resolution is part of every result that uses the scan.

The grid is integrated with a fixed number of steps per speed (``step_factor`` times the first
guess of :meth:`Floquet.steps`): with the canonical (symplectic) integrator a stable multiplier
stays on the unit circle to round-off whatever the step, so the step only moves the band edges
by O(h^6), and the bisection, which converges the steps as usual, puts the edges right.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .floquet import Floquet
from .periodic import PeriodicSystem


@dataclass
class IntervalScan:
    """The scan of one interval: grid speeds (sorted), max|mu| there, and the leading
    multiplier (complex) at each point."""

    speeds: np.ndarray
    max_multiplier: np.ndarray
    leading: np.ndarray
    tolerance: float

    @property
    def unstable(self) -> np.ndarray:
        return self.max_multiplier > 1.0 + self.tolerance


def grid(lower: float, upper: float, resolution: float) -> np.ndarray:
    """Interior points of a geometric grid of relative spacing ``resolution`` on [lower, upper]
    (cell centres: never on a bound, where the motion is marginal). None for an interval
    narrower than one cell: its midpoint is its only point."""
    span = np.log(upper / lower)
    if span < resolution:
        return np.zeros(0)
    cells = int(np.ceil(span / resolution))
    return lower * (upper / lower) ** ((np.arange(cells) + 0.5) / cells)


#: Speeds per batch of the scan (a progress bar moves once per batch).
SCAN_BATCH = 512


def fixed_step_multipliers(
    floquet: Floquet,
    system: PeriodicSystem,
    speeds,
    e,
    step_factor: int,
    progress=None,
    damping_ratio=0.0,
    damping: float = 0.0,
) -> np.ndarray:
    """Multipliers (S, 2n) at ``speeds`` with ``step_factor`` times the first-guess step count of
    each speed (no adaptation: one integration per speed). ``e`` and the modal damping ratio
    ``damping_ratio`` are scalars or one value per speed (the step count follows the largest e).
    ``progress`` is called with the number of speeds done after each batch. ``damping``: beta of
    the system's damping matrices, as in :meth:`Floquet.monodromy`."""
    speeds = np.asarray(speeds, dtype=float)
    e = np.broadcast_to(np.asarray(e, dtype=float), speeds.shape)
    ratio = np.broadcast_to(np.asarray(damping_ratio, dtype=float), speeds.shape)
    first = floquet.steps(system, speeds, float(np.max(np.abs(e)))) if speeds.size else np.zeros(0, dtype=int)
    steps = np.minimum(first * step_factor, floquet.max_steps)
    out = np.empty((speeds.size, 2 * system.n), dtype=complex)
    for count in np.unique(steps):
        group = np.nonzero(steps == count)[0]
        for start in range(0, group.size, SCAN_BATCH):
            sel = group[start : start + SCAN_BATCH]
            out[sel] = floquet.multipliers(
                system, speeds[sel], e[sel], n_steps=int(count), damping=damping, damping_ratio=ratio[sel]
            )
            if progress is not None:
                progress(sel.size)
    return out


def leading_multiplier(multipliers: np.ndarray) -> np.ndarray:
    """The multiplier of largest modulus in each row."""
    idx = np.argmax(np.abs(multipliers), axis=-1)
    return np.take_along_axis(multipliers, idx[..., None], axis=-1)[..., 0]


def multiplier_kind(mu: complex, tolerance: float = 1e-6) -> str:
    """'2pi' (real positive), '4pi' (real negative) or 'combination' (a complex pair): the type
    of instability a leading multiplier outside the unit circle stands for."""
    if abs(mu.imag) <= tolerance * max(abs(mu), 1.0):
        return "2pi" if mu.real > 0 else "4pi"
    return "combination"


def multipliers_at_steps(
    floquet: Floquet, system: PeriodicSystem, speeds, steps, e, damping_ratio=0.0, damping: float = 0.0
) -> np.ndarray:
    """Multipliers (S, 2n) at ``speeds``, each integrated with its own fixed step count
    ``steps`` (grouped by count: one batched integration per distinct count); ``damping``: beta
    of the system's damping matrices, as in :meth:`Floquet.monodromy`."""
    speeds = np.asarray(speeds, dtype=float)
    steps = np.asarray(steps, dtype=int)
    e = np.broadcast_to(np.asarray(e, dtype=float), speeds.shape)
    ratio = np.broadcast_to(np.asarray(damping_ratio, dtype=float), speeds.shape)
    out = np.empty((speeds.size, 2 * system.n), dtype=complex)
    for count in np.unique(steps):
        sel = np.nonzero(steps == count)[0]
        out[sel] = floquet.multipliers(
            system, speeds[sel], e[sel], n_steps=int(count), damping=damping, damping_ratio=ratio[sel]
        )
    return out


#: The bracket each finer level of the bisection starts from: the coarser level's edge +- this
#: many times the bisection tolerance (widened to the whole bracket where it does not hold the edge).
_REFINE_HALF_WIDTH = 4.0


def bisect_changes(
    floquet: Floquet,
    system: PeriodicSystem,
    left,
    right,
    left_unstable,
    e,
    tolerance: float,
    rtol: float,
    damping_ratio: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Bisect all brackets [left_k, right_k] (state ``left_unstable`` at left, the other at right)
    at once to a relative width ``rtol`` (with the modal damping ratio ``damping_ratio``).
    Returns the edges (bracket midpoints) and the leading multiplier on the unstable side of each,
    which tells the edge's kind.

    The quantity reported is the edge, so the edge is what is converged in the step count
    (docs/formulation.md section 12): each bracket is bisected with a fixed step count (the first
    guess of its lower speed), then again with twice the steps from a narrow bracket around that
    edge, until two levels agree within ``rtol`` (Richardson: the finer one is then within rtol / 63
    for the sixth-order step) or ``max_steps`` is reached. With the symplectic step a verdict away
    from an edge does not depend on the steps, so this costs a few fixed-step integrations per
    level instead of an adaptive one per bisection step (measured 10 modes, case 1: 7 times fewer
    steps for the same edges to 1e-7).
    """
    a0, b0 = np.array(left, dtype=float), np.array(right, dtype=float)
    left_unstable = np.asarray(left_unstable, dtype=bool)
    if not a0.size:
        return np.zeros(0), np.zeros(0, dtype=complex)
    e = float(np.max(np.abs(e))) if np.ndim(e) else float(e)
    ratio = np.broadcast_to(np.asarray(damping_ratio, dtype=float), a0.shape)
    steps = np.minimum(floquet.steps(system, a0, e), floquet.max_steps)
    edges, mu = _bisect_fixed(floquet, system, a0, b0, left_unstable, steps, e, tolerance, rtol, ratio)
    active = steps < floquet.max_steps
    while np.any(active):
        idx = np.nonzero(active)[0]
        finer = np.minimum(2 * steps[idx], floquet.max_steps)
        half = _REFINE_HALF_WIDTH * rtol * edges[idx]
        a, b = np.maximum(a0[idx], edges[idx] - half), np.minimum(b0[idx], edges[idx] + half)
        ends = _unstable(
            multipliers_at_steps(floquet, system, np.concatenate([a, b]), np.tile(finer, 2), e, np.tile(ratio[idx], 2)),
            tolerance,
        )
        holds = (ends[: idx.size] == left_unstable[idx]) & (ends[idx.size :] != left_unstable[idx])
        a, b = np.where(holds, a, a0[idx]), np.where(holds, b, b0[idx])
        new, new_mu = _bisect_fixed(floquet, system, a, b, left_unstable[idx], finer, e, tolerance, rtol, ratio[idx])
        moved = np.abs(new - edges[idx]) > rtol * new
        edges[idx], mu[idx], steps[idx] = new, new_mu, finer
        active[idx] = moved & (finer < floquet.max_steps)
    return edges, mu


def _unstable(multipliers: np.ndarray, tolerance: float) -> np.ndarray:
    return np.max(np.abs(multipliers), axis=-1) > 1.0 + tolerance


def _bisect_fixed(floquet, system, a, b, left_unstable, steps, e, tolerance, rtol, ratio):
    """Bisection of the brackets [a, b] to ``rtol`` with a fixed step count per bracket; the
    edges and the leading multiplier on the unstable side of each."""
    a, b = a.copy(), b.copy()
    unstable_side = np.where(left_unstable, a, b)
    mu_unstable = leading_multiplier(multipliers_at_steps(floquet, system, unstable_side, steps, e, ratio))
    while np.any(b - a > rtol * b):
        open_ = np.nonzero(b - a > rtol * b)[0]
        mid = 0.5 * (a[open_] + b[open_])
        mult = multipliers_at_steps(floquet, system, mid, steps[open_], e, ratio[open_])
        unstable = _unstable(mult, tolerance)
        same_as_left = unstable == left_unstable[open_]
        mu_unstable[open_] = np.where(unstable, leading_multiplier(mult), mu_unstable[open_])
        a[open_] = np.where(same_as_left, mid, a[open_])
        b[open_] = np.where(same_as_left, b[open_], mid)
    return 0.5 * (a + b), mu_unstable
