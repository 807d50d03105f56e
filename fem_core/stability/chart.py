"""The stability chart (the paper's Fig. 6): critical speeds against the fictitious parameter e.
(docs/formulation.md section 14)

For each e in [0, 1] the harmonic balance gives the critical speeds of both periods inside a
speed window, and every interval between consecutive ones is classified by the Floquet
multiplier at its midpoint, so the shaded (unstable) regions are Floquet-confirmed rather than
inferred from the period types of their bounds.

Note: with configuration-dependent natural frequencies (Lambda depends on phi2) the system is
parametrically excited even at e = 0, so the unstable ranges do not shrink to points as e -> 0,
contrary to the paper's remark; the chart shows it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..threads import single_threaded_blas
from .floquet import Floquet
from .harmonic_balance import HarmonicBalance
from .periodic import PeriodicSystem
from .results import stability_tolerance
from .scan import fixed_step_multipliers


@dataclass
class StabilityChart:
    """Critical speeds and Floquet-classified intervals for a grid of e.

    Attributes
    ----------
    e : (E,) values of the fictitious parameter
    speed_range : (lo, hi) window (rad/s)
    critical : list over e of (speeds, periods) arrays
    intervals : list over e of arrays (K, 4): lower, upper, midpoint |mu|_max, unstable (1), stable
        (0) or not checked (NaN, narrower than the figure resolves)
    """

    e: np.ndarray
    speed_range: tuple[float, float]
    critical: list
    intervals: list

    def raster(self, speeds) -> np.ndarray:
        """State (1 unstable, 0 stable, NaN not checked / outside) on a grid of speeds, for
        every e: shape (len(e), len(speeds))."""
        speeds = np.asarray(speeds, dtype=float)
        out = np.full((self.e.size, speeds.size), np.nan)
        for i, block in enumerate(self.intervals):
            if block.size == 0:
                continue
            k = np.searchsorted(block[:, 0], speeds, side="right") - 1
            inside = (k >= 0) & (speeds <= block[np.clip(k, 0, None), 1])
            out[i, inside] = block[k[inside], 3]
        return out

    def rows_critical(self):
        """(e, speed_rad_s, period) rows, for CSV."""
        return [
            (float(e), float(w), str(per))
            for e, (ws, ps) in zip(self.e, self.critical, strict=True)
            for w, per in zip(ws, ps, strict=True)
        ]

    def rows_intervals(self):
        """(e, lower, upper, max_multiplier, state) rows for CSV; state "unstable", "stable" or
        "not checked"."""
        label = {1.0: "unstable", 0.0: "stable"}
        return [
            (float(e), *map(float, row[:3]), label.get(float(row[3]), "not checked"))
            for e, block in zip(self.e, self.intervals, strict=True)
            for row in block
        ]


def default_window(lam: np.ndarray) -> tuple[float, float]:
    """Speed window from order 24 of the first mode (w1 / 12) to beyond order 1 of the highest
    retained mode (2.5 w_m), with w_j the cycle means of sqrt(Lambda_jj)."""
    means = np.sqrt(np.mean(np.diagonal(lam, axis1=1, axis2=2), axis=0))
    return float(means[0]) / 12.0, 2.5 * float(means[-1])


#: The chart's Floquet steps per revolution, in multiples of the integrator's first guess at each
#: interval's midpoint. Measured over the four paper cases x 101 values of e (29 001 intervals):
#: the states with 1 equal those with 8 in every interval, and an unstable midpoint's |mu| moves
#: by at most 4.0e-5 relative (6.7e-7 with 2, which cost 1.4-1.8 times as much).
CHART_STEP_FACTOR = 1


@single_threaded_blas
def stability_chart(
    system: PeriodicSystem,
    speed_range,
    e_values,
    n_harmonics: int = 33,
    floquet_steps: int | None = None,
    min_width: float | None = None,
    progress=None,
    step_factor: int = CHART_STEP_FACTOR,
) -> StabilityChart:
    """Critical speeds inside ``speed_range`` for each e, with the Floquet state of each
    interval between them.

    The convergence filter of the harmonic balance is not needed inside a window well above
    the lowest resolved speed, so it is skipped here (it halves the cost); the Floquet check of
    every interval catches anything spurious anyway. The Floquet integration uses a fixed step
    count per interval (``floquet_steps``, default ``step_factor`` times the integrator's first
    guess at the interval's speed, :data:`CHART_STEP_FACTOR`): enough for a chart, since the
    symplectic integrator keeps a stable multiplier on the unit circle whatever the step and
    only shifts boundaries slightly (the measurement is at :data:`CHART_STEP_FACTOR`).

    Intervals of relative width below ``min_width`` (default 1/2000 of ln(hi / lo), below a
    pixel of the log-scaled figure) are not integrated: their state is NaN ("not checked") in
    the result and they are not shaded; their bounding critical curves are still drawn. At e = 1 the full analysis
    (:func:`~fem_core.stability.analysis.stability_analysis`) classifies every interval.
    ``progress``: called with 1 after each value of e (a progress bar's ``update``).
    """
    lo, hi = speed_range
    hb = HarmonicBalance(n_harmonics, system.max_harmonic, convergence_drop=0)
    floquet = Floquet()
    e_values = np.asarray(e_values, dtype=float)
    critical, edges_all = [], []
    for e in e_values:
        w2, w4 = hb.critical_speeds_only(system, e)
        speeds = np.concatenate([w2, w4])
        labels = np.array(["2pi"] * w2.size + ["4pi"] * w4.size)
        order = np.argsort(speeds, kind="stable")
        speeds, labels = speeds[order], labels[order]
        keep = (speeds >= lo) & (speeds <= hi)
        critical.append((speeds[keep], labels[keep]))
        edges_all.append(np.concatenate([[lo], speeds[keep], [hi]]))
        if progress is not None:
            progress(1)
    # One batched Floquet call for every visible interval of every e. The chart's speed axis is
    # logarithmic, so "visible" is a relative width: 1/2000 of the window's log range.
    min_width = np.log(hi / lo) / 2000.0 if min_width is None else min_width
    mids = np.concatenate([0.5 * (ed[:-1] + ed[1:]) for ed in edges_all])
    widths = np.concatenate([np.diff(ed) for ed in edges_all]) / mids
    e_of = np.concatenate([np.full(ed.size - 1, e) for e, ed in zip(e_values, edges_all, strict=True)])
    check = widths >= min_width
    mult = np.full(mids.size, np.nan)
    if np.any(check):
        idx = np.nonzero(check)[0]
        if floquet_steps:
            mu = floquet.multipliers(system, mids[idx], e_of[idx], n_steps=int(floquet_steps))
        else:
            mu = fixed_step_multipliers(floquet, system, mids[idx], e_of[idx], step_factor=step_factor)
        mult[idx] = np.max(np.abs(mu), axis=-1)
    tol = stability_tolerance(system)
    state = np.where(np.isnan(mult), np.nan, (mult > 1.0 + tol).astype(float))
    intervals, start = [], 0
    for ed in edges_all:
        k = ed.size - 1
        block = np.column_stack([ed[:-1], ed[1:], mult[start : start + k], state[start : start + k]])
        intervals.append(block[ed[1:] > ed[:-1]])
        start += k
    return StabilityChart(e=e_values, speed_range=(float(lo), float(hi)), critical=critical, intervals=intervals)
