"""What the paper computed: the force-analysis-scale study of Table 7 (docs/formulation.md
section 20).

Hypothesis under test: the rigid-body force analysis entered the paper's Kbar g times too
small (a force analysis returning kilogram-force, or dividing by g once too often). Its two
products in N(x), the joint force Pbar_o at the link's reference point and the axial
acceleration abar_ox, are scaled by S (``force_analysis_scale``); the centrifugal part of N(x),
the mass and the gyroscopic terms stay as derived. ``--axial-force-scale`` cannot test this: it
scales the centrifugal stiffening too.

The fit: with the paper's own settings (2 modes, N_FFT 1024, N1 16, N2 33) on case 4, find the S
whose unstable ranges best match Table 7's eleven bounds, least squares in log speed. Two rules
form ranges from critical speeds:

* ``paper``: the critical speeds of each period, sorted, pair up in turn and each pair encloses
  an unstable range (see :func:`paper_rule_ranges`; the paper's section 5 after Bolotin);
* ``ours``: every interval between critical speeds classified by Floquet at its midpoint, and
  consecutive unstable intervals merged into one range.

Each of the paper's six ranges is matched to one of ours by the assignment minimising
|log(lo/lo_p)| + |log(hi/hi_p)| over all rows (one-to-one). The interval on S is the profile
(likelihood-ratio) interval of nonlinear least squares: RSS(S) <= RSS_min (1 + F_{1,n-1} / (n-1)).
The residual is piecewise smooth in S (the assignment can switch), so S is scanned on a grid
and refined locally; the interval's edges are bisected on the grid's brackets.

Weak points, stated plainly: the eleven bounds come from one table of one case; the fit says
which S makes our model look like the paper's numbers, not that the paper made this slip.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.stats

from fem_core.assembly import ReducedSystem
from fem_core.eigen import eigen_sweep
from fem_core.mechanism import Mechanism
from fem_core.modal import modal_model
from fem_core.settings import PAPER
from fem_core.stability import HarmonicBalance, PeriodicSystem
from fem_core.stability.analysis import classify_intervals
from fem_core.stability.results import CriticalSpeeds
from fem_core.threads import single_threaded_blas

from .reference import paper_tables

#: g (m/s^2): the slip under test would scale the force analysis by 1/g.
STANDARD_GRAVITY = 9.80665
#: The fit's window (rad/s): 0.8 x the lowest of Table 7's bounds to 1.5 x its highest.
TABLE7_WINDOW = (29.0, 700.0)
RULES = ("paper", "ours")
#: The paper's settings (section 5 of the paper): modes, N_FFT, N1, N2.

#: Confidence level of the profile interval on S.
CONFIDENCE = 0.95


@dataclass(frozen=True)
class UnstableRange:
    """An unstable range as one rule forms it; ``upper`` None: unbounded (above the window)."""

    lower: float
    upper: float | None
    lower_period: str
    upper_period: str | None
    lower_order: int
    upper_order: int | None

    def as_dict(self) -> dict:
        return {
            "lower_rad_s": self.lower,
            "upper_rad_s": self.upper,
            "lower_period": self.lower_period,
            "upper_period": self.upper_period,
            "lower_order": self.lower_order,
            "upper_order": self.upper_order,
        }


def paper_rule_ranges(critical: CriticalSpeeds, window=TABLE7_WINDOW) -> list[UnstableRange]:
    """The paper's rule as its tables apply it: the critical speeds of one period, sorted, pair
    up in turn (first with second, third with fourth, ...), and each pair encloses an unstable
    range; an unpaired highest one opens a range unbounded above ("465.448 to unbounded").
    Ranges of the two periods may overlap; each is a range of its own. Ranges are clipped to
    ``window`` (one reaching above its top is unbounded).

    Pairing, not neighbours in the merged list: two neighbouring bounds of the same period can
    belong to two different tongues (the gap between them is stable), which the literal
    neighbour reading of the rule would call unstable."""
    out: list[UnstableRange] = []
    for period, speeds, orders in (
        ("2pi", critical.period_2pi, critical.orders_2pi),
        ("4pi", critical.period_4pi, critical.orders_4pi),
    ):
        orders = orders if orders.size == speeds.size else np.zeros(speeds.size, dtype=int)
        for a in range(0, speeds.size, 2):
            lower = float(speeds[a])
            upper = float(speeds[a + 1]) if a + 1 < speeds.size else None
            if lower >= window[1] or (upper is not None and upper <= window[0]):
                continue
            closed = upper is not None and upper < window[1]
            out.append(
                UnstableRange(
                    lower,
                    upper if closed else None,
                    period,
                    period if closed else None,
                    int(orders[a]),
                    int(orders[a + 1]) if closed else None,
                )
            )
    return sorted(out, key=lambda r: r.lower)


def our_rule_ranges(intervals, window=TABLE7_WINDOW) -> list[UnstableRange]:
    """Floquet-classified intervals (:func:`fem_core.stability.analysis.classify_intervals`),
    consecutive unstable ones merged; a range reaching the window's top is unbounded."""
    out: list[UnstableRange] = []
    previous_unstable = False
    for iv in intervals:
        if not iv.unstable:
            previous_unstable = False
            continue
        top = iv.upper if iv.upper is not None and iv.upper < window[1] else None
        if previous_unstable:
            last = out.pop()
            iv_lower, lower_period, lower_order = last.lower, last.lower_period, last.lower_order
        else:
            iv_lower, lower_period, lower_order = iv.lower, iv.lower_period, iv.order
        out.append(
            UnstableRange(
                iv_lower, top, lower_period, iv.upper_period if top else None, lower_order, iv.order if top else None
            )
        )
        previous_unstable = True
    return out


@dataclass
class Table7Match:
    """Table 7's six ranges matched to ours. ``residuals``: log(ours / paper) of the eleven
    bounds (lower bounds of rows 1-6, then upper bounds of rows 2-6); ``matched``: our range per
    row (None where we have none)."""

    residuals: np.ndarray
    matched: list
    ranges: list

    @property
    def rss(self) -> float:
        return float(np.sum(self.residuals**2))

    def rows(self) -> list[dict]:
        t7 = paper_tables()["table7"]
        out = []
        finite = [k for k, hi in enumerate(t7["upper"]) if hi is not None]
        for k, (order, lo, hi) in enumerate(zip(t7["order"], t7["lower"], t7["upper"], strict=True)):
            ours = self.matched[k]
            res_hi = self.residuals[6 + finite.index(k)] if k in finite else None
            out.append(
                {
                    "paper_order": order,
                    "paper_lower_rad_s": lo,
                    "paper_upper_rad_s": hi,
                    "ours": None if ours is None else ours.as_dict(),
                    "lower_residual_percent": 100.0 * float(np.expm1(self.residuals[k])),
                    "upper_residual_percent": None if res_hi is None else 100.0 * float(np.expm1(res_hi)),
                }
            )
        return out


#: Cost of matching a bounded row to an unbounded range or the reverse (log units): far more
#: than any real mismatch, so the assignment pairs them only when nothing else is left.
_KIND_MISMATCH = 10.0


def match_table7(ranges: list[UnstableRange], window=TABLE7_WINDOW) -> Table7Match:
    """Assign Table 7's rows to ``ranges`` one-to-one (minimum total log distance of the bounds)."""
    t7 = paper_tables()["table7"]
    lower = np.array(t7["lower"], dtype=float)
    upper = np.array([np.nan if v is None else v for v in t7["upper"]])
    top = float(window[1])
    if not ranges:
        residuals = np.full(11, np.log(top / lower.max()))
        return Table7Match(residuals, [None] * 6, ranges)
    lo = np.array([r.lower for r in ranges])
    hi = np.array([top if r.upper is None else r.upper for r in ranges])
    open_top = np.array([r.upper is None for r in ranges])
    cost = np.abs(np.log(lo[None, :] / lower[:, None]))
    bounded = np.isfinite(upper)
    cost[bounded] += np.abs(np.log(hi[None, :] / upper[bounded, None]))
    cost += _KIND_MISMATCH * (open_top[None, :] != ~bounded[:, None])
    rows, cols = scipy.optimize.linear_sum_assignment(cost)
    matched: list = [None] * lower.size
    for r, c in zip(rows, cols, strict=True):
        matched[r] = ranges[c]
    res_lo = np.array([np.log(m.lower / lower[k]) if m else np.log(top / lower[k]) for k, m in enumerate(matched)])
    res_hi = np.array(
        [
            np.log((top if m is None or m.upper is None else m.upper) / upper[k])
            for k, m in enumerate(matched)
            if bounded[k]
        ]
    )
    return Table7Match(np.concatenate([res_lo, res_hi]), matched, ranges)


class ScaleStudy:
    """The paper's analysis of one mechanism at any force-analysis scales (S_P, S_a).

    P of eq. (32) is affine in the two scales (and C, Lambda do not depend on them), so three
    modal models, at (0, 0), (1, 0) and (0, 1), give every other exactly up to round-off:
    P(S_P, S_a) = P00 + S_P (P10 - P00) + S_a (P01 - P00). One eigen sweep serves all three.
    ``knob = "axial"`` scales the whole axial force instead (``axial_force_scale``, one number).
    """

    def __init__(self, mech: Mechanism, knob: str = "force-analysis", n_modes: int = PAPER.modes):
        if knob not in ("force-analysis", "axial"):
            raise ValueError(f"knob = {knob!r}")
        self.system = ReducedSystem(mech)
        nfft = PAPER.model.n_fft
        sweep = eigen_sweep(self.system, nfft, n_modes)

        def model(axial, force):
            return modal_model(
                self.system, n_modes, nfft, sweep=sweep, axial_force_scale=axial, force_analysis_scale=force
            )

        if knob == "axial":
            self._base = model(0.0, 1.0)
            self._parts = [model(1.0, 1.0).p - self._base.p]
        else:
            self._base = model(1.0, (0.0, 0.0))
            self._parts = [model(1.0, (1.0, 0.0)).p - self._base.p, model(1.0, (0.0, 1.0)).p - self._base.p]
        self._hb = HarmonicBalance(PAPER.harmonics, PAPER.coef_harmonics)
        self._cache: dict = {}

    def _scales(self, scale) -> tuple[float, ...]:
        values = np.broadcast_to(np.asarray(scale, dtype=float), (len(self._parts),))
        return tuple(float(v) for v in values)

    def periodic(self, scale) -> PeriodicSystem:
        s = self._scales(scale)
        p = self._base.p + sum(v * part for v, part in zip(s, self._parts, strict=True))
        return PeriodicSystem(self._base.lam, self._base.c, p, PAPER.coef_harmonics)

    @single_threaded_blas
    def ranges(self, scale, rule: str) -> list[UnstableRange]:
        """The unstable ranges by ``rule`` at ``scale`` (cached per scale and rule). Only the
        rule ``ours`` needs the Floquet classification of every interval; the paper's needs the
        critical speeds alone."""
        key = self._scales(scale)
        entry = self._cache.setdefault(key, {})
        if "critical" not in entry:
            entry["system"] = self.periodic(key)
            entry["critical"] = self._hb.critical_speeds(entry["system"])
        if rule not in entry:
            if rule == "paper":
                entry[rule] = paper_rule_ranges(entry["critical"])
            elif rule == "ours":
                intervals = classify_intervals(
                    entry["system"], entry["critical"], self._base.link_energy_share, window=TABLE7_WINDOW
                )
                entry[rule] = our_rule_ranges(intervals)
            else:
                raise ValueError(f"rule = {rule!r}: one of {RULES}")
        return entry[rule]

    def match(self, scale, rule: str) -> Table7Match:
        return match_table7(self.ranges(scale, rule))


@dataclass
class ScaleFit:
    """Least-squares S for one rule, with its profile interval and the residuals there."""

    rule: str
    scale: float
    interval: tuple[float, float]
    rss: float
    match: Table7Match
    grid_scales: np.ndarray
    grid_rss: np.ndarray

    @property
    def contains_one_over_g(self) -> bool:
        return bool(self.interval[0] <= 1.0 / STANDARD_GRAVITY <= self.interval[1])

    @property
    def interval_at_grid_edge(self) -> tuple[bool, bool]:
        """Whether the interval runs into the grid's ends (then it is wider than shown)."""
        return (self.interval[0] <= self.grid_scales[0], self.interval[1] >= self.grid_scales[-1])

    def as_dict(self) -> dict:
        return {
            "rule": self.rule,
            "force_analysis_scale": self.scale,
            "interval": list(self.interval),
            "interval_at_grid_edge": list(self.interval_at_grid_edge),
            "confidence": CONFIDENCE,
            "rss_log": self.rss,
            "rms_percent": 100.0 * float(np.sqrt(self.rss / self.match.residuals.size)),
            "one_over_g": 1.0 / STANDARD_GRAVITY,
            "one_over_g_inside": self.contains_one_over_g,
            "table7_residuals": self.match.rows(),
        }


DEFAULT_GRID = np.geomspace(0.02, 1.5, 45)


def fit_scale(study: ScaleStudy, rule: str, grid=DEFAULT_GRID) -> ScaleFit:
    """Fit one scale (S_P = S_a = S) to Table 7 by ``rule`` (see the module docstring)."""
    grid = np.asarray(grid, dtype=float)
    rss = np.array([study.match(s, rule).rss for s in grid])
    k = int(np.argmin(rss))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    opt = scipy.optimize.minimize_scalar(
        lambda u: study.match(np.exp(u), rule).rss,
        bounds=(np.log(lo), np.log(hi)),
        method="bounded",
        options={"xatol": 1e-4},
    )
    best = float(np.exp(opt.x)) if opt.fun < rss[k] else float(grid[k])
    match = study.match(best, rule)
    n = match.residuals.size  # Table 7's eleven bounds
    threshold = match.rss * (1.0 + scipy.stats.f.ppf(CONFIDENCE, 1, n - 1) / (n - 1))

    def inside(s):
        return study.match(s, rule).rss <= threshold

    def edge(a, b):  # a inside, b outside: bisect in log S
        for _ in range(14):
            m = float(np.sqrt(a * b))
            a, b = (m, b) if inside(m) else (a, m)
        return a

    below = [s for s in grid if s < best]
    above = [s for s in grid if s > best]
    lo_out = next((s for s in reversed(below) if not inside(s)), None)
    hi_out = next((s for s in above if not inside(s)), None)
    interval = (
        float(grid[0]) if lo_out is None else edge(best, lo_out),
        float(grid[-1]) if hi_out is None else edge(best, hi_out),
    )
    return ScaleFit(rule, best, interval, match.rss, match, grid, rss)


@dataclass
class TwoScaleFit:
    """Separate scales on Pbar_o (``joint_force_scale``) and abar_ox (``acceleration_scale``).

    ``f_statistic``, ``p_value``: the F-test of the restriction S_P = S_a against this fit
    (a large p: the data do not distinguish the two scales, which supports one slip)."""

    rule: str
    joint_force_scale: float
    acceleration_scale: float
    rss: float
    restricted_rss: float
    f_statistic: float
    p_value: float

    def as_dict(self) -> dict:
        return {
            "rule": self.rule,
            "joint_force_scale": self.joint_force_scale,
            "acceleration_scale": self.acceleration_scale,
            "rss_log": self.rss,
            "restricted_rss_log": self.restricted_rss,
            "f_statistic": self.f_statistic,
            "p_value_equal_scales": self.p_value,
        }


def fit_two_scales(study: ScaleStudy, one: ScaleFit, max_evaluations: int = 80) -> TwoScaleFit:
    """Nelder-Mead on (log S_P, log S_a) from the one-scale fit."""
    rule = one.rule

    def rss(u):
        return study.match(tuple(np.exp(u)), rule).rss

    start = np.log([one.scale, one.scale])
    simplex = np.array([start, start + [0.25, 0.0], start + [0.0, 0.25]])
    opt = scipy.optimize.minimize(
        rss,
        start,
        method="Nelder-Mead",
        options={"initial_simplex": simplex, "maxfev": max_evaluations, "xatol": 1e-3, "fatol": 1e-9},
    )
    u = opt.x if opt.fun < one.rss else start
    best = min(float(opt.fun), one.rss)
    n = one.match.residuals.size
    f_stat = (one.rss - best) / (best / (n - 2)) if best > 0.0 else float("inf")
    return TwoScaleFit(
        rule,
        float(np.exp(u[0])),
        float(np.exp(u[1])),
        best,
        one.rss,
        float(f_stat),
        float(scipy.stats.f.sf(f_stat, 1, n - 2)),
    )


def width_matching_scales(study: ScaleStudy, grid=DEFAULT_GRID, rule: str = "paper") -> list[dict]:
    """Tongue by tongue: the scale at which our range matched to each bounded row of Table 7
    has the paper's width (the first crossing below S = 1, log-log interpolation on ``grid``),
    and its inverse, "how many times weaker" the paper's excitation is for that tongue."""
    t7 = paper_tables()["table7"]
    grid = np.sort(np.asarray(grid, dtype=float))
    rows = []
    for k, (order, lo, hi) in enumerate(zip(t7["order"], t7["lower"], t7["upper"], strict=True)):
        if hi is None:
            continue
        widths = []
        for s in grid:
            m = study.match(s, rule).matched[k]
            widths.append(np.nan if m is None or m.upper is None else m.upper - m.lower)
        ratio = np.log(np.maximum(np.array(widths), 1e-12) / (hi - lo))
        scale = None
        for i in range(grid.size - 1, 0, -1):  # from the top down: the first sign change
            if grid[i] > 1.0 or not (np.isfinite(ratio[i]) and np.isfinite(ratio[i - 1])):
                continue
            if ratio[i] >= 0.0 > ratio[i - 1] or ratio[i] <= 0.0 < ratio[i - 1]:
                t = ratio[i] / (ratio[i] - ratio[i - 1])
                scale = float(np.exp(np.log(grid[i]) + t * (np.log(grid[i - 1]) - np.log(grid[i]))))
                break
        physical = study.match(1.0, rule).matched[k]
        rows.append(
            {
                "paper_order": order,
                "paper_width_rad_s": hi - lo,
                "our_width_at_scale_1_rad_s": None
                if physical is None or physical.upper is None
                else physical.upper - physical.lower,
                "matching_scale": scale,
                "times_weaker": None if scale is None else 1.0 / scale,
            }
        )
    return rows
