"""Side-by-side comparisons of our stability results with the paper's Tables 5 and 7."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from fem_core.stability import Floquet
from fem_core.stability.analysis import StabilityAnalysis

from .reference import paper_tables


def _nearest(speeds: np.ndarray, labels: np.ndarray, value: float):
    i = int(np.argmin(np.abs(speeds - value)))
    return float(speeds[i]), str(labels[i])


@dataclass(frozen=True)
class Table5Match:
    """One of Table 5's critical speeds (and Cleghorn et al.'s) and the one of ours matched to it."""

    paper_rad_s: float
    cleghorn_rad_s: float
    paper_link: str
    ours_rad_s: float
    period: str
    order: int
    diff_paper_percent: float
    diff_cleghorn_percent: float


@dataclass(frozen=True)
class CriticalSpeedOfOurs:
    """A critical speed of ours in Table 5's window that the table does not list."""

    speed_rad_s: float
    period: str
    order: int


@dataclass(frozen=True)
class Table5Comparison:
    """Table 5 against our critical speeds (:func:`table5_comparison`)."""

    rows: tuple  # Table5Match, in the table's order
    others_in_window: tuple  # CriticalSpeedOfOurs

    @property
    def max_diff_paper_percent(self) -> float:
        return max(abs(r.diff_paper_percent) for r in self.rows)

    @property
    def max_diff_cleghorn_percent(self) -> float:
        return max(abs(r.diff_cleghorn_percent) for r in self.rows)

    def as_dict(self) -> dict:
        """The JSON of ``table5.json`` and of ``critical-speeds --paper --json``."""
        return {
            "rows": [asdict(r) for r in self.rows],
            "max_diff_paper_percent": self.max_diff_paper_percent,
            "max_diff_cleghorn_percent": self.max_diff_cleghorn_percent,
            "others_in_window": [asdict(o) for o in self.others_in_window],
        }


def table5_comparison(analysis: StabilityAnalysis) -> Table5Comparison:
    """Each of Table 5's 20 critical speeds (and Cleghorn et al.'s) against ours.

    The table lists tongues by both bounds (pairs equal to the printed digits), so the match is
    one-to-one: the assignment of table values to distinct critical speeds of ours that
    minimises the total relative difference; ``others_in_window``: ours in the table's window
    that it does not list.
    """
    from scipy.optimize import linear_sum_assignment

    t5 = paper_tables()["table5"]
    speeds, labels, orders, _ = analysis.critical.merged()
    paper = np.array(t5["present_paper"])
    cleghorn = np.array(t5["cleghorn_et_al"])

    def match(values):
        cost = np.abs(speeds[None, :] - values[:, None]) / values[:, None]
        rows, cols = linear_sum_assignment(cost)
        out = np.empty(values.size, dtype=int)
        out[rows] = cols
        return out

    mp, mc = match(paper), match(cleghorn)
    rows = tuple(
        Table5Match(
            paper_rad_s=float(paper[i]),
            cleghorn_rad_s=float(cleghorn[i]),
            paper_link=t5["predominant_link"][i],
            ours_rad_s=float(speeds[mp[i]]),
            period=str(labels[mp[i]]),
            order=int(orders[mp[i]]),
            diff_paper_percent=float(100.0 * (speeds[mp[i]] - paper[i]) / paper[i]),
            diff_cleghorn_percent=float(100.0 * (speeds[mc[i]] - cleghorn[i]) / cleghorn[i]),
        )
        for i in range(paper.size)
    )
    lo, hi = paper.min() * 0.995, paper.max() * 1.005
    used = set(mp.tolist())
    others = tuple(
        CriticalSpeedOfOurs(float(w), str(p), int(o))
        for k, (w, p, o) in enumerate(zip(speeds, labels, orders, strict=True))
        if lo <= w <= hi and k not in used
    )
    return Table5Comparison(rows, others)


@dataclass(frozen=True)
class Table7Range:
    """One of Table 7's unstable ranges: our multiplier at its midpoint (order 1, unbounded: at
    1.2 times its lower bound) and our critical speeds nearest to its bounds."""

    order: int
    paper_lower_rad_s: float
    paper_upper_rad_s: float | None
    paper_midpoint_rad_s: float
    our_multiplier_at_paper_midpoint: float
    our_nearest_to_lower_rad_s: float
    our_nearest_to_lower_period: str
    our_nearest_to_upper_rad_s: float | None
    our_nearest_to_upper_period: str | None


@dataclass(frozen=True)
class PaperStableGap:
    """A stable gap between Table 7's ranges as our Floquet analysis sees it."""

    paper_stable_gap_rad_s: tuple  # (lower, upper)
    fraction_unstable_ours: float
    max_multiplier_ours: float


@dataclass(frozen=True)
class Table7Comparison:
    """Table 7 against our analysis of case 4 (:func:`table7_comparison`)."""

    ranges: tuple  # Table7Range
    stable_gaps: tuple  # PaperStableGap

    def as_dict(self) -> dict:
        """The JSON of ``table7.json`` and of ``critical-speeds --paper --json``."""
        gaps = [dict(asdict(g), paper_stable_gap_rad_s=list(g.paper_stable_gap_rad_s)) for g in self.stable_gaps]
        return {"ranges": [asdict(r) for r in self.ranges], "stable_gaps": gaps}


def table7_comparison(analysis: StabilityAnalysis, gap_samples: int = 60) -> Table7Comparison:
    """The paper's six unstable ranges of case 4 next to ours, and our Floquet state inside the
    paper's ranges and stable gaps.

    For each range: our critical speeds nearest to its bounds, the Floquet multiplier at its
    midpoint (order 1 is unbounded: tested at 1.2 x its lower bound). For the stable gaps
    between the paper's ranges: the fraction of ``gap_samples`` speeds (geometric) that our
    model finds unstable, and the largest multiplier there.
    """
    t7 = paper_tables()["table7"]
    speeds, labels, _, _ = analysis.critical.merged()
    floquet = Floquet()
    rows = []
    for order, lo, hi in zip(t7["order"], t7["lower"], t7["upper"], strict=True):
        mid = 1.2 * lo if hi is None else 0.5 * (lo + hi)
        mult = float(floquet.stability(analysis.system, [mid]).max_multiplier[0])
        near_lo = _nearest(speeds, labels, lo)
        near_hi = _nearest(speeds, labels, hi) if hi is not None else (None, None)
        rows.append(Table7Range(order, lo, hi, mid, mult, near_lo[0], near_lo[1], near_hi[0], near_hi[1]))
    bounds = sorted((lo, hi) for lo, hi in zip(t7["lower"], t7["upper"], strict=True) if hi is not None)
    tops = [lo for lo, hi in zip(t7["lower"], t7["upper"], strict=True) if hi is None]
    edges = [b for pair in bounds for b in pair] + tops
    gaps = []
    for a, b in zip(edges[1::2], edges[2::2], strict=False):
        if b <= a:
            continue
        sample = np.geomspace(a, b, gap_samples + 2)[1:-1]
        mult = floquet.stability(analysis.system, sample).max_multiplier
        unstable = mult > 1.0 + analysis.intervals[0].tolerance if analysis.intervals else mult > 1.0
        gaps.append(PaperStableGap((a, b), float(np.mean(unstable)), float(mult.max())))
    return Table7Comparison(tuple(rows), tuple(gaps))
