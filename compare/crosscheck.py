"""fem_core against Exudyn: frequencies over the crank cycle, growth rates at crank speeds chosen
from fem_core's own stability analysis, and the full model's validity map.

The linear reference for growth rates is fem_core's modal Floquet method with more modes and
coefficient harmonics than the paper's 2 and 16 (:data:`REFERENCE_MODES`,
:data:`REFERENCE_COEF_HARMONICS`): Exudyn integrates every mode of the mechanism, so it has to
be compared with a converged linear result. The paper's setting is reported next to it, which
shows what the modal truncation costs (case 1 at 241.6 rad/s: 2.12 per revolution with 2 modes and
16 harmonics, 4.19 with the reference, 4.20 by the nodal route without modal reduction).
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass

import numpy as np

from exudyn_models.beams import DEFAULT_BEAM, beam_family
from exudyn_models.growth import STABLE_GROWTH, RunSettings
from exudyn_models.records import SpeedRecord
from exudyn_models.tasks import SpeedTask, run_task
from fem_core.assembly import ReducedSystem
from fem_core.eigen import eigen_sweep, natural_frequencies
from fem_core.mechanism import Mechanism
from fem_core.settings import REFERENCE
from fem_core.stability import Floquet, PeriodicSystem
from fem_core.stability.analysis import StabilityAnalysis
from fem_core.stability.moduli import growth_stability
from fem_core.stability.results import GENERAL_STABILITY_TOLERANCE
from fem_core.stability.scan import multiplier_kind

from .sweep import Executor, run_sweep

#: fem_core's converged reference (:data:`fem_core.settings.REFERENCE`): 10 modes, N1 = 64.
REFERENCE_MODES = REFERENCE.modes
REFERENCE_COEF_HARMONICS = REFERENCE.coef_harmonics
#: Mesh of the mesh-converged fem_core frequencies (8 paper elements per link: converged to 1e-6).
REFERENCE_MESH = (8, 8, 8)

#: Growth-rate agreement goal where the reference multiplier exceeds 1.1 (the issue's goal).
GROWTH_TOLERANCE = 0.15
#: Frequency agreement goal of Exudyn with 8 elements per link (the issue's goal).
FREQUENCY_TOLERANCE = 1e-3
#: Verdicts are compared only where the reference growth per revolution is farther than this
#: from the stability threshold STABLE_GROWTH: three times the resolution to which an Exudyn run
#: measures growth (RunSettings.resolution, its standard error). Closer to the threshold the two
#: verdicts say more about the integrator than about the physics: case 3 at 64.0 rad/s sits in a
#: combination tongue 0.027 rad/s wide involving mode 5 (200 Hz) where the reference grows by
#: 0.0148 per revolution; generalized-alpha's numerical damping of that mode is of the same size
#: (Exudyn: -0.0019 at the default step, 0.0095 with 4 x the steps, 0.030 with spectral radius
#: 0.99).
VERDICT_MARGIN = 3.0 * RunSettings().resolution


def reference_verdict(growth_per_revolution: float) -> str:
    """fem_core's verdict from its growth per revolution (ln max|mu|)."""
    return "unstable" if growth_per_revolution > STABLE_GROWTH else "stable"


def compare_verdicts(exudyn_verdict: str, reference_growth_per_revolution: float) -> str:
    """'agree', 'disagree', or 'marginal' where the verdicts differ but the reference growth is
    within :data:`VERDICT_MARGIN` of the threshold (not resolvable by the Exudyn run)."""
    if exudyn_verdict == reference_verdict(reference_growth_per_revolution):
        return "agree"
    near = abs(reference_growth_per_revolution - STABLE_GROWTH) < VERDICT_MARGIN
    return "marginal" if near and exudyn_verdict in ("stable", "unstable") else "disagree"


@functools.lru_cache(maxsize=8)
def reference_system(mech: Mechanism, modes: int = REFERENCE_MODES):
    """fem_core's converged linear reference (modes, coefficient harmonics) as a PeriodicSystem;
    ``modes``: the same reference with another truncation (its modal check)."""
    return PeriodicSystem.from_modal(
        REFERENCE.model.with_modes(modes).build(ReducedSystem(mech)), REFERENCE.coef_harmonics
    )


def reference_growth(mech: Mechanism, speeds, damping: float = 0.0):
    """Floquet growth of the converged reference at ``speeds`` (rad/s): a StabilityResult whose
    moduli (growth rates, verdicts) are converged in the step count, the phases coarser
    (:mod:`fem_core.stability.moduli`: 10 to 16 times cheaper than converging the monodromy
    matrix, the same growth to 3e-10). Speeds below :func:`reference_min_speed` are refused
    (FourbarInputError)."""
    return growth_stability(Floquet(), reference_system(mech), np.asarray(speeds, dtype=float), damping=damping)


def reference_min_speed(mech: Mechanism) -> float:
    """The lowest speed (rad/s) at which the reference's Floquet integration resolves the
    monodromy within its step budget (10 modes: 34 to 57 rad/s for the paper's cases)."""
    return Floquet().min_speed(reference_system(mech))


def reference_growth_where_resolved(mech: Mechanism, speeds, damping: float = 0.0) -> np.ndarray:
    """Growth per revolution of the reference at ``speeds``, NaN below its lowest resolved speed
    (no verdict there rather than one the integration cannot support)."""
    speeds = np.asarray(speeds, dtype=float)
    out = np.full(speeds.shape, np.nan)
    ok = speeds >= reference_min_speed(mech)
    if np.any(ok):
        out[ok] = reference_growth(mech, speeds[ok], damping).growth_per_revolution
    return out


# ---------------------------------------------------------------------------- frequencies
def frequency_crosscheck(
    mech: Mechanism, angles_deg=(0.0, 90.0, 180.0, 270.0), n_modes: int = 5, elements=(8, 16)
) -> dict:
    """Constrained natural frequencies (Hz) at crank angles: fem_core on the converged mesh and
    Exudyn with each element count per link, with relative differences."""
    from exudyn_models.frequencies import exudyn_frequencies

    angles = np.radians(np.asarray(angles_deg, dtype=float))
    omega, _ = natural_frequencies(ReducedSystem(mech.with_mesh(REFERENCE_MESH)), angles, n_modes)
    fem = omega / (2.0 * np.pi)
    out = {"case": mech.name, "phi2_deg": list(map(float, angles_deg)), "fem_core_hz": fem.tolist(), "exudyn": {}}
    for n in elements:
        exu = exudyn_frequencies(mech, angles, n_modes, n)
        out["exudyn"][str(n)] = {"hz": exu.tolist(), "relative_difference": (exu / fem - 1.0).tolist()}
    return out


def frequency_curves(mech: Mechanism, n_modes: int = 4, n_fft: int = 128, marker_angles: int = 12) -> dict:
    """fem_core's frequencies over the whole cycle (a line) and Exudyn's at ``marker_angles``
    crank angles (markers), for a plot."""
    from exudyn_models.frequencies import exudyn_frequencies

    sweep = eigen_sweep(ReducedSystem(mech.with_mesh(REFERENCE_MESH)), n_fft, n_modes)
    marks = np.linspace(0.0, 2.0 * np.pi, marker_angles, endpoint=False)
    return {
        "phi2_deg": np.degrees(sweep.phi2).tolist(),
        "fem_core_hz": sweep.frequencies_hz.tolist(),
        "exudyn_phi2_deg": np.degrees(marks).tolist(),
        "exudyn_hz": exudyn_frequencies(mech, marks, n_modes, 8).tolist(),
    }


# ---------------------------------------------------------------------------- growth rates
@dataclass
class SelectedSpeed:
    speed: float  # rad/s
    kind: str  # "unstable range" or "stable gap" (of the paper-method analysis)
    lower: float
    upper: float | None
    order: int
    paper_method_multiplier: float

    @property
    def ranking_width(self) -> float:
        """The width its band is ranked by (:func:`ranking_width`)."""
        return ranking_width(self.lower, self.upper)


def ranking_width(lower: float, upper: float | None) -> float:
    """The width the cross-check ranks a band by, widest first: an unbounded one counts as a
    tenth of its lower bound (it is sampled 10 % above it)."""
    return upper - lower if upper is not None else 0.1 * lower


def select_speeds(
    analysis: StabilityAnalysis,
    n_unstable: int = 5,
    n_stable: int = 3,
    lowest: float | None = None,
    reference=None,
) -> list[SelectedSpeed]:
    """Crank speeds for the Exudyn cross-check, from fem_core's own stability analysis: the
    midpoints of the widest unstable ranges whose midpoint multiplier exceeds 1.1 (growth large
    enough to resolve) and of the widest stable gaps, all above ``lowest`` (default: a sixth of
    the mean first natural frequency; lower speeds need many steps per revolution in Exudyn).
    An unbounded range is sampled 10 % above its lower bound.

    ``reference``: growth per revolution of the converged reference at given speeds (e.g.
    ``lambda w: reference_growth(mech, w).growth_per_revolution``). With it, the stable gaps
    whose midpoint the reference also finds stable come first, so that a stable sample tests a
    stable verdict (a gap of the 2-mode setting can hold a weak tongue of a higher mode, growth
    0.08 per revolution in case 1 at 107.2 rad/s, which an Exudyn run of the cross-check's
    length does not resolve); the others follow in order of width. The reference is asked only
    until ``n_stable`` gaps are verified (:func:`_verified_first`).
    """
    if lowest is None:
        lowest = float(np.mean(np.sqrt(analysis.modal.lam[:, 0, 0]))) / 6.0
    chosen = []
    unstable = [iv for iv in analysis.unstable_ranges if iv.midpoint_multiplier >= 1.1 and iv.lower >= lowest]
    unstable.sort(key=lambda iv: -ranking_width(iv.lower, iv.upper))
    stable = [iv for iv in analysis.stable_gaps if iv.upper is not None and iv.lower >= lowest]
    stable.sort(key=lambda iv: -iv.width)
    if reference is not None and stable:
        stable = _verified_first(stable, reference, n_stable)
    for kind, pool, count in (("unstable range", unstable, n_unstable), ("stable gap", stable, n_stable)):
        for iv in pool[:count]:
            speed = iv.midpoint if iv.upper is not None else 1.1 * iv.lower
            chosen.append(SelectedSpeed(float(speed), kind, iv.lower, iv.upper, iv.order, iv.midpoint_multiplier))
    return sorted(chosen, key=lambda s: s.speed)


def _verified_first(stable: list, reference, count: int) -> list:
    """The gaps (widest first) with the first ``count`` that the reference verifies stable moved
    to the front, keeping their order: the reference is asked one gap at a time, widest first,
    and no further once ``count`` are verified (each question is a 10-mode adaptive Floquet
    integration, about a second), which gives the order that asking about every gap gave."""
    verified = []
    for iv in stable:
        if len(verified) == count:
            break
        growth = float(np.asarray(reference([iv.midpoint]), dtype=float)[0])
        # NaN: below the reference's lowest resolved speed, so not verified stable
        if np.isfinite(growth) and reference_verdict(growth) == "stable":
            verified.append(iv)
    return verified + [iv for iv in stable if not any(iv is v for v in verified)]


@dataclass
class GrowthComparison:
    speed: float
    kind: str
    reference_growth: float  # per revolution, fem_core converged reference
    paper_method_growth: float  # per revolution, fem_core with the paper's 2 modes, N1 = 16
    exudyn_growth: float
    exudyn_uncertainty: float
    exudyn_spread: float
    exudyn_verdict: str
    exudyn_converged: bool
    reference_verdict: str
    verdicts_agree: bool
    verdict_check: str  # compare_verdicts(): agree, marginal or disagree
    relative_difference: float | None  # where the reference multiplier exceeds 1.1
    within_goal: bool | None
    peak_deflection: float
    status: str
    wall_time: float

    def as_dict(self) -> dict:
        return asdict(self)


def growth_crosscheck(
    mech: Mechanism,
    analysis: StabilityAnalysis,
    speeds: list[SelectedSpeed],
    executor: Executor | None = None,
    results=None,
    settings: RunSettings | None = None,
    progress: str | None = None,
) -> list[GrowthComparison]:
    """Exudyn's linear-stability growth rates at ``speeds`` against fem_core's Floquet
    (converged reference and the paper's setting)."""
    settings = settings or RunSettings()
    values = [s.speed for s in speeds]
    tasks = [SpeedTask(mech, w, settings) for w in values]
    records = run_sweep(run_task, tasks, results=results, executor=executor, progress=progress)
    ref = reference_growth(mech, values, settings.damping)
    paper = Floquet().stability(analysis.system, values, damping=0.0).growth_per_revolution
    return [
        compare_growth(sel, SpeedRecord.from_json(rec), float(g_ref), float(g_paper))
        for sel, rec, g_ref, g_paper in zip(speeds, records, ref.growth_per_revolution, paper, strict=True)
    ]


def compare_growth(sel: SelectedSpeed, record: SpeedRecord, reference: float, paper_method: float) -> GrowthComparison:
    """One speed of the growth cross-check: an Exudyn sweep record (:func:`exudyn_models.run_task`)
    against fem_core's reference and paper-setting growth per revolution at that speed."""
    g = _float(record.growth_per_revolution)
    verdict = record.verdict or "failed"
    resolved = reference > math.log(1.1)
    rel = (g / reference - 1.0) if resolved and math.isfinite(g) else None
    return GrowthComparison(
        speed=sel.speed,
        kind=sel.kind,
        reference_growth=reference,
        paper_method_growth=paper_method,
        exudyn_growth=g,
        exudyn_uncertainty=_float(record.growth_uncertainty),
        exudyn_spread=_float(record.spread),
        exudyn_verdict=verdict,
        exudyn_converged=bool(record.converged),
        reference_verdict=reference_verdict(reference),
        verdicts_agree=verdict == reference_verdict(reference),
        verdict_check=compare_verdicts(verdict, reference),
        relative_difference=rel,
        within_goal=None if rel is None else abs(rel) <= GROWTH_TOLERANCE,
        peak_deflection=_float(record.peak_deflection_m),
        status=str(record.status),
        wall_time=_float(record.wall_time_s),
    )


def _float(value) -> float:
    return float("nan") if value is None else float(value)


# ------------------------------------------------------------------------------ forced response
#: Samples per revolution of the full model's deflection in the forced-response cross-check. Near
#: a forced resonance the response carries high harmonics (case 1 at 12.5-20 rad/s: orders 7 to 17
#: of the crank speed): 64 samples lose up to 12 % of such a peak (measured, 20 rad/s), the
#: validity map's 16 a third; 512 lose at most 1 - cos(pi 17 / 512) = 0.5 %.
FORCED_SAMPLES = 512

#: What a forced-response run changes in the full model's settings: the samples above, and the
#: nominal copy alone (the check reads its deflection, not the growth of disturbances). The
#: command's sweep and :func:`forced_settings` both take these, so that their task keys agree.
FORCED_RUN = {"samples": FORCED_SAMPLES, "disturbance": False}


def forced_settings(damping: float = 0.0, elements_per_link: int = 8, **changes) -> RunSettings:
    """The full model's settings for the forced-response cross-check: the validity map's
    (:meth:`RunSettings.full_model`) with the changes of :data:`FORCED_RUN`."""
    changes = {**FORCED_RUN, **changes}
    return RunSettings.full_model(damping=damping, elements_per_link=elements_per_link, **changes)


def exudyn_nodes(mech: Mechanism, elements_per_link: int = 8, beam: str = DEFAULT_BEAM) -> dict:
    """Link coordinates (m) of the full model's nodes on each flexible link, where it measures the
    deflection: fem_core's peaks taken there measure the same thing (the quadratic geometrically
    exact beam has a node inside each element too)."""
    per_element = beam_family(beam).nodes_per_element - 1  # neighbouring elements share an end node
    return {
        name: np.linspace(0.0, link.length, per_element * elements_per_link + 1)
        for name, link in zip(("crank", "coupler", "rocker"), mech.links, strict=True)
        if not link.rigid
    }


@dataclass(frozen=True)
class ForcedComparison:
    """One link at one speed: fem_core's peak deflection from the chord (over its own fine
    sampling, and at the full model's nodes) and the full Exudyn model's over its measured
    revolutions, m."""

    speed: float
    link: str
    length: float
    fem_core: float
    fem_core_at_nodes: float
    exudyn: float
    status: str
    bounded: bool | None

    @property
    def difference(self) -> float:
        """Exudyn over fem_core at the same points, minus 1 (NaN where the run failed)."""
        return self.exudyn / self.fem_core_at_nodes - 1.0 if self.status == "ok" else float("nan")

    @property
    def deflection_ratio(self) -> float:
        """Exudyn's peak over the link's length."""
        return self.exudyn / self.length

    def as_dict(self) -> dict:
        out = asdict(self)
        out.update(difference=self.difference, deflection_ratio=self.deflection_ratio)
        return out


def forced_comparison(response, at_nodes, records) -> list[ForcedComparison]:
    """Rows of the forced-response cross-check: fem_core's :class:`~fem_core.response.ForcedResponse`
    (``response``, and ``at_nodes`` measured at :func:`exudyn_nodes`) against the full model's
    records (:class:`~exudyn_models.records.SpeedRecord`, one per speed, in the same order)."""
    rows = []
    for i, (w, rec) in enumerate(zip(response.speeds, records, strict=True)):
        for name, peaks in response.links.items():
            exudyn = (rec.peak_deflection_by_link_m or {}).get(name)
            rows.append(
                ForcedComparison(
                    speed=float(w),
                    link=name,
                    length=peaks.length,
                    fem_core=float(peaks.deflection[i]),
                    fem_core_at_nodes=float(at_nodes.links[name].deflection[i]),
                    exudyn=_float(exudyn),
                    status=str(rec.status),
                    bounded=rec.bounded,
                )
            )
    return rows


# ---------------------------------------------------------------------------- multipliers
#: Leading multipliers shown and compared per speed.
LEADING_MULTIPLIERS = 4
#: Agreement goal of the leading multiplier's modulus where fem_core's max|mu| exceeds 1.1.
MODULUS_TOLERANCE = 0.02


def reference_multipliers(mech: Mechanism, speeds, damping: float = 0.0) -> np.ndarray:
    """The converged reference's Floquet multipliers at ``speeds`` (S, 2 x REFERENCE_MODES),
    each row largest modulus first; NaN rows below the reference's lowest resolved speed."""
    speeds = np.asarray(speeds, dtype=float)
    out = np.full((speeds.size, 2 * REFERENCE_MODES), np.nan, dtype=complex)
    ok = speeds >= reference_min_speed(mech)
    if np.any(ok):
        # the phases are shown too, so the whole monodromy matrix is converged here
        stability = Floquet().stability(reference_system(mech), speeds[ok], damping=damping)
        out[ok] = largest_first(stability.multipliers)
    return out


def largest_first(multipliers: np.ndarray) -> np.ndarray:
    """Each row of multipliers (S, 2n) sorted by modulus, largest first."""
    return np.take_along_axis(multipliers, np.argsort(-np.abs(multipliers), axis=-1), axis=-1)


@dataclass
class MultiplierComparison:
    """One speed: the Exudyn model's leading multipliers (:mod:`exudyn_models.multipliers`)
    against the converged reference's. A state is 'stable' or the leading multiplier's type
    ('2pi', '4pi', 'combination'): Exudyn's is unstable where ln max|mu| exceeds the growth its
    run resolves at this speed (``resolution``), fem_core's where max|mu| > 1 + 1e-6 (its
    tolerance for any system; a thousand times below the finest resolution of an Exudyn run).
    ``type_check``: 'agree'; 'marginal' where Exudyn finds stable what the reference finds
    growing by less than the resolution; 'disagree'; 'failed' (the Exudyn run failed); 'no estimate' (it
    ran, but no Ritz value converged); 'unresolved' (below the reference's lowest speed)."""

    speed: float
    exudyn: list  # complex, leading first
    reference: list
    exudyn_state: str
    reference_state: str
    type_check: str
    modulus_deviation: float | None  # |mu_exudyn| / |mu_ref| - 1 of the leading one, where max|mu_ref| > 1.1
    numerical_damping: float | None  # 1 - max|mu_exudyn| where the reference is stable
    resolution: float
    status: str
    wall_time: float


def compare_multipliers(record: SpeedRecord, reference: np.ndarray) -> MultiplierComparison:
    """An Exudyn multiplier record against the reference's multipliers at its speed (a row of
    :func:`reference_multipliers`, largest modulus first; NaN: not resolved)."""
    exu = record.complex_multipliers()
    ref = [] if np.isnan(reference[0]) else [complex(m) for m in reference]
    resolution = _float(record.resolution)
    if not record.ok:
        exudyn_state = "failed"
    else:
        exudyn_state = _state(record.verdict == "unstable", exu[0]) if exu else "no estimate"
    if not ref:
        reference_state, check = "unresolved", "unresolved"
    else:
        g_ref = math.log(abs(ref[0]))
        reference_state = _state(abs(ref[0]) > 1.0 + GENERAL_STABILITY_TOLERANCE, ref[0])
        if exudyn_state in ("failed", "no estimate"):
            check = exudyn_state
        elif exudyn_state == reference_state:
            check = "agree"
        else:
            check = "marginal" if exudyn_state == "stable" and g_ref <= resolution else "disagree"
    resolved = bool(ref) and abs(ref[0]) > 1.1 and bool(exu)
    return MultiplierComparison(
        speed=record.speed_rad_s,
        exudyn=exu[:LEADING_MULTIPLIERS],
        reference=ref[:LEADING_MULTIPLIERS],
        exudyn_state=exudyn_state,
        reference_state=reference_state,
        type_check=check,
        modulus_deviation=abs(exu[0]) / abs(ref[0]) - 1.0 if resolved else None,
        numerical_damping=_float(record.numerical_damping) if reference_state == "stable" and exu else None,
        resolution=resolution,
        status=str(record.status),
        wall_time=_float(record.wall_time_s),
    )


def _state(unstable: bool, leading: complex) -> str:
    return multiplier_kind(leading) if unstable else "stable"
