"""Design maps: one fem_core map column per parameter value, fanned out over the process pool or
Dask with the other sweeps' resume rule (a record is reused only when the whole mechanism, the
parameter values, the speeds and every setting are the same), assembled into typed maps.
(docs/formulation.md section 21)"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fem_core.design import DesignParameter, MapColumn, MapSettings, apply_changes, map_column
from fem_core.errors import FourbarInputError
from fem_core.mechanism import Mechanism, canonical_sha256
from fem_core.stability.results import STABILITY_TOLERANCE

from .sweep import Executor, run_sweep

#: Raise when what a map record means changes (part of every key).
MAP_RECORD_FORMAT = 3


@dataclass(frozen=True)
class MapTask:
    """One design of a map: the base mechanism with ``changes`` ((parameter name, value), ...)."""

    mechanism: Mechanism
    changes: tuple
    speeds: tuple
    settings: MapSettings = field(default_factory=MapSettings)

    def key(self) -> dict:
        return {
            "kind": "design-map",
            "case": self.mechanism.name,
            "changes": [[name, float(v)] for name, v in self.changes],
            "mechanism_sha256": self.mechanism.fingerprint(),
            "speeds_sha256": canonical_sha256([float(w) for w in self.speeds]),
            "settings_sha256": canonical_sha256(self.settings.as_dict()),
            "record_format": MAP_RECORD_FORMAT,
        }

    def run(self) -> dict:
        """This design's column as a record (:func:`run_map_task`)."""
        return run_map_task(self)


def run_map_task(task: MapTask) -> dict:
    """A worker's job: the varied design's map column as a JSON record (an invalid design is a
    failed column naming the reason; the sweep goes on)."""
    value = float(task.changes[0][1])
    try:
        mech = apply_changes(task.mechanism, task.changes)
    except FourbarInputError as exc:
        column = MapColumn.failed(value, task.speeds, str(exc))
    else:
        column = map_column(mech, np.array(task.speeds), task.settings, value)
    return {**task.key(), "status": "ok" if column.error is None else "failed", **column.to_json()}


@dataclass
class DesignMap:
    """Growth per revolution over (parameter value x speed) for one value of an optional second
    parameter. ``growth`` (P, S) is NaN where there is no verdict (below the lowest resolved
    speed, or a design that failed: ``failures`` says why)."""

    parameter: str
    values: np.ndarray
    speeds: np.ndarray
    growth: np.ndarray
    max_multiplier: np.ndarray
    critical: list  # per value: {"2pi": array, "4pi": array}
    lowest_resolved_speed: np.ndarray
    failures: list  # [(value, reason)]
    fixed: tuple | None = None  # (second parameter name, its value) or None
    tolerance: float = STABILITY_TOLERANCE
    stress_ratio: np.ndarray | None = None  # (P, S) peak bending stress / yield, where computed
    deflection_ratio: np.ndarray | None = None  # (P, S) peak deflection / link length
    deflection_limit: float = 0.01
    modes: np.ndarray | None = None  # (P,) the modes each design used (0: not analysed)

    @property
    def safe(self) -> np.ndarray:
        """(P, S) stable, and below the stress and deflection limits where those are computed."""
        return self.resolved & ~self.unstable & ~self.too_deflected & ~self.above_yield

    @property
    def too_deflected(self) -> np.ndarray:
        """(P, S) peak deflection at or above the limit, or not computed at a cell (all False
        where the map computes no deflection)."""
        if self.deflection_ratio is None:
            return np.zeros(self.max_multiplier.shape, dtype=bool)
        return ~(np.nan_to_num(self.deflection_ratio, nan=np.inf) < self.deflection_limit)

    @property
    def above_yield(self) -> np.ndarray:
        """(P, S) peak bending stress at or above yield, or not computed at a cell (all False
        where no yield strength is given)."""
        if self.stress_ratio is None:
            return np.zeros(self.max_multiplier.shape, dtype=bool)
        return ~(np.nan_to_num(self.stress_ratio, nan=np.inf) < 1.0)

    def safe_rule(self) -> str:
        """What ``safe`` asks of a cell, in words."""
        rule = f"stable, and the peak deflection below {100 * self.deflection_limit:g} % of the link's length"
        if self.deflection_ratio is None:
            rule = "stable (no deflection computed)"
        return rule + (", and the peak bending stress below yield" if self.stress_ratio is not None else "")

    def why_not_safe_at(self, speed_index: int) -> str:
        """How many designs fail each part of ``safe`` at one map speed (the designer's 'why 0 %')."""
        col = slice(None), speed_index
        parts = [f"{int(np.sum(self.resolved[col] & self.unstable[col]))} unstable"]
        parts.append(f"{int(np.sum(~self.resolved[col]))} without a verdict")
        if self.deflection_ratio is not None:
            ratios = self.deflection_ratio[col]
            worst = np.nanmax(ratios) if np.any(np.isfinite(ratios)) else np.nan
            over = int(np.sum(self.resolved[col] & self.too_deflected[col]))  # a failed design: no verdict
            parts.append(f"{over} deflect too far (up to {100 * worst:.3g} % of length)")
        if self.stress_ratio is not None:
            parts.append(f"{int(np.sum(self.resolved[col] & self.above_yield[col]))} above yield")
        return f"of {self.values.size} designs " + ", ".join(parts)

    def why_not_safe(self, design: int, speed_index: int) -> str:
        """What makes one cell unsafe, in words: 'unstable (max|mu| 1.12)', 'no verdict',
        'deflection 1.08 % > 1 %', 'stress 1.2 x yield' (every reason that holds)."""
        cell = design, speed_index
        if not self.resolved[cell]:
            return "no verdict"
        reasons = [f"unstable (max|mu| {self.max_multiplier[cell]:.4g})"] if self.unstable[cell] else []
        if self.too_deflected[cell]:
            reasons.append(f"deflection {100 * self.deflection_ratio[cell]:.3g} % > {100 * self.deflection_limit:g} %")
        if self.above_yield[cell]:
            reasons.append(f"stress {self.stress_ratio[cell]:.3g} x yield")
        return ", ".join(reasons) or "safe"

    def safe_limits(self) -> list:
        """Per design, the highest map speed up to which it is safe from the map's lowest (None:
        not safe even there)."""
        return [safe_limit(row, self.speeds) for row in self.safe]

    @property
    def unstable(self) -> np.ndarray:
        """(P, S) True where Floquet finds growth (max|mu| > 1 + tolerance); False where stable
        or where there is no verdict (see ``resolved``)."""
        return np.nan_to_num(self.max_multiplier, nan=0.0) > 1.0 + self.tolerance

    @property
    def resolved(self) -> np.ndarray:
        return np.isfinite(self.max_multiplier)

    def to_json(self) -> dict:
        return {
            "parameter": self.parameter,
            "fixed": None if self.fixed is None else {"parameter": self.fixed[0], "value": self.fixed[1]},
            "values": self.values.tolist(),
            "speeds_rad_s": self.speeds.tolist(),
            "growth_per_revolution": self.growth.tolist(),
            "max_multiplier": self.max_multiplier.tolist(),
            "stable_fraction": float(np.mean(~self.unstable[self.resolved])) if self.resolved.any() else None,
            "safe": self.safe.tolist(),
            "safe_up_to_rad_s": self.safe_limits(),
            "deflection_ratio": None if self.deflection_ratio is None else self.deflection_ratio.tolist(),
            "stress_ratio": None if self.stress_ratio is None else self.stress_ratio.tolist(),
            "deflection_limit": self.deflection_limit,
            "critical_speeds_rad_s": [
                {"value": float(v), "2pi": c["2pi"].tolist(), "4pi": c["4pi"].tolist()}
                for v, c in zip(self.values, self.critical, strict=True)
            ],
            "lowest_resolved_speed_rad_s": self.lowest_resolved_speed.tolist(),
            "modes": None if self.modes is None else self.modes.tolist(),
            "failed": [{"value": v, "reason": r} for v, r in self.failures],
        }

    def rows(self) -> list[dict]:
        """Long-format rows for the CSV: one per (value, speed)."""
        out = []
        for i, v in enumerate(self.values):
            for j, w in enumerate(self.speeds):
                mu = self.max_multiplier[i, j]
                state = "" if not np.isfinite(mu) else ("unstable" if mu > 1.0 + self.tolerance else "stable")
                row = {_column(self.parameter): float(v)}
                if self.fixed is not None:
                    row[_column(self.fixed[0])] = self.fixed[1]
                row.update(
                    {
                        "speed_rad_s": float(w),
                        "growth_per_revolution": self.growth[i, j],
                        "max_multiplier": mu,
                        "state": state,
                        "deflection_ratio": None if self.deflection_ratio is None else self.deflection_ratio[i, j],
                        "stress_ratio": None if self.stress_ratio is None else self.stress_ratio[i, j],
                    }
                )
                out.append(row)
        return out


def _column(parameter: str) -> str:
    """A parameter's CSV column: its name with its SI unit (``coupler.thickness_m``)."""
    return column_name(parameter, DesignParameter.parse(parameter).unit)


def column_name(parameter: str, unit: str) -> str:
    """A parameter's CSV column in ``unit``: ``coupler.thickness_mm``, ``rocker.density_kg_per_m3``."""
    return f"{parameter}_{unit.replace('^', '').replace('/', '_per_')}"


def safe_limit(row: np.ndarray, speeds: np.ndarray) -> float | None:
    """The highest map speed up to which a design is safe at every sampled speed from the map's
    lowest (None if it is not safe even there)."""
    if not row[0]:
        return None
    bad = np.flatnonzero(~row)
    return float(speeds[-1]) if bad.size == 0 else float(speeds[bad[0] - 1])


def _assemble(parameter: str, values, speeds, records: list[dict], fixed) -> DesignMap:
    columns = []
    for v, r in zip(values, records, strict=True):
        if r.get("status", "").startswith("error"):  # a worker's exception (sweep._Guarded)
            columns.append(MapColumn.failed(v, speeds, r["status"]))
        else:
            columns.append(MapColumn.from_json(r))
    return DesignMap(
        parameter=parameter,
        values=np.asarray(values, dtype=float),
        speeds=np.asarray(speeds, dtype=float),
        growth=np.array([c.growth_per_revolution for c in columns]),
        max_multiplier=np.array([c.max_multiplier for c in columns]),
        critical=[{"2pi": c.critical_2pi, "4pi": c.critical_4pi} for c in columns],
        lowest_resolved_speed=np.array([c.lowest_resolved_speed for c in columns]),
        failures=[(float(c.value), c.error) for c in columns if c.error is not None],
        fixed=fixed,
        stress_ratio=_stack([c.stress_ratio for c in columns], len(speeds)),
        deflection_ratio=_stack([c.deflection_ratio for c in columns], len(speeds)),
        modes=np.array([c.n_modes for c in columns], dtype=int),
    )


def _stack(rows: list, n: int) -> np.ndarray | None:
    """(P, S) from per-design rows, NaN where a design has none; None if no design has any."""
    if all(r is None for r in rows):
        return None
    return np.array([np.full(n, np.nan) if r is None else r for r in rows])


def design_maps(
    mech: Mechanism,
    vary: list[tuple[str, np.ndarray]],
    speeds,
    settings: MapSettings | None = None,
    executor: Executor | None = None,
    results: Path | None = None,
    progress: str | None = None,
    stop=None,
):
    """Maps of ``mech`` over ``speeds`` (rad/s) and the first parameter of ``vary`` ([(name,
    values)], one or two entries; a second gives one map per its value). Returns (maps,
    SweepRecords) so that the caller can say how many records were reused. ``stop``: as
    :func:`compare.sweep.run_sweep`'s."""
    if not 1 <= len(vary) <= 2:
        raise FourbarInputError(f"vary: one or two parameters, got {len(vary)}")
    for name, _ in vary:
        DesignParameter.parse(name)  # refuse an unknown field before any work
    speeds = tuple(float(w) for w in speeds)
    (first, first_values), *rest = vary
    outer = [(None, None)] if not rest else [(rest[0][0], float(v)) for v in rest[0][1]]
    tasks = []
    for second, v2 in outer:
        for v in first_values:
            changes = ((first, float(v)),) + (((second, v2),) if second else ())
            tasks.append(MapTask(mech, changes, speeds, settings or MapSettings()))
    records = run_sweep(run_map_task, tasks, results=results, executor=executor, progress=progress, stop=stop)
    maps = []
    n = len(first_values)
    for k, (second, v2) in enumerate(outer):
        chunk = records[k * n : (k + 1) * n]
        maps.append(_assemble(first, first_values, speeds, chunk, None if second is None else (second, v2)))
    return maps, records
