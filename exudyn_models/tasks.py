"""One crank speed as a self-contained, picklable task returning a JSON record: what a sweep
(:func:`compare.sweep.run_sweep`) hands to its worker processes or Dask workers."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from fem_core.mechanism import Mechanism, canonical_sha256

from .growth import RunSettings, growth_rate
from .multiplier_records import pairs
from .multipliers import MultiplierSettings, exudyn_multipliers
from .records import SpeedRecord
from .validity import validity_point

#: Version of what a record means: raise it whenever a change to the models, the integrator or
#: the record's fields makes records written before it invalid. It is part of every task's key,
#: so records of an older version are recomputed, never reused.
RECORD_FORMAT = 2


def settings_fingerprint(*parts) -> str:
    """SHA-256 of the canonical JSON of ``parts`` (dataclasses by their fields)."""
    plain = [
        p.key_fields() if hasattr(p, "key_fields") else asdict(p) if hasattr(p, "__dataclass_fields__") else p
        for p in parts
    ]
    return canonical_sha256(plain)


@dataclass(frozen=True)
class SpeedTask:
    """A mechanism, a crank speed (rad/s) and how to run it: ``settings.linear_stability``
    chooses the linear-stability growth rate (with its convergence study unless
    ``check_convergence`` is False) or the full model's validity point."""

    mechanism: Mechanism
    speed: float
    settings: RunSettings = field(default_factory=RunSettings)
    check_convergence: bool = True

    @property
    def model(self) -> str:
        return "linear-stability" if self.settings.linear_stability else "full"

    def key(self) -> dict:
        """The fields that identify a result in a results file: readable ones (case, model,
        speed, elements per link, damping) and the fingerprints of everything that determines
        the result, the whole mechanism and every run setting, with the record format. A
        record is reused only if all of them match."""
        return _key(self, settings_fingerprint(self.settings, {"check_convergence": self.check_convergence}))

    def run(self) -> dict:
        """The record of this speed (:func:`run_task`)."""
        return run_task(self)


@dataclass(frozen=True)
class MultiplierTask:
    """A mechanism, a crank speed (rad/s) and how to estimate the Exudyn model's Floquet
    multipliers there (:func:`~exudyn_models.multipliers.exudyn_multipliers`)."""

    mechanism: Mechanism
    speed: float
    settings: MultiplierSettings = field(default_factory=MultiplierSettings)

    model = "multipliers"

    def key(self) -> dict:
        """As :meth:`SpeedTask.key`: readable fields and the fingerprints of the whole mechanism
        and every setting, with the record format."""
        return _key(self, settings_fingerprint(self.settings))

    def run(self) -> dict:
        """The record of this speed (:func:`run_task`)."""
        return run_task(self)


def _key(task: SpeedTask | MultiplierTask, settings_sha256: str) -> dict:
    return {
        "case": task.mechanism.name,
        "model": task.model,
        "speed_rad_s": float(task.speed),
        "elements_per_link": int(task.settings.elements_per_link),
        "damping": float(task.settings.damping),
        "mechanism_sha256": task.mechanism.fingerprint(),
        "settings_sha256": settings_sha256,
        "record_format": RECORD_FORMAT,
    }


def run_task(task: SpeedTask | MultiplierTask) -> dict:
    """The record of one speed (:class:`~exudyn_models.records.SpeedRecord` as JSON). Solver
    failures are results, reported in ``status``."""
    base = {"case": task.mechanism.name, "model": task.model, "speed_rad_s": float(task.speed)}
    if isinstance(task, MultiplierTask):
        return _multiplier_record(task, base)
    if not task.settings.linear_stability:
        point = validity_point(task.mechanism, task.speed, task.settings)
        record = SpeedRecord(
            **base,
            peak_deflection_m=point.peak_deflection,
            peak_deflection_ratio=point.peak_deflection_ratio,
            peak_compression_ratio=point.peak_compression_ratio,
            failed=point.failed,
            verdict=point.verdict,
            bounded=point.bounded,  # None when the run failed: no physical verdict
            small=point.small,
            growth_per_revolution=point.growth_per_revolution,
            growth_uncertainty=point.growth_uncertainty,
            revolutions=point.revolutions,
            steps_per_revolution=point.steps_per_revolution,
            peak_deflection_by_link_m=dict(point.peak_deflection_by_link),
            status=point.status,
            wall_time_s=point.wall_time,
        )
        return record.to_json()
    result = growth_rate(task.mechanism, task.speed, task.settings, check_convergence=task.check_convergence)
    g = result.growth_per_revolution
    record = SpeedRecord(
        **base,
        growth_rate_per_s=result.growth_rate_per_s,
        growth_per_revolution=g,
        growth_uncertainty=result.growth_uncertainty,
        multiplier_per_revolution=math.exp(g) if math.isfinite(g) else float("nan"),
        verdict=result.verdict,
        converged=result.converged,
        spread=result.spread,
        peak_deflection_m=result.peak_deflection,
        peak_deflection_ratio=result.peak_deflection_ratio,
        peak_compression_ratio=result.peak_compression_ratio,
        axial_force_deviation=result.axial_force_deviation,
        runs={
            name: {
                "steps_per_revolution": run.steps_per_revolution,
                "perturbation_m": run.perturbation,
                "revolutions": run.revolutions,
                "growth_per_revolution": run.growth_per_revolution,
                "growth_uncertainty": run.growth_uncertainty,
                "status": run.status,
                "wall_time_s": run.wall_time,
            }
            for name, run in result.runs.items()
        },
        status=result.status,
        wall_time_s=result.wall_time,
    )
    return record.to_json()


def _multiplier_record(task: MultiplierTask, base: dict) -> dict:
    result = exudyn_multipliers(task.mechanism, task.speed, task.settings)
    record = SpeedRecord(
        **base,
        multipliers=pairs(result.multipliers),
        multiplier_residuals=[float(r) for r in result.residuals],
        leading_kind=result.leading_kind,
        multiplier_per_revolution=result.max_multiplier,
        growth_per_revolution=result.growth_per_revolution,
        numerical_damping=result.numerical_damping,
        resolution=result.resolution,
        verdict=result.verdict,
        spread=result.spread,
        modes=result.modes,
        revolutions=result.revolutions,
        steps_per_revolution=result.steps_per_revolution,
        peak_deflection_ratio=result.peak_drift_ratio,
        runs=result.runs,
        status=result.status,
        wall_time_s=result.wall_time,
    )
    return record.to_json()
