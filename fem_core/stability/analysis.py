"""The whole stability pipeline for a mechanism: sweep, modal reduction, harmonic balance for
both periods, and the Floquet classification of every interval between critical speeds.

The paper's rule (two bounds of the same period enclose an unstable range) fails with several
modes: a gap between two 4 pi bounds of different tongues can be stable, and overlapping tongues
give ranges with mixed bounds. So every interval between consecutive critical speeds is
classified by Floquet instead: at its midpoint, and then on a scan of the whole interval
(:mod:`fem_core.stability.scan`), which splits it where a combination resonance, invisible to
harmonic balance, makes it unstable. Each band is reported with both bounds, their types, its
order, width, predominant link and multipliers.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..assembly import ReducedSystem
from ..errors import FourbarInputError
from ..mechanism import LINK_NAMES
from ..modal import ModalModel
from ..settings import ModelSettings, ScanSettings, StabilitySettings
from .floquet import Floquet
from .harmonic_balance import HarmonicBalance
from .periodic import PeriodicSystem
from .results import STABILITY_TOLERANCE, CriticalSpeeds
from .scan import (
    IntervalScan,
    bisect_changes,
    fixed_step_multipliers,
    grid,
    leading_multiplier,
    multiplier_kind,
)
from .settings_record import AnalysisSettings, ScanRecord


@dataclass
class SpeedInterval:
    """A band of speeds between two bounds (upper None: unbounded above), stable or unstable
    throughout as far as the Floquet scan sees.

    Bounds are critical speeds of harmonic balance ("2pi", "4pi"), edges of the analysed window
    ("window"), or edges found by the Floquet scan inside an interval between critical speeds:
    "combination" where a complex pair of multipliers leaves the unit circle (no periodic
    solution there, so harmonic balance cannot see it), "2pi" / "4pi" where a real one does
    (a tongue whose periodic solution harmonic balance did not resolve).
    """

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
    max_multiplier: float = float("nan")  # largest max|mu| on the scan inside (nan: not scanned)
    peak_speed: float = float("nan")  # where it is (nan: not scanned, or stable throughout)
    peak_multiplier: complex = complex("nan")  # the leading multiplier there (stable: at the largest scanned)
    scanned_to: float | None = None  # unbounded intervals: the scan's top

    @property
    def unstable(self) -> bool:
        return self.midpoint_multiplier > 1.0 + self.tolerance

    @property
    def width(self) -> float | None:
        return None if self.upper is None else self.upper - self.lower

    @property
    def kind(self) -> str:
        """Of an unstable band: '2pi', '4pi' (a real leading multiplier beyond +1 / -1) or
        'combination' (a complex pair); '' for a stable one."""
        if not self.unstable:
            return ""
        mu = self.peak_multiplier if np.isfinite(self.peak_multiplier) else None
        return multiplier_kind(mu) if mu is not None else ""

    def fields(self, unit: str = "rad_s", scale: float = 1.0) -> dict:
        """The band's record in the one vocabulary every table, CSV and JSON of a band uses:
        speeds as ``<name>_<unit>`` times ``scale`` (rad/s by default; the CLI passes its
        --units), the bounds' kinds as ``lower_period`` / ``upper_period``."""

        def speed(value):
            return None if value is None else float(value) * scale

        return {
            "order": int(self.order),
            f"lower_{unit}": speed(self.lower),
            f"upper_{unit}": speed(self.upper),
            "lower_period": self.lower_period,
            "upper_period": self.upper_period,
            "type": self.kind,
            f"width_{unit}": speed(self.width),
            "predominant_link": self.predominant_link,
            f"midpoint_{unit}": speed(self.midpoint),
            "midpoint_multiplier": float(self.midpoint_multiplier),
            "max_multiplier_scanned": float(self.max_multiplier),
            f"peak_speed_{unit}": speed(self.peak_speed),
            f"scanned_to_{unit}": speed(self.scanned_to),
        }

    def as_dict(self) -> dict:
        return self.fields()


@dataclass
class StabilityAnalysis:
    """Result of :func:`stability_analysis`: the critical speeds and the bands between them,
    each stable or unstable throughout on the scan described by ``settings.scan``."""

    modal: ModalModel
    system: PeriodicSystem
    critical: CriticalSpeeds
    intervals: list[SpeedInterval]
    settings: AnalysisSettings

    @property
    def unstable_ranges(self) -> list[SpeedInterval]:
        return [iv for iv in self.intervals if iv.unstable]

    @property
    def stable_gaps(self) -> list[SpeedInterval]:
        return [iv for iv in self.intervals if not iv.unstable]

    @property
    def combination_ranges(self) -> list[SpeedInterval]:
        """Unstable bands with an edge that is not a critical speed of harmonic balance: found
        by the Floquet scan only."""
        return [iv for iv in self.unstable_ranges if _FOUND_BY_SCAN & {iv.lower_period, iv.upper_period}]

    def describe_check(self) -> str:
        """What was checked, in words, for the summary line."""
        return self.settings.scan.description


_FOUND_BY_SCAN = {"combination", "2pi (scan)", "4pi (scan)"}


def _window_bounds(critical: CriticalSpeeds, window):
    """Critical speeds inside ``window`` with the window's edges as bounds of their own (an
    infinite upper edge: the interval above the highest critical speed stays unbounded)."""
    speeds, labels, orders, weights = critical.merged()
    if window is None:
        return speeds, labels, orders, weights, False
    lo, hi = float(window[0]), float(window[1])
    closed = np.isfinite(hi)
    inside = (speeds > lo) & (speeds < hi)
    n = weights.shape[1] if weights.ndim == 2 else 1

    def nearest(w):
        if speeds.size == 0:
            return 0, np.zeros(n)
        k = int(np.argmin(np.abs(np.log(speeds / w))))
        return int(orders[k]), weights[k]

    (o_lo, w_lo), (o_hi, w_hi) = nearest(lo), nearest(hi if closed else lo)
    top = ([hi], ["window"], [o_hi], [w_hi]) if closed else ([], [], [], [])
    speeds = np.array([lo, *speeds[inside], *top[0]])
    labels = np.array(["window", *labels[inside], *top[1]])
    orders = np.array([o_lo, *orders[inside], *top[2]], dtype=int)
    weights = np.vstack([w_lo[None, :], weights[inside].reshape(-1, n), *[w[None, :] for w in top[3]]])
    return speeds, labels, orders, weights, closed


def classify_intervals(
    system: PeriodicSystem,
    critical: CriticalSpeeds,
    link_share: np.ndarray,
    e: float = 1.0,
    floquet: Floquet | None = None,
    top_factor: float = 2.0,
    window=None,
):
    """Floquet-classify each interval between consecutive critical speeds by its midpoint.

    Without ``window`` the interval above the highest critical speed is unbounded; it is tested
    at ``top_factor`` times that speed. With ``window`` = (lo, hi) only the intervals inside it
    are formed, the window's edges being bounds of their own. ``link_share`` (n_modes, 3)
    converts the modal weights of the bounding periodic solutions into kinetic-energy shares per
    link. :func:`scan_intervals` then checks the whole of each interval.
    """
    floquet = floquet or Floquet()
    speeds, labels, orders, weights, closed = _window_bounds(critical, window)
    if speeds.size < (2 if closed else 1):
        return []
    if closed:
        speeds_lo, upper = speeds[:-1], speeds[1:]
    else:
        speeds_lo, upper = speeds, np.concatenate([speeds[1:], [np.inf]])
    finite = np.isfinite(upper)
    mids = np.where(finite, 0.5 * (speeds_lo + np.where(finite, upper, 0.0)), top_factor * speeds_lo)
    # The integrator is symplectic, so its error only shifts the boundaries: by about
    # rtol / (1 + w_n / w) relative (the monodromy's sensitivity to w grows with the number of
    # oscillations per revolution). Resolve each interval to 1 % of its own half-width; the
    # floor leaves only tongues narrower than ~1e-10 (growth < 1e-8 per revolution) unresolved.
    half_width = np.where(finite, 0.5 * (np.where(finite, upper, 0.0) - speeds_lo) / mids, 0.5)
    w_modal = np.sqrt(np.max(np.mean(np.diagonal(system.lam, axis1=1, axis2=2), axis=0)))
    rtol = np.clip(0.01 * half_width * (1.0 + w_modal / mids), 1e-12, 1e-6)
    result = floquet.stability(system, mids, e, rtol=rtol)
    mult = result.max_multiplier
    lead = leading_multiplier(result.multipliers)
    out = []
    for i in range(speeds_lo.size):
        w_lo = weights[i]
        w_hi = weights[i + 1] if i + 1 < speeds.size else weights[i]
        share = 0.5 * (w_lo + w_hi) @ link_share
        out.append(
            SpeedInterval(
                lower=float(speeds_lo[i]),
                upper=float(upper[i]) if np.isfinite(upper[i]) else None,
                lower_period=str(labels[i]),
                upper_period=str(labels[i + 1]) if i + 1 < speeds.size else None,
                order=int(orders[i]),
                predominant_link=LINK_NAMES[int(np.argmax(share))] if np.any(share > 0) else "",
                link_share=share,
                midpoint=float(mids[i]),
                midpoint_multiplier=float(mult[i]),
                tolerance=result.tolerance,
                max_multiplier=float(mult[i]),
                peak_speed=_peak_speed(mids[i], mult[i], result.tolerance),
                peak_multiplier=complex(lead[i]),
            )
        )
    return out


def scan_intervals(
    system: PeriodicSystem,
    intervals: list[SpeedInterval],
    e: float = 1.0,
    settings: ScanSettings | None = None,
    floquet: Floquet | None = None,
    top_factor: float = 2.0,
    progress=None,
    damping_ratio: float = 0.0,
) -> tuple[list[SpeedInterval], int]:
    """Scan every interval by Floquet (:mod:`fem_core.stability.scan`) and split it where its
    state changes. An unbounded interval is scanned up to its test speed, ``top_factor`` times
    its lower bound. Returns the bands (sorted) and the number of speeds scanned.
    ``progress(total)`` is called once with the number of speeds to scan and returns a callable
    that is called with the number done after each batch (e.g. a tqdm bar's ``update``).
    With a modal damping ratio ``damping_ratio`` (the intervals' midpoint results must be the
    damped ones too) every speed is judged with that damping, and the edges the scan finds are
    labelled "damped" (:func:`fem_core.stability.damping.damped_analysis`).
    """
    settings = settings or ScanSettings()
    floquet = floquet or Floquet()
    if not intervals:
        return [], 0
    grids = []
    for iv in intervals:
        top = iv.upper if iv.upper is not None else iv.midpoint
        points = grid(iv.lower, top, settings.resolution)
        grids.append(points[points != iv.midpoint])
    all_speeds = np.concatenate(grids)
    tick = progress(all_speeds.size) if progress is not None else None
    mult = fixed_step_multipliers(floquet, system, all_speeds, e, settings.step_factor, tick, damping_ratio)
    tol = intervals[0].tolerance
    scans, start = [], 0
    for iv, points in zip(intervals, grids, strict=True):
        m = mult[start : start + points.size]
        start += points.size
        # the midpoint's own (adaptive) result belongs to the scan: the state there is known
        speeds = np.append(points, iv.midpoint)
        order = np.argsort(speeds)
        maxm = np.append(np.max(np.abs(m), axis=-1), iv.midpoint_multiplier)[order]
        lead = np.append(leading_multiplier(m), iv.peak_multiplier)[order]
        scans.append(IntervalScan(speeds[order], maxm, lead, tol))
    # every change of state between neighbouring points, bisected all at once
    brackets = []
    for k, sc in enumerate(scans):
        unstable = sc.unstable
        for j in np.nonzero(unstable[1:] != unstable[:-1])[0]:
            brackets.append((k, j, sc.speeds[j], sc.speeds[j + 1], bool(unstable[j])))
    if brackets:
        _, _, left, right, left_unstable = zip(*brackets, strict=True)
        edges, mu = bisect_changes(
            floquet, system, left, right, left_unstable, e, tol, settings.bisection_rtol, damping_ratio
        )
    out = []
    for k, (iv, sc) in enumerate(zip(intervals, scans, strict=True)):
        cuts = [(j, float(edges[b]), mu[b]) for b, (kk, j, *_rest) in enumerate(brackets) if kk == k]
        out += _split(iv, sc, cuts, DAMPED_EDGE if np.any(np.asarray(damping_ratio) > 0.0) else None)
    return out, int(all_speeds.size)


#: The label of an edge the scan finds with damping: where the damped motion changes state.
DAMPED_EDGE = "damped"


def _peak_speed(speed: float, max_multiplier: float, tolerance: float) -> float:
    """``speed``, where the largest max|mu| of an interval is, or NaN where that is on the unit
    circle within ``tolerance``: then every point is, and which of values equal to 1 to
    round-off is largest says nothing (its place moves with the last bit of the step arrays)."""
    return float(speed) if max_multiplier > 1.0 + tolerance else float("nan")


def _split(iv: SpeedInterval, sc: IntervalScan, cuts, edge_label: str | None = None) -> list[SpeedInterval]:
    """``iv`` cut at the bisected edges ``cuts`` [(grid index left of it, edge, leading mu)],
    each edge labelled ``edge_label`` or, without one, by its leading multiplier."""
    top = iv.upper if iv.upper is not None else iv.midpoint
    scanned_to = None if iv.upper is not None else float(top)
    if not cuts:
        k = int(np.argmax(sc.max_multiplier))
        return [
            replace(
                iv,
                max_multiplier=float(sc.max_multiplier[k]),
                peak_speed=_peak_speed(sc.speeds[k], sc.max_multiplier[k], sc.tolerance),
                peak_multiplier=complex(sc.leading[k]),
                scanned_to=scanned_to,
            )
        ]
    bounds = [iv.lower] + [c[1] for c in cuts] + [iv.upper]
    kinds = [iv.lower_period] + [edge_label or _edge_kind(c[2]) for c in cuts] + [iv.upper_period]
    index_bounds = [0] + [c[0] + 1 for c in cuts] + [sc.speeds.size]
    out = []
    for p in range(len(cuts) + 1):
        i0, i1 = index_bounds[p], index_bounds[p + 1]
        seg = slice(i0, i1)
        k = i0 + int(np.argmax(sc.max_multiplier[seg]))
        lower, upper = bounds[p], bounds[p + 1]
        centre = 0.5 * (lower + (upper if upper is not None else top))
        c = i0 + int(np.argmin(np.abs(sc.speeds[seg] - centre)))
        out.append(
            replace(
                iv,
                lower=float(lower),
                upper=None if upper is None else float(upper),
                lower_period=kinds[p],
                upper_period=kinds[p + 1],
                midpoint=float(sc.speeds[c]),
                midpoint_multiplier=float(sc.max_multiplier[c]),
                max_multiplier=float(sc.max_multiplier[k]),
                peak_speed=_peak_speed(sc.speeds[k], sc.max_multiplier[k], sc.tolerance),
                peak_multiplier=complex(sc.leading[k]),
                scanned_to=scanned_to if upper is None else None,
            )
        )
    return out


def _edge_kind(mu: complex) -> str:
    kind = multiplier_kind(complex(mu))
    return kind if kind == "combination" else f"{kind} (scan)"


def _below_note(critical: CriticalSpeeds, speed_range, n_harmonics: int) -> str:
    """Where the window reaches below the lowest critical speed harmonic balance resolved, say
    that only the scan judges there (tongues of order above about N2 are not resolved)."""
    speeds = critical.merged()[0]
    if speed_range is None or not speeds.size or speed_range[0] >= speeds[0]:
        return ""
    return (
        f"; below {speeds[0]:.4g} rad/s harmonic balance with N2 = {n_harmonics} resolves no critical speed "
        f"(orders above about {n_harmonics}), so there only the scan judges"
    )


def _resolved_window(periodic, critical, speed_range, n_modes, e):
    """The analysis window, checked against the lowest speed Floquet resolves: a window that
    starts below it is refused; without a window, critical speeds below it are left out (the
    analysis then starts there, its lower bound labelled "window")."""
    floor = Floquet().min_speed(periodic, e)
    if speed_range is not None:
        if speed_range[0] < floor:
            raise FourbarInputError(
                f"speed-range starts at {speed_range[0]:.6g} rad/s, below the lowest speed Floquet resolves for "
                f"this system with {n_modes} modes ({floor:.3g} rad/s): no verdict is possible there"
            )
        return speed_range, floor
    speeds = critical.merged()[0]
    if speeds.size and speeds[0] < floor:
        return (floor, np.inf), floor
    return None, floor


def stability_analysis(
    system: ReducedSystem,
    settings: StabilitySettings,
    modal: ModalModel | None = None,
    speed_range=None,
    progress=None,
) -> StabilityAnalysis:
    """Critical running speeds and the stable and unstable bands between them (paper sections 4-5),
    with ``settings`` (:class:`fem_core.settings.StabilitySettings`; :data:`fem_core.settings.PAPER`
    reproduces the paper). The Floquet classification uses the same truncated coefficients as the
    harmonic balance, so the two methods analyse the same equations.

    Each interval between critical speeds is classified at its midpoint and then scanned
    (``settings.scan``: 0.05 % of speed by default) and split where its state changes, which
    finds combination resonances; with ``scan`` None only the critical speeds are trustworthy (an
    interval judged by its midpoint alone can hide a combination resonance). ``speed_range`` (lo,
    hi), rad/s, restricts the classification and the scan to that window (default: from the
    lowest critical speed to twice the highest). ``modal``: a modal model already built (its own
    settings then replace ``settings.model``, and the result records them). ``progress``: see
    :func:`scan_intervals`.
    """
    if speed_range is not None:
        lo, hi = (float(v) for v in speed_range)
        if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo < hi):
            raise FourbarInputError(f"speed_range = {speed_range!r}: needs 0 < lo < hi (rad/s)")
    modal = modal or settings.model.build(system)
    settings = settings.with_model(ModelSettings.of(modal))
    n_harmonics, e, scan = settings.harmonics, settings.e, settings.scan
    periodic = PeriodicSystem(modal.lam, modal.c, modal.p, settings.coef_harmonics)
    critical = HarmonicBalance(n_harmonics, settings.coef_harmonics).critical_speeds(periodic, e)
    given = speed_range
    speed_range, floor = _resolved_window(periodic, critical, speed_range, settings.modes, e)
    clipped = given is None and speed_range is not None
    intervals = classify_intervals(periodic, critical, modal.link_energy_share, e, window=speed_range)
    if scan is not None:
        intervals, scanned = scan_intervals(periodic, intervals, e, scan, progress=progress)
        below = f"; below {floor:.4g} rad/s, the lowest speed Floquet resolves, nothing is judged" if clipped else ""
        record = ScanRecord(
            scan.describe() + f" ({scanned} speeds)" + _below_note(critical, speed_range, n_harmonics) + below,
            scan.resolution,
            scan.bisection_rtol,
            scanned,
        )
    else:
        record = ScanRecord("each interval judged by its midpoint only (no scan: combination resonances can hide)")
    recorded = AnalysisSettings(
        stability=settings,
        element=system.element_name,
        mesh=tuple(system.mechanism.mesh),
        speed_range_rad_s=None if speed_range is None else (float(speed_range[0]), float(speed_range[1])),
        lowest_resolved_speed_rad_s=floor,
        scan=record,
    )
    return StabilityAnalysis(modal=modal, system=periodic, critical=critical, intervals=intervals, settings=recorded)
