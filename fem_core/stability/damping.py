"""Damping as designers set it: a modal damping ratio zeta, its stiffness-proportional
equivalent, the damping ratio that suppresses each unstable range, and the parts of the ranges
that survive a given damping (docs/formulation.md section 22).

A modal damping ratio zeta adds 2 zeta w_n,j fdot_j to each modal equation (eq. 30), in the crank
angle (2 zeta Lambda^(1/2) / w2) f' to eq. (32); :class:`~fem_core.stability.floquet.Floquet`
takes it as ``damping_ratio`` (one value or one per speed) next to the stiffness-proportional
``damping`` beta. Routes that integrate beta K only (the nodal route, Exudyn) get the
stiffness-proportional equivalent matched at one reference mode, beta = 2 zeta / w_ref, with
w_ref the cycle mean of that mode's frequency: that mode then has the ratio zeta on average, a
mode of frequency w_j the ratio zeta w_j / w_ref.

The suppression threshold of an unstable range is the smallest zeta at which max|mu| <= 1 +
:data:`~fem_core.stability.results.STABILITY_TOLERANCE` at every speed of the range. With
zeta*(w) the threshold at one speed (damping lowers max|mu| monotonically there: the growth per
revolution falls by about 2 pi zeta w_n / w2), the range's threshold is max over w of zeta*(w):

* each range is covered by a geometric grid of cell centres (its peak from the Floquet scan
  among them), integrated by the fixed-step Floquet of :mod:`fem_core.stability.scan`, all
  ranges and all trial ratios at once (zeta is a weight per speed of one more step array);
* zeta*(w) is found by bracketed root-finding on ln max|mu| (regula falsi, Illinois variant:
  the growth is nearly linear in zeta), first at the grid point whose growth promises the
  largest threshold, then at the other points only where that threshold (the incumbent) does
  not already stabilise them (branch and bound: most points cost one integration);
* the incumbent's speed is refined by halving the grid spacing around it, ``refine_rounds``
  times;
* the incumbent's bracket is confirmed, and narrowed, by the adaptive integration.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import FourbarInputError
from ..settings import ScanSettings
from ..threads import single_threaded_blas
from .floquet import Floquet
from .periodic import PeriodicSystem
from .results import STABILITY_TOLERANCE
from .scan import fixed_step_multipliers, grid, leading_multiplier

#: Thresholds below this are below what the integration resolves (a growth of about 1e-6 per
#: revolution and less): reported as found by the fixed steps, not confirmed, shown as "< 1e-06".
RESOLVED_RATIO = 1e-6


def check_damping_ratio(value, name: str = "damping_ratio") -> float:
    """A modal damping ratio: finite, 0 <= zeta < 1 (FourbarInputError naming ``name``)."""
    try:
        zeta = float(value)
    except (TypeError, ValueError):
        raise FourbarInputError(f"{name} = {value!r}: must be a number") from None
    if not (np.isfinite(zeta) and 0.0 <= zeta < 1.0):
        raise FourbarInputError(f"{name} = {zeta!r}: must be at least 0 and below 1")
    return zeta


def equivalent_stiffness_damping(damping_ratio: float, reference_frequency: float) -> float:
    """beta (s) of D = beta K that gives a mode of circular frequency ``reference_frequency``
    (rad/s) the damping ratio ``damping_ratio``: beta = 2 zeta / w_ref (a mode of frequency w
    then has zeta w / w_ref)."""
    zeta = check_damping_ratio(damping_ratio)
    if not (np.isfinite(reference_frequency) and reference_frequency > 0.0):
        raise FourbarInputError(f"reference frequency = {reference_frequency!r}: must be positive (rad/s)")
    return 2.0 * zeta / float(reference_frequency)


def reference_frequency(system, mode: int = 1, n_angles: int = 16) -> float:
    """Cycle mean (rad/s) of the natural frequency of ``mode`` (1 = the lowest) of a
    :class:`~fem_core.assembly.ReducedSystem`, over ``n_angles`` crank angles."""
    from ..eigen import natural_frequencies

    omega, _ = natural_frequencies(system, 2.0 * np.pi * np.arange(n_angles) / n_angles, mode)
    return float(np.mean(omega[:, mode - 1]))


# ---------------------------------------------------------------------------- thresholds
@dataclass(frozen=True)
class SuppressionSettings:
    """How the suppression thresholds are searched.

    Attributes
    ----------
    resolution : relative spacing of each range's grid (0.25 % of speed); ``min_points`` to
        ``max_points`` points per range
    refine_rounds : halvings of the spacing around the speed with the largest threshold
    rtol : relative width of the final bracket of each threshold
    max_ratio : the largest zeta tried; a range still unstable there is reported as not
        suppressed (None)
    step_factor : the fixed-step integration's steps, in multiples of the first guess
    tolerance : max|mu| <= 1 + tolerance counts as suppressed
    """

    resolution: float = 2.5e-3
    min_points: int = 5
    max_points: int = 64
    refine_rounds: int = 6
    rtol: float = 1e-4
    max_ratio: float = 0.99
    step_factor: int = 1
    tolerance: float = STABILITY_TOLERANCE

    def __post_init__(self):
        if not (np.isfinite(self.resolution) and 0.0 < self.resolution <= 0.1):
            raise FourbarInputError(f"resolution = {self.resolution!r}: must be in (0, 0.1] (relative)")
        if not 1 <= self.min_points <= self.max_points:
            raise FourbarInputError(f"points = {self.min_points}..{self.max_points}: need 1 <= min <= max")
        if not (0.0 < self.rtol < 0.1):
            raise FourbarInputError(f"rtol = {self.rtol!r}: must be in (0, 0.1)")
        check_damping_ratio(self.max_ratio, "max_ratio")
        if self.step_factor < 1 or self.refine_rounds < 0:
            raise FourbarInputError("step_factor must be at least 1 and refine_rounds at least 0")


@dataclass(frozen=True)
class SuppressionThreshold:
    """The damping ratio that suppresses one unstable range (speeds in rad/s).

    Attributes
    ----------
    lower, upper : the range (upper None: unbounded above, searched up to ``searched_to``)
    damping_ratio : the smallest zeta with max|mu| <= 1 + tolerance over the range; None where
        even ``max_ratio`` leaves it unstable
    speed : where the instability survives longest (the argmax of the threshold at one speed)
    undamped_max_multiplier : max|mu| there without damping
    max_ratio : the largest ratio tried
    evaluations : Floquet integrations spent on this range
    """

    lower: float
    upper: float | None
    searched_to: float
    damping_ratio: float | None
    speed: float
    undamped_max_multiplier: float
    max_ratio: float
    evaluations: int

    @property
    def resolved(self) -> bool:
        """False for a threshold below :data:`RESOLVED_RATIO` (then only an upper bound)."""
        return self.damping_ratio is None or self.damping_ratio >= RESOLVED_RATIO

    def survives(self, damping_ratio: float) -> bool:
        """True if some speed of the range stays unstable with ``damping_ratio``."""
        return self.damping_ratio is None or self.damping_ratio > damping_ratio

    def as_dict(self) -> dict:
        return {
            "lower_rad_s": float(self.lower),
            "upper_rad_s": None if self.upper is None else float(self.upper),
            "searched_to_rad_s": float(self.searched_to),
            "suppression_damping_ratio": None if self.damping_ratio is None else float(self.damping_ratio),
            "suppression_speed_rad_s": float(self.speed),
            "undamped_max_multiplier_there": float(self.undamped_max_multiplier),
            "max_ratio_tried": float(self.max_ratio),
        }


def _range_bounds(item):
    """(lower, upper or None, top of the search, peak speed or nan) of a SpeedInterval-like
    object or a (lower, upper) pair."""
    if isinstance(item, tuple | list):
        lower, upper = (float(v) for v in item)
        return lower, upper, upper, np.nan
    top = item.upper if item.upper is not None else (item.scanned_to or item.midpoint)
    return float(item.lower), item.upper, float(top), float(getattr(item, "peak_speed", np.nan))


class _Search:
    """Vectorised bracketed root-finding of zeta*(w) (see the module docstring)."""

    def __init__(self, floquet, system, e, settings: SuppressionSettings, adaptive: bool = False):
        self.floquet, self.system, self.e, self.settings = floquet, system, e, settings
        self.adaptive = adaptive
        self.evaluations = 0
        lam = 0.5 * (system.lam + np.swapaxes(system.lam, 1, 2))
        # the slowest-decaying mode's frequency: a first guess of the ratio a growth needs
        self.w_low = float(np.sqrt(max(np.mean(np.linalg.eigvalsh(lam)[:, 0]), 1e-300)))

    def growth_excess(self, speeds, ratios) -> np.ndarray:
        """ln max|mu| - ln(1 + tolerance): positive where unstable."""
        speeds = np.asarray(speeds, dtype=float)
        if not speeds.size:
            return np.zeros(0)
        self.evaluations += speeds.size
        if self.adaptive:
            mult = self.floquet.multipliers(self.system, speeds, self.e, damping_ratio=ratios)
        else:
            mult = fixed_step_multipliers(
                self.floquet, self.system, speeds, self.e, self.settings.step_factor, damping_ratio=ratios
            )
        return np.log(np.max(np.abs(mult), axis=-1)) - np.log1p(self.settings.tolerance)

    def guess(self, speeds, lo, h_lo) -> np.ndarray:
        """A ratio above ``lo`` that should stabilise: the growth h_lo per revolution falls by
        about 2 pi zeta w_low / w."""
        return np.minimum(lo + 1.25 * h_lo * speeds / (2.0 * np.pi * self.w_low), self.settings.max_ratio)

    def roots(self, speeds, lo, h_lo, hi=None, h_hi=None):
        """zeta*(w) in (lo, hi] for each speed, unstable at ``lo`` (growth excess h_lo > 0),
        stable at ``hi`` if given; returns (lo, hi) with hi - lo <= rtol hi, or hi = inf where
        even max_ratio leaves the speed unstable."""
        s = self.settings
        lo, h_lo = np.array(lo, dtype=float), np.array(h_lo, dtype=float)
        hi = np.full(lo.shape, np.inf) if hi is None else np.array(hi, dtype=float)
        h_hi = np.full(lo.shape, np.nan) if h_hi is None else np.array(h_hi, dtype=float)
        side = np.zeros(lo.shape, dtype=int)  # last end replaced: -1 lo, +1 hi (Illinois)
        active = np.ones(lo.shape, dtype=bool)
        for _ in range(60):  # Illinois converges superlinearly: more means noise
            active &= np.isfinite(hi) & (hi - lo > s.rtol * hi) | ~np.isfinite(hi) & (lo < s.max_ratio)
            idx = np.nonzero(active)[0]
            if not idx.size:
                break
            open_ = ~np.isfinite(hi[idx])
            trial = np.empty(idx.size)
            o = idx[open_]
            trial[open_] = np.maximum(self.guess(speeds[o], lo[o], h_lo[o]), np.minimum(2.0 * lo[o], s.max_ratio))
            b = idx[~open_]
            falsi = (lo[b] * h_hi[b] - hi[b] * h_lo[b]) / (h_hi[b] - h_lo[b])
            width = hi[b] - lo[b]
            trial[~open_] = np.clip(falsi, lo[b] + 0.02 * width, hi[b] - 0.02 * width)
            h = self.growth_excess(speeds[idx], trial)
            unstable = h > 0.0
            up, down = idx[unstable], idx[~unstable]
            # Illinois: an end kept twice has its value halved, so that the bracket shrinks from both sides
            h_hi[up] = np.where(side[up] == -1, 0.5 * h_hi[up], h_hi[up])
            h_lo[down] = np.where(side[down] == 1, 0.5 * h_lo[down], h_lo[down])
            lo[up], h_lo[up], side[up] = trial[unstable], h[unstable], -1
            hi[down], h_hi[down], side[down] = trial[~unstable], h[~unstable], 1
        return lo, hi


class _Incumbents:
    """Per range, the grid point with the largest threshold so far: its bracket (lo, hi] (hi
    inf: not suppressed by max_ratio), speed and undamped growth excess."""

    def __init__(self, lower_bounds):
        n = len(lower_bounds)
        self.lo, self.hi = np.zeros(n), np.zeros(n)
        self.speed = np.array(lower_bounds, dtype=float)
        self.h0 = np.full(n, -np.inf)

    def offer(self, group, speeds, h0, lo, hi) -> None:
        for k, w, g, a, b in zip(group, speeds, h0, lo, hi, strict=True):
            if (np.isinf(b) and np.isfinite(self.hi[k])) or a >= self.lo[k]:
                self.lo[k], self.hi[k], self.speed[k], self.h0[k] = a, b, w, g

    def challenge(self, search: _Search, group, speeds, h0) -> None:
        """Try unstable points at their range's incumbent ratio (its bracket's top): the few
        still unstable there have a larger threshold, found by root-finding from there."""
        keep = (h0 > 0.0) & np.isfinite(self.hi[group])
        group, speeds, h0 = group[keep], speeds[keep], h0[keep]
        at = self.hi[group]
        h = search.growth_excess(speeds, at)
        beat = h > 0.0
        if np.any(beat):
            lo, hi = search.roots(speeds[beat], at[beat], h[beat])
            self.offer(group[beat], speeds[beat], h0[beat], lo, hi)


def _range_grids(bounds, settings: SuppressionSettings):
    """Each range's grid (cell centres, plus its scan peak): speeds, range index, log spacing."""
    speeds, group, spacing = [], [], []
    for k, (lower, _upper, top, peak) in enumerate(bounds):
        span = np.log(top / lower)
        cells = int(np.clip(np.ceil(span / settings.resolution), settings.min_points, settings.max_points))
        points = grid(lower, top, span / cells) if span > 0 else np.array([lower])
        if np.isfinite(peak) and lower < peak < top:
            points = np.append(points, peak)
        speeds.append(points)
        group.append(np.full(points.size, k))
        spacing.append(span / cells)
    return np.concatenate(speeds), np.concatenate(group), np.array(spacing)


@single_threaded_blas
def suppression_thresholds(
    system: PeriodicSystem,
    ranges,
    e: float = 1.0,
    settings: SuppressionSettings | None = None,
    floquet: Floquet | None = None,
) -> list[SuppressionThreshold]:
    """The damping ratio that suppresses each of ``ranges`` (SpeedIntervals of a
    :class:`~fem_core.stability.analysis.StabilityAnalysis`, whose scan peak joins the grid, or
    (lower, upper) pairs in rad/s), for the periodic system ``system`` (module docstring)."""
    settings = settings or SuppressionSettings()
    floquet = floquet or Floquet()
    bounds = [_range_bounds(r) for r in ranges]
    if not bounds:
        return []
    search = _Search(floquet, system, e, settings)
    speeds, group, spacing = _range_grids(bounds, settings)
    spent = np.bincount(group, minlength=len(bounds))
    h0 = search.growth_excess(speeds, 0.0)
    inc = _Incumbents([b[0] for b in bounds])
    # first, per range, the point whose growth per second promises the largest threshold
    promise = np.where(h0 > 0.0, h0 * speeds, -np.inf)
    first = np.array([np.nonzero(group == k)[0][np.argmax(promise[group == k])] for k in range(len(bounds))])
    first = first[h0[first] > 0.0]
    lo, hi = search.roots(speeds[first], np.zeros(first.size), h0[first])
    inc.offer(group[first], speeds[first], h0[first], lo, hi)
    rest = np.setdiff1d(np.arange(speeds.size), first)
    inc.challenge(search, group[rest], speeds[rest], h0[rest])
    # then the incumbent's speed, refined by halving the spacing around it
    step = spacing / 2.0
    for _ in range(settings.refine_rounds):
        live = np.nonzero(np.isfinite(inc.hi) & (inc.hi > 0.0))[0]
        w = np.concatenate([inc.speed[live] * np.exp(-step[live]), inc.speed[live] * np.exp(step[live])])
        g = np.concatenate([live, live])
        inside = np.array([bounds[k][0] < x < bounds[k][2] for k, x in zip(g, w, strict=True)], dtype=bool)
        w, g = w[inside], g[inside]
        step /= 2.0
        if not w.size:
            break
        new_h0 = search.growth_excess(w, 0.0)
        np.add.at(spent, g, 1)
        inc.challenge(search, g, w, new_h0)
    _confirm(floquet, system, e, settings, inc)
    out = []
    for k, (lower, upper, top, _peak) in enumerate(bounds):
        suppressed = np.isfinite(inc.hi[k])
        out.append(
            SuppressionThreshold(
                lower=lower,
                upper=upper,
                searched_to=top,
                damping_ratio=float(0.5 * (inc.lo[k] + inc.hi[k])) if suppressed else None,
                speed=float(inc.speed[k]),
                undamped_max_multiplier=float(np.exp(inc.h0[k]) * (1.0 + settings.tolerance))
                if np.isfinite(inc.h0[k])
                else 1.0,
                max_ratio=settings.max_ratio,
                evaluations=int(spent[k]),
            )
        )
    return out


def _confirm(floquet, system, e, settings: SuppressionSettings, inc: _Incumbents) -> None:
    """The incumbents' brackets checked by the adaptive integration, in place: each end,
    widened by 2 rtol, must keep its state (unstable below, stable above); where one does not,
    the threshold is found again with the adaptive integration. Thresholds below
    :data:`RESOLVED_RATIO` are left as the fixed steps found them (below the integration's
    resolution, they only say that any damping suppresses the range)."""
    search = _Search(floquet, system, e, settings, adaptive=True)
    live = np.nonzero(np.isfinite(inc.hi) & (inc.lo >= RESOLVED_RATIO))[0]
    if not live.size:
        return
    w = inc.speed[live]
    lo = inc.lo[live] * (1.0 - 2.0 * settings.rtol)
    hi = np.minimum(inc.hi[live] * (1.0 + 2.0 * settings.rtol), settings.max_ratio)
    h_lo, h_hi = search.growth_excess(w, lo), search.growth_excess(w, hi)
    inc.lo[live], inc.hi[live] = lo, hi
    wrong = np.nonzero((h_lo <= 0.0) | (h_hi > 0.0))[0]
    if not wrong.size:
        return
    # start again from no damping (and no upper bracket where the top end was wrong)
    k = live[wrong]
    start = np.where(h_lo[wrong] <= 0.0, 0.0, lo[wrong])
    h_start = np.where(start == 0.0, search.growth_excess(w[wrong], 0.0), h_lo[wrong])
    top_ok = h_hi[wrong] <= 0.0
    lo2, hi2 = search.roots(
        w[wrong], start, h_start, np.where(top_ok, hi[wrong], np.inf), np.where(top_ok, h_hi[wrong], np.nan)
    )
    inc.lo[k], inc.hi[k] = lo2, hi2


# ---------------------------------------------------------------------------- surviving parts
@single_threaded_blas
def damped_analysis(analysis, damping_ratio: float, scan: ScanSettings | None = None, progress=None):
    """The bands of a :class:`~fem_core.stability.analysis.StabilityAnalysis` judged again with
    the modal damping ratio ``damping_ratio``: every interval (unstable ranges and stable gaps
    alike, so that a gap that damping destabilised would show) re-judged at its midpoint,
    scanned at ``scan`` (default: the analysis's own resolution) and split where the damped
    state changes, each such edge bisected and labelled "damped". The critical speeds stay the
    undamped ones (harmonic balance has no damping). Verdicts use
    :data:`~fem_core.stability.results.STABILITY_TOLERANCE`, as the thresholds do: with damping
    every stable multiplier lies inside the unit circle by about 2 pi zeta w_1 / w2.
    Returns a StabilityAnalysis."""
    from .analysis import StabilityAnalysis, scan_intervals
    from .settings_record import ScanRecord

    zeta = check_damping_ratio(damping_ratio)
    previous = analysis.settings.scan
    scan = scan or ScanSettings(
        resolution=previous.resolution or ScanSettings().resolution,
        bisection_rtol=previous.bisection_rtol or ScanSettings().bisection_rtol,
    )
    e = analysis.settings.e
    # an unbounded band keeps its scanned top as the speed it is tested at
    tops = [iv.midpoint if iv.upper is not None else (iv.scanned_to or iv.midpoint) for iv in analysis.intervals]
    result = Floquet().stability(analysis.system, tops, e, damping_ratio=zeta)
    lead = leading_multiplier(result.multipliers)
    fresh = [
        replace(
            iv,
            midpoint=float(w),
            midpoint_multiplier=float(m),
            max_multiplier=float(m),
            peak_speed=float(w),
            peak_multiplier=complex(mu),
            tolerance=STABILITY_TOLERANCE,
            scanned_to=None,
        )
        for iv, w, m, mu in zip(analysis.intervals, tops, result.max_multiplier, lead, strict=True)
    ]
    intervals, scanned = scan_intervals(analysis.system, fresh, e, scan, progress=progress, damping_ratio=zeta)
    settings = analysis.settings.damped(
        zeta,
        ScanRecord(
            f"with modal damping ratio {zeta:g}: " + scan.describe() + f" ({scanned} speeds)",
            scan.resolution,
            scan.bisection_rtol,
            scanned,
        ),
        scan,
    )
    return StabilityAnalysis(analysis.modal, analysis.system, analysis.critical, intervals, settings)


@dataclass(frozen=True)
class SurvivingRange:
    """An undamped unstable range and the parts of it (bands of the damped analysis) that stay
    unstable with damping; none: the damping suppresses it."""

    range: object  # SpeedInterval
    parts: tuple

    @property
    def survives(self) -> bool:
        return bool(self.parts)


def surviving_ranges(undamped, damped) -> tuple[list[SurvivingRange], list]:
    """Each unstable range of the analysis ``undamped`` with its surviving parts in ``damped``
    (:func:`damped_analysis` of it), and the damped bands that lie in an undamped stable gap
    (damping destabilised them; expected to be none, since modal damping only takes energy)."""
    unstable = damped.unstable_ranges
    out = []
    for iv in undamped.unstable_ranges:
        top = np.inf if iv.upper is None else iv.upper
        parts = tuple(b for b in unstable if iv.lower <= b.lower and (b.upper or np.inf) <= top)
        out.append(SurvivingRange(iv, parts))
    inside = {id(b) for s in out for b in s.parts}
    return out, [b for b in unstable if id(b) not in inside]
