"""``fourbar bench``: wall-clock figures of the expensive stages (median of repeats).

Timings on a shared machine are noisy: compare ratios measured in one run, not absolute
seconds across runs. Each benchmark builds its model outside the timed region.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from fem_core.assembly import ReducedSystem
from fem_core.eigen import eigen_sweep
from fem_core.mechanism import load_mechanism
from fem_core.modal import modal_model
from fem_core.stability import Floquet
from fem_core.stability.analysis import stability_analysis
from fem_core.stability.chart import default_window, stability_chart


def _median_time(func, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


#: Exudyn benchmark speeds: case 1 inside its unstable range around 119.5 rad/s (217 steps per
#: revolution by the default rule), and a converged growth rate at the midpoint of case 1's
#: unstable range 169-193 rad/s (paper method) and at case 4's stable gap around 98.4 rad/s.
EXUDYN_SPEED = 119.5
EXUDYN_UNSTABLE = ("case1", 181.2)
EXUDYN_STABLE = ("case4", 98.4)


def exudyn_benchmarks(revolutions: int = 4) -> dict[str, float]:
    """Exudyn figures: seconds per revolution (linear-stability mode, two copies, case 1, 8 ANCF
    elements per link; the difference of a 2R- and an R-revolution run over R, so that building
    the model is left out) and the wall time of converged growth rates (with the convergence
    study: step halvings and the 100 x perturbation)."""
    from exudyn_models.growth import default_steps, growth_rate, run_growth

    case1 = load_mechanism("case1")
    fixed = dict(revolutions=revolutions, max_revolutions=revolutions, transient=0)
    t_short = _median_time(lambda: run_growth(case1, EXUDYN_SPEED, **fixed), 1)
    fixed.update(revolutions=2 * revolutions, max_revolutions=2 * revolutions)
    t_long = _median_time(lambda: run_growth(case1, EXUDYN_SPEED, **fixed), 1)
    steps = default_steps(case1, EXUDYN_SPEED)
    per_rev = (t_long - t_short) / revolutions
    out = {
        "exudyn_seconds_per_revolution": per_rev,
        "exudyn_steps_per_revolution": float(steps),
        "exudyn_ms_per_step": 1e3 * per_rev / steps,
    }
    for key, (case, speed) in (
        ("exudyn_growth_rate_s", EXUDYN_UNSTABLE),
        ("exudyn_growth_rate_stable_s", EXUDYN_STABLE),
    ):
        mech = load_mechanism(case)
        out[key] = _median_time(lambda mech=mech, speed=speed: growth_rate(mech, speed), 1)
    return out


def run_benchmarks(repeats: int = 5, exudyn: bool = True) -> dict[str, float]:
    case1 = load_mechanism("case1")
    mesh2 = ReducedSystem(case1.with_mesh((2, 4, 4)))
    mesh3 = ReducedSystem(case1.with_mesh((10, 10, 10)))
    case3 = ReducedSystem(load_mechanism("case3"))
    case2 = ReducedSystem(load_mechanism("case2"))
    modal2 = modal_model(case2, 2)
    periodic2 = modal2.periodic_system(16)
    speeds = np.linspace(30.0, 300.0, 50)
    floquet = Floquet()
    few = max(1, repeats // 2)
    figures = {
        "eigen_sweep_mesh2_s": _median_time(lambda: eigen_sweep(mesh2, 1024, 10), repeats),
        "eigen_sweep_mesh3_s": _median_time(lambda: eigen_sweep(mesh3, 1024, 10), few),
        # whole pipeline: sweep, derivatives, FFT, HB both periods with the filter, Floquet
        # classification of every interval
        "critical_speeds_case3_s": _median_time(lambda: stability_analysis(case3), few),
        "chart_case2_s": _median_time(
            lambda: stability_chart(periodic2, default_window(periodic2.lam), np.linspace(0, 1, 101)), few
        ),
        "floquet_2mode_per_speed_ms": 1e3
        * _median_time(lambda: floquet.monodromy(periodic2, speeds), few)
        / speeds.size,
    }
    if exudyn:
        figures.update(exudyn_benchmarks())
    return figures
