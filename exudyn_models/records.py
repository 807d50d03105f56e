"""The record of one crank speed, as a sweep writes it (one JSON line) and every reader reads it:
:func:`exudyn_models.tasks.run_task` produces it, ``compare``'s report, cross-check and command
line consume it. One typed record instead of dictionaries agreed on by key strings.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields

#: Fields by model: what a record of each carries (None where a run failed before producing it).
COMMON = ("status", "wall_time_s", "growth_per_revolution", "growth_uncertainty", "peak_deflection_m",
          "peak_deflection_ratio", "peak_compression_ratio")  # fmt: skip
LINEAR = ("growth_rate_per_s", "multiplier_per_revolution", "verdict", "converged", "spread",
          "axial_force_deviation", "runs")  # fmt: skip
FULL = ("failed", "verdict", "bounded", "small", "revolutions", "steps_per_revolution", "peak_deflection_by_link_m")
MULTIPLIERS = ("multipliers", "multiplier_residuals", "leading_kind", "multiplier_per_revolution", "verdict",
               "numerical_damping", "resolution", "spread", "modes", "revolutions", "steps_per_revolution",
               "runs")  # fmt: skip
#: The fields of each model besides COMMON.
MODEL_FIELDS = {"linear-stability": LINEAR, "full": FULL, "multipliers": MULTIPLIERS}
#: The key that :func:`compare.sweep.run_sweep` adds (:meth:`~exudyn_models.tasks.SpeedTask.key`).
KEY = ("case", "model", "speed_rad_s", "elements_per_link", "damping", "mechanism_sha256", "settings_sha256",
       "record_format", "task")  # fmt: skip


@dataclass
class SpeedRecord:
    """One speed's result. ``model`` "linear-stability": a converged growth rate (``runs``
    holds each run of the convergence study by name); "full": the full model's validity point
    (``bounded`` and ``small`` None when the run failed: no physical verdict); "multipliers":
    the Exudyn model's dominant Floquet multipliers (:mod:`exudyn_models.multipliers`) as
    [re, im] pairs, largest modulus first (empty when the run failed), with their Ritz
    residuals, the leading one's type and modulus, 1 - max|mu|, the growth per revolution the
    run resolves and the verdict beyond it."""

    case: str = ""
    model: str = ""
    speed_rad_s: float = math.nan
    status: str = "ok"
    wall_time_s: float | None = None
    growth_per_revolution: float | None = None
    growth_uncertainty: float | None = None
    peak_deflection_m: float | None = None
    peak_deflection_ratio: float | None = None
    peak_compression_ratio: float | None = None
    growth_rate_per_s: float | None = None
    multiplier_per_revolution: float | None = None
    verdict: str | None = None
    converged: bool | None = None
    spread: float | None = None
    axial_force_deviation: float | None = None
    runs: dict = field(default_factory=dict)
    failed: bool | None = None
    bounded: bool | None = None
    small: bool | None = None
    revolutions: int | None = None
    steps_per_revolution: int | None = None
    peak_deflection_by_link_m: dict = field(default_factory=dict)  # full model: each flexible link's own peak
    multipliers: list | None = None
    multiplier_residuals: list | None = None
    leading_kind: str | None = None
    numerical_damping: float | None = None
    resolution: float | None = None
    modes: int | None = None
    elements_per_link: int | None = None
    damping: float | None = None
    mechanism_sha256: str | None = None
    settings_sha256: str | None = None
    record_format: int | None = None
    task: str | None = None

    @property
    def ok(self) -> bool:
        """The run finished (its numbers are results, not what was seen before a failure)."""
        return self.status == "ok"

    @property
    def linear_stability(self) -> bool:
        return self.model == "linear-stability"

    def complex_multipliers(self) -> list[complex]:
        """``multipliers`` as complex numbers (empty when there are none)."""
        return [complex(re, im) for re, im in self.multipliers or []]

    def to_json(self) -> dict:
        """The fields of this record's model (and of its key, where set), JSON-ready."""
        data = asdict(self)
        names = COMMON + MODEL_FIELDS.get(self.model, FULL)
        out = {k: data[k] for k in KEY if data[k] not in (None, "") and not _nan(data[k])}
        out.update({k: data[k] for k in names})
        return out

    @classmethod
    def from_json(cls, data: dict) -> SpeedRecord:
        """A record from its JSON object (unknown keys ignored, missing ones None: a task that
        failed before producing results has only its key and status)."""
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in known and v is not None})


def _nan(value) -> bool:
    return isinstance(value, float) and math.isnan(value)
