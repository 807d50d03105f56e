"""Growth rates of small disturbances at constant crank speed, from Exudyn time integration,
with their convergence study (docs/formulation.md section 18).

:func:`growth_rate` repeats a Benettin integration (:func:`~exudyn_models.benettin.run_growth`)
with the step halved and with a larger perturbation and reports the finest run with the spread
between them. The pieces live in their own modules and are re-exported here, where callers
have always found them:

* :mod:`exudyn_models.settings`: :class:`RunSettings`, :data:`STABLE_GROWTH`;
* :mod:`exudyn_models.integrator`: the simulation mechanism, the step count and Exudyn's solver
  settings (generalized-alpha, Newton tolerance above the round-off floor);
* :mod:`exudyn_models.solver`: SolveDynamic run quietly, failures as one-line reasons;
* :mod:`exudyn_models.recorder`: the nominal copy's deflection and axial-force sensors;
* :mod:`exudyn_models.benettin`: the Benettin loop, :func:`run_growth` and :class:`GrowthRun`.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from fem_core.mechanism import Mechanism

from .benettin import NOMINAL_DRIFT, GrowthRun, run_growth
from .integrator import (
    MIN_STEPS,
    MODES_RESOLVED,
    NEWTON_TOLERANCE,
    ROUNDOFF_MARGIN,
    SPECTRAL_RADIUS,
    STEPS_PER_PERIOD,
    STIFF_RATIO,
    default_steps,
    modal_scales,
    newton_tolerance,
    simulation_mechanism,
    simulation_settings,
)
from .recorder import euler_load
from .settings import STABLE_GROWTH, RunSettings
from .solver import SolverFailure

__all__ = [
    "MIN_STEPS",
    "MODES_RESOLVED",
    "NEWTON_TOLERANCE",
    "NOMINAL_DRIFT",
    "ROUNDOFF_MARGIN",
    "SPECTRAL_RADIUS",
    "STABLE_GROWTH",
    "STEPS_PER_PERIOD",
    "STIFF_RATIO",
    "GrowthResult",
    "GrowthRun",
    "RunSettings",
    "SolverFailure",
    "default_steps",
    "euler_load",
    "growth_rate",
    "modal_scales",
    "newton_tolerance",
    "run_growth",
    "simulation_mechanism",
    "simulation_settings",
]


@dataclass
class GrowthResult:
    """A growth rate with its convergence study (see :func:`growth_rate`); the estimate is the
    finest run's, ``spread`` the larger of what the last step halving and the 100 times larger
    perturbation moved it by (per revolution)."""

    speed: float
    growth_per_revolution: float
    growth_uncertainty: float
    growth_rate_per_s: float
    multiplier_per_revolution: float
    verdict: str  # "stable" | "unstable" | "failed"
    converged: bool
    spread: float  # largest deviation of the other runs from the estimate, per revolution
    runs: dict
    peak_deflection: float
    peak_deflection_ratio: float
    peak_compression_ratio: float
    axial_force_deviation: float
    wall_time: float
    status: str

    def as_dict(self) -> dict:
        out = asdict(self)
        out["runs"] = {k: v.as_dict() for k, v in self.runs.items()}
        return out


def growth_rate(
    mech: Mechanism,
    speed: float,
    settings: RunSettings | None = None,
    check_convergence: bool = True,
    max_refinements: int = 2,
    **changes,
) -> GrowthResult:
    """Growth rate with a convergence study.

    The base run is repeated with the step halved (and, while the two disagree, halved again, up
    to ``max_refinements`` times) and with the perturbation multiplied by 100. The estimate is the
    finest run. Converged when the last halving and the larger perturbation each move the growth
    per revolution by less than 5 % (or by less than 0.01 where it is near zero).
    """
    t0 = time.perf_counter()
    cfg = replace(settings or RunSettings(), **changes)
    runs, best, step_moved = _convergence_runs(mech, speed, cfg, check_convergence, max_refinements)
    g, se = best.growth_per_revolution, best.growth_uncertainty
    base = runs["base"]
    perturbation_moved = (
        abs(runs["perturbation_x100"].growth_per_revolution - base.growth_per_revolution)
        if "perturbation_x100" in runs
        else float("nan")
    )
    spread = float(np.max([step_moved, perturbation_moved])) if check_convergence else float("nan")  # NaN stays
    converged = (
        check_convergence
        and all(not r.failed for r in runs.values())
        and bool(np.isfinite(spread))
        and spread <= _tolerance(g)
    )
    if not best.log_growth:
        verdict = "failed"
    else:
        verdict = "unstable" if g > max(STABLE_GROWTH, 3.0 * (se if np.isfinite(se) else 0.0)) else "stable"
    status = (
        "ok"
        if all(not r.failed for r in runs.values())
        else "; ".join(f"{k}: {r.status}" for k, r in runs.items() if r.failed)
    )
    return GrowthResult(
        speed=speed,
        growth_per_revolution=g,
        growth_uncertainty=se,
        growth_rate_per_s=g * speed / (2.0 * math.pi),
        multiplier_per_revolution=math.exp(g) if np.isfinite(g) else float("nan"),
        verdict=verdict,
        converged=bool(converged),
        spread=float(spread),
        runs=runs,
        peak_deflection=base.peak_deflection,
        peak_deflection_ratio=base.peak_deflection_ratio,
        peak_compression_ratio=base.peak_compression_ratio,
        axial_force_deviation=base.axial_force_deviation,
        wall_time=time.perf_counter() - t0,
        status=status,
    )


def _convergence_runs(mech: Mechanism, speed: float, cfg: RunSettings, check_convergence: bool, max_refinements: int):
    """The runs of the study, {name: GrowthRun}, the finest successful one, and how much the last
    step halving moved the growth per revolution (NaN without one)."""
    steps = cfg.steps_per_revolution or default_steps(mech, speed, cfg.elements_per_link, cfg.phi2, cfg.beam)
    runs = {"base": run_growth(mech, speed, cfg, steps_per_revolution=steps)}
    best, step_moved = runs["base"], float("nan")
    if check_convergence and not best.failed:
        for level in range(1, max_refinements + 1):
            name = "half_step" if level == 1 else f"step_over_{2**level}"
            finer = run_growth(mech, speed, cfg, steps_per_revolution=steps * 2**level)
            runs[name] = finer
            if finer.failed:
                break
            step_moved = abs(finer.growth_per_revolution - best.growth_per_revolution)
            best = finer
            if step_moved <= _tolerance(best.growth_per_revolution):
                break
        runs["perturbation_x100"] = run_growth(
            mech, speed, cfg, steps_per_revolution=steps, perturbation=100.0 * cfg.perturbation
        )
    return runs, best, step_moved


def _tolerance(growth: float) -> float:
    """The convergence tolerance of a growth per revolution: 5 %, or 0.01 near zero."""
    return max(0.05 * abs(growth), 0.01) if np.isfinite(growth) else float("nan")
