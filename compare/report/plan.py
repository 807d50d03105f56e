"""Stage 3's work list: the Exudyn speeds chosen from fem_core's own ranges and gaps (a
multiplier run at each, a growth run at those of :meth:`Profile.growth_speeds`), the full
model's validity speeds, the Floquet curve chunks and the damping runs, all run through one
executor by :func:`compare.sweep.run_sweep` (records in ``sweep.jsonl``, resumable)."""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exudyn_models.tasks import RECORD_FORMAT, MultiplierTask, SpeedTask, settings_fingerprint
from fem_core.assembly import ReducedSystem
from fem_core.mechanism import Mechanism
from fem_core.settings import PAPER
from fem_core.stability.moduli import GROWTH_TOL, growth_stability

from .. import crosscheck, reference_check
from ..sweep import SweepRecords, key_text, run_own, run_sweep


def _chunk_key(mechanism: Mechanism, model: str, speeds, settings: dict) -> dict:
    """A fem_core task's key over a chunk of speeds: readable fields and the fingerprints of the
    whole mechanism, of every setting and of the record format."""
    return {
        "case": mechanism.name,
        "model": model,
        "speeds_rad_s": list(speeds),
        "mechanism_sha256": mechanism.fingerprint(),
        "settings_sha256": settings_fingerprint(settings),
        "record_format": RECORD_FORMAT,
    }


@dataclass(frozen=True)
class FloquetCurveRecord:
    """A Floquet curve chunk's record: per speed the reference's and the paper setting's growth
    per revolution and the reference's multipliers (complex, largest modulus first); empty lists
    where the chunk failed (``status`` says why)."""

    reference: tuple = ()
    paper_method: tuple = ()
    reference_multipliers: tuple = ()
    status: str = "ok"
    wall_time_s: float = 0.0

    def to_json(self) -> dict:
        return {
            "reference": list(self.reference),
            "reference_multipliers": [
                [[float(m.real), float(m.imag)] for m in row] for row in self.reference_multipliers
            ],
            "paper_method": list(self.paper_method),
            "status": self.status,
            "wall_time_s": self.wall_time_s,
        }

    @classmethod
    def from_json(cls, data: dict, n_speeds: int) -> FloquetCurveRecord:
        """The record, or NaN growth and multipliers at all ``n_speeds`` speeds where the chunk failed."""
        nan = (float("nan"),) * n_speeds
        rows = data.get("reference_multipliers") or [[[float("nan"), 0.0]]] * n_speeds
        return cls(
            tuple(data.get("reference") or nan),
            tuple(data.get("paper_method") or nan),
            tuple(np.array([complex(*m) for m in row]) for row in rows),
            str(data.get("status", "ok")),
            float(data.get("wall_time_s") or 0.0),
        )


@dataclass
class FloquetCurveTask:
    """fem_core's converged-reference and paper-setting growth at a chunk of speeds, and the
    reference's Floquet multipliers there (largest modulus first)."""

    mechanism: Mechanism
    speeds: tuple

    def key(self) -> dict:
        """Readable fields and the fingerprint of everything that determines the result (the
        whole mechanism, both Floquet settings, the record format)."""
        settings = {
            "reference": [crosscheck.REFERENCE_MODES, crosscheck.REFERENCE_COEF_HARMONICS],
            "paper_method": [PAPER.modes, PAPER.coef_harmonics],
            "reference_multipliers": True,
            # the moduli are converged in the step count, not the monodromy matrix
            "converged": ["moduli", GROWTH_TOL],
        }
        return _chunk_key(self.mechanism, "floquet-curve", self.speeds, settings)

    def run(self) -> dict:
        """The reference's and the paper setting's growth at the chunk's speeds (moduli
        converged) and the reference's multipliers, as a :class:`FloquetCurveRecord`."""
        from fem_core.stability import Floquet, PeriodicSystem

        t0 = time.perf_counter()
        ref = crosscheck.reference_growth(self.mechanism, self.speeds)
        paper_setting = PeriodicSystem.from_modal(
            PAPER.model.build(ReducedSystem(self.mechanism)), PAPER.coef_harmonics
        )
        pm = growth_stability(Floquet(), paper_setting, np.asarray(self.speeds)).growth_per_revolution
        leading = crosscheck.largest_first(ref.multipliers)
        record = FloquetCurveRecord(
            tuple(ref.growth_per_revolution.tolist()),
            tuple(pm.tolist()),
            tuple(leading),
            "ok",
            time.perf_counter() - t0,
        )
        return record.to_json()


@dataclass
class ReferenceCheckTask:
    """The reference's modal truncation checked at a case's cross-check speeds
    (:func:`compare.reference_check.reference_mode_check`)."""

    mechanism: Mechanism
    speeds: tuple

    def key(self) -> dict:
        settings = {
            "reference": [crosscheck.REFERENCE_MODES, crosscheck.REFERENCE_COEF_HARMONICS],
            "check_modes": list(reference_check.CHECK_MODES),
            "fallback_modes": list(reference_check.FALLBACK_MODES),
            "converged": ["moduli", GROWTH_TOL],
        }
        return _chunk_key(self.mechanism, "reference-mode-check", self.speeds, settings)

    def run(self) -> dict:
        t0 = time.perf_counter()
        check = reference_check.reference_mode_check(self.mechanism, self.speeds)
        return {"check": check.as_dict(), "status": "ok", "wall_time_s": time.perf_counter() - t0}


def task_key(item) -> str:
    """The text a record is looked up by."""
    return key_text(item.key())


@dataclass
class CasePlan:
    """One case's speeds: Exudyn growth (``chosen``), Floquet curve, full-model validity."""

    chosen: list
    curve: np.ndarray
    validity: np.ndarray

    def floquet_speeds(self) -> np.ndarray:
        """The Floquet curve's speeds and the Exudyn speeds, in one sorted array."""
        speeds = [float(w) for w in self.curve] + [s.speed for s in self.chosen]
        return np.array(sorted(set(speeds)))


def curve_tasks(profile, mech, speeds) -> list[FloquetCurveTask]:
    chunk = max(1, int(math.ceil(speeds.size / profile.curve_chunks)))
    return [
        FloquetCurveTask(mech, tuple(float(w) for w in speeds[i : i + chunk])) for i in range(0, speeds.size, chunk)
    ]


def paper_gap_speeds(gaps, count):
    """Midpoints of the paper's case-4 stable gaps (:class:`compare.paper.PaperStableGap`) that
    fem_core finds mostly unstable."""
    out = []
    for g in gaps:
        lo, hi = g.paper_stable_gap_rad_s
        mid = 0.5 * (lo + hi)
        if g.fraction_unstable_ours > 0.5 and len(out) < count:
            out.append(crosscheck.SelectedSpeed(mid, "paper's stable gap", lo, hi, 0, g.max_multiplier_ours))
    return out


def case_plan(report, name: str) -> CasePlan:
    prof = report.profile
    mech, an = report.mechs[name], report.analyses[name]
    w1 = float(np.mean(np.sqrt(an.modal.lam[:, 0, 0])))
    resolved = 1.02 * crosscheck.reference_min_speed(mech)  # the reference resolves speeds above it
    chosen = crosscheck.select_speeds(
        an,
        prof.unstable_speeds,
        prof.stable_speeds,
        lowest=max(w1 / 6.0, resolved),
        reference=lambda w, m=mech: crosscheck.reference_growth_where_resolved(m, w),
    )
    if name == "case4" and prof.paper_gap_speeds:
        chosen += paper_gap_speeds(report.table7().stable_gaps, prof.paper_gap_speeds)
    chosen.sort(key=lambda s: s.speed)
    values = [s.speed for s in chosen]
    # from a quarter of the mean first natural frequency (below it the tongues are of
    # order 8 and higher, narrow and weak) to past the fastest chosen speed; the
    # reference's Floquet curve only where its integration resolves the monodromy
    lo, hi = min(w1 / 4.0, 0.8 * min(values)), 1.1 * max(values)
    curve = np.geomspace(max(lo, resolved), hi, prof.curve_speeds)
    valid = np.geomspace(lo, hi, prof.validity_speeds)
    return CasePlan(chosen, curve, valid)


def reference_check_task(mech, p: CasePlan) -> ReferenceCheckTask:
    """The reference check at the case's Exudyn speeds that the reference resolves."""
    floor = crosscheck.reference_min_speed(mech)
    return ReferenceCheckTask(mech, tuple(s.speed for s in p.chosen if s.speed >= floor))


def damping_tasks(profile, mech) -> tuple[SpeedTask, SpeedTask]:
    """Case 4 at the damping speed, without and with material damping (short runs)."""
    return (
        SpeedTask(mech, profile.damping_speed, profile.damping_settings(0.0), check_convergence=False),
        SpeedTask(mech, profile.damping_speed, profile.damping_settings(profile.damping_beta), check_convergence=False),
    )


@dataclass
class GrowthSweep:
    """Stage 3's work list (:func:`plan_growth_sweep`) and, once run, its records."""

    plan: dict  # CasePlan by case
    items: list
    results: Path  # the JSONL file the records are written to and resumed from
    records: SweepRecords | None = None
    wall_time_s: float = 0.0

    def by_task(self) -> dict:
        """The records by :func:`task_key`."""
        return {task_key(it): rec for it, rec in zip(self.items, self.records, strict=True)}


def _cost(item, stable_gap: bool = False) -> float:
    """A rough rank of a task's cost, to hand the longest out first (so that no long run starts
    last while the other worker idles): copies x revolutions x runs per rad/s of crank speed
    (the steps per revolution grow as 1 / speed). A growth run at a stable speed goes on for 40
    revolutions; the fem_core tasks take a second or two."""
    if isinstance(item, MultiplierTask):
        return 9 * 2 * 3 / item.speed  # 2 x 4 copies and the nominal, 2 revolutions, the step halved
    if isinstance(item, SpeedTask):
        s = item.settings
        if not s.linear_stability:
            return (s.ramp_revolutions + s.settle_revolutions + s.revolutions) / item.speed
        runs = 4 if item.check_convergence else 1  # base, half step (twice the steps), x 100
        return 2 * (s.max_revolutions if stable_gap else s.revolutions) * runs / item.speed
    return 0.0


def plan_growth_sweep(report) -> GrowthSweep:
    """Plan every case: its Exudyn speeds, Floquet curve chunks, full-model and damping runs,
    handed out longest first (:func:`_cost`; the records come back in the plan's order)."""
    prof = report.profile
    plan, costed = {}, []
    for name in (c for c in prof.growth_cases if c in report.cases):
        mech = report.mechs[name]
        p = plan[name] = case_plan(report, name)
        for s in prof.growth_speeds(name, p.chosen):
            task = SpeedTask(mech, s.speed, prof.growth_settings())
            costed.append((_cost(task, s.kind == "stable gap"), task))
        tasks = [MultiplierTask(mech, s.speed, prof.multiplier_settings()) for s in p.chosen]
        tasks += [SpeedTask(mech, float(w), prof.validity_settings()) for w in p.validity]
        tasks += curve_tasks(prof, mech, p.floquet_speeds())
        check = reference_check_task(mech, p)
        tasks += [check] if check.speeds else []
        costed += [(_cost(task), task) for task in tasks]
    if "case4" in report.cases:
        costed += [(_cost(task), task) for task in damping_tasks(prof, report.mechs["case4"])]
    items = [task for _, task in sorted(costed, key=lambda pair: -pair[0])]  # stable: ties keep the plan's order
    return GrowthSweep(plan, items, report.writer.results_file("sweep.jsonl"))


def run_growth_sweep(report, sweep: GrowthSweep, progress: bool, stop: threading.Event | None = None) -> GrowthSweep:
    """Run the sweep on the report's executor (records in ``sweep.jsonl``, resumable). Safe in
    a background thread: it touches nothing of the report but its results file."""
    t0 = time.perf_counter()
    sweep.records = run_sweep(
        run_own,
        sweep.items,
        results=sweep.results,
        executor=report.executor,
        progress="Exudyn runs and Floquet curves" if progress else None,
        stop=stop,
    )
    sweep.wall_time_s = time.perf_counter() - t0
    return sweep
