"""``fourbar bench``: wall-clock figures of the expensive stages (median of repeats).

Timings on a shared machine are noisy: compare ratios measured in one run, not absolute
seconds across runs. Each benchmark builds its model outside the timed region.

Every fem_core figure is timed under both BLAS settings in the same run (issue "Speed on a
shared machine"): single-threaded, what the entry points apply by default
(:mod:`fem_core.threads`), and BLAS's own default thread count (the limit lifted with
``blas_threads(None)``). The two alternate repeat by repeat after one untimed warm-up run, so
that both see the same load; ``ratio`` is default / single-threaded (above 1: the limit helps).
"""

from __future__ import annotations

import statistics
import time
import timeit

import numpy as np

from fem_core.assembly import ReducedSystem
from fem_core.eigen import eigen_sweep
from fem_core.mechanism import load_mechanism
from fem_core.modal import modal_model
from fem_core.response import forced_response, response_model
from fem_core.response_stability import response_stability
from fem_core.settings import PAPER, REFERENCE, ModelSettings
from fem_core.stability import Floquet, PeriodicSystem
from fem_core.stability.analysis import stability_analysis
from fem_core.stability.chart import default_window, stability_chart
from fem_core.stability.damping import suppression_thresholds
from fem_core.threads import blas_threads, current_blas_threads, single_threaded_blas

#: the two settings: label -> limit passed to blas_threads (None: BLAS's own default)
SETTINGS = {"single": 1, "default": None}


def _median_time(func, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _timed(func) -> float:
    t0 = time.perf_counter()
    func()
    return time.perf_counter() - t0


def _median_times_both(func, repeats: int, scale: float = 1.0) -> dict[str, float]:
    """Median seconds (times ``scale``) of ``func`` under each BLAS setting, alternating."""
    with blas_threads(1):
        func()  # warm-up, untimed (first-call costs and caches stay out of both columns)
    times = {label: [] for label in SETTINGS}
    for _ in range(repeats):
        for label, limit in SETTINGS.items():
            with blas_threads(limit):
                times[label].append(_timed(func))
    out = {label: scale * statistics.median(t) for label, t in times.items()}
    out["ratio"] = out["default"] / out["single"]
    return out


def blas_thread_counts() -> dict[str, int]:
    """BLAS threads inside an entry point under each setting (max over the loaded libraries)."""
    counts = {}
    for label, limit in SETTINGS.items():
        with blas_threads(limit), single_threaded_blas:
            counts[label] = max(current_blas_threads(), default=0)
    return counts


def limit_overhead_us(number: int = 2000) -> float:
    """Microseconds to enter and leave the outermost single_threaded_blas once."""

    def enter():
        with single_threaded_blas:
            pass

    with blas_threads(1):
        return 1e6 * timeit.timeit(enter, number=number) / number


#: Exudyn benchmark speeds: case 1 inside its unstable range around 119.5 rad/s (217 steps per
#: revolution by the default rule), and a converged growth rate at the midpoint of case 1's
#: unstable range 169-193 rad/s (paper method) and at case 4's stable gap around 98.4 rad/s.
EXUDYN_SPEED = 119.5
EXUDYN_UNSTABLE = ("case1", 181.2)
EXUDYN_STABLE = ("case4", 98.4)


def exudyn_benchmarks(revolutions: int = 4, repeats: int = 3) -> dict[str, float]:
    """Exudyn figures: seconds per revolution (linear-stability mode, two copies, case 1, 8 ANCF
    elements per link; the difference of the median 2R- and R-revolution runs over R, so that
    building the model is left out, after an untimed run: a single pair's difference moved by
    up to 2 times with the first call's costs) and the wall time of converged growth rates (with
    the convergence study: step halvings and the 100 x perturbation), and of the Exudyn model's
    Floquet multipliers at the same speeds (with their step halving), with the ratio of the two."""
    from exudyn_models.growth import default_steps, growth_rate, run_growth
    from exudyn_models.multipliers import exudyn_multipliers

    case1 = load_mechanism("case1")

    def run(count: int) -> None:
        run_growth(case1, EXUDYN_SPEED, revolutions=count, max_revolutions=count, transient=0)

    run(revolutions)  # warm-up, untimed
    short, long = [], []
    for _ in range(repeats):  # alternating, so that both see the same load
        short.append(_timed(lambda: run(revolutions)))
        long.append(_timed(lambda: run(2 * revolutions)))
    steps = default_steps(case1, EXUDYN_SPEED)
    per_rev = (statistics.median(long) - statistics.median(short)) / revolutions
    out = {
        "exudyn_seconds_per_revolution": per_rev,
        "exudyn_steps_per_revolution": float(steps),
        "exudyn_ms_per_step": 1e3 * per_rev / steps,
    }
    for label, (case, speed) in (("", EXUDYN_UNSTABLE), ("_stable", EXUDYN_STABLE)):
        mech = load_mechanism(case)
        growth = _median_time(lambda mech=mech, speed=speed: growth_rate(mech, speed), 1)
        multipliers = _median_time(lambda mech=mech, speed=speed: exudyn_multipliers(mech, speed), 1)
        out[f"exudyn_growth_rate{label}_s"] = growth
        out[f"exudyn_multipliers{label}_s"] = multipliers
        out[f"exudyn_multipliers{label}_over_growth_rate"] = multipliers / growth
    return out


#: Forced-response benchmark: 200 speeds over case 1's first resonances and unstable ranges.
RESPONSE_SPEEDS = np.linspace(5.0, 300.0, 200)


def response_benchmarks(system: ReducedSystem, repeats: int) -> dict[str, object]:
    """The forced response at :data:`RESPONSE_SPEEDS` with 2 and 10 modes (the modal model, the
    harmonic balance with H = 32 and every flexible link's peaks: what ``fourbar response``
    computes), and the Floquet verdict on the periodic solution at the same speeds."""
    out = {}
    for modes in (2, 10):
        out[f"forced_response_200_speeds_{modes}_modes_s"] = _median_times_both(
            lambda modes=modes: forced_response(response_model(system, ModelSettings(modes=modes)), RESPONSE_SPEEDS),
            repeats,
        )
        model = response_model(system, ModelSettings(modes=modes))
        out[f"response_verdicts_200_speeds_{modes}_modes_s"] = _median_times_both(
            lambda model=model: response_stability(model, RESPONSE_SPEEDS), repeats
        )
    return out


def design_map_benchmark(workers: int = 2) -> float:
    """Seconds (one run) of the issue's design map: the steel crank-rocker over 41 coupler
    thicknesses (2-8 mm) x 400 speeds (10-600 rad/s), 2 modes, 1 % modal damping, each design's
    forced response included, on ``workers`` processes (each single-threaded)."""
    from compare.design_map import design_maps
    from compare.sweep import make_executor
    from fem_core.design import MapSettings

    mech = load_mechanism("steel-crank-rocker")
    executor = make_executor(workers)
    try:
        t0 = time.perf_counter()
        design_maps(
            mech,
            [("coupler.thickness", np.linspace(2e-3, 8e-3, 41))],
            np.linspace(10.0, 600.0, 400),
            MapSettings(damping_ratio=0.01),
            executor,
        )
        return time.perf_counter() - t0
    finally:
        executor.close()


def converged_benchmarks() -> dict[str, float]:
    """Once each (tens of seconds): the converged-default ``critical-speeds`` of case 1 over
    100-200 rad/s (model sequence, then harmonic balance and the scan with the chosen model),
    and the 10-mode, N1 = 64 analysis of the steel crank-rocker over 160-260 rad/s."""
    import subprocess
    import sys

    steel = ReducedSystem(load_mechanism("steel-crank-rocker"))
    t0 = time.perf_counter()
    # the command as a user runs it (interpreter start included, about 1 s), in its own process
    # so that this module does not import the CLI that imports it
    command = [sys.executable, "-m", "compare.cli", "critical-speeds", "case1", "--speed-range", "100:200", "--json"]
    subprocess.run(command, check=True, capture_output=True)
    t1 = time.perf_counter()
    stability_analysis(steel, REFERENCE, speed_range=(160.0, 260.0))  # 10 modes, N1 = 64
    t2 = time.perf_counter()
    return {"critical_speeds_case1_converged_100_200_s": t1 - t0, "steel_10_modes_160_260_s": t2 - t1}


def run_benchmarks(repeats: int = 5, exudyn: bool = True, converged: bool = True) -> dict[str, object]:
    """Figures: ``blas_threads`` (threads in each setting), each fem_core figure as
    {"single", "default", "ratio"}, the limit's entry cost, and the Exudyn figures (one value)."""
    case1 = load_mechanism("case1")
    mesh2 = ReducedSystem(case1.with_mesh((2, 4, 4)))
    mesh3 = ReducedSystem(case1.with_mesh((10, 10, 10)))
    case3 = ReducedSystem(load_mechanism("case3"))
    case2 = ReducedSystem(load_mechanism("case2"))
    modal2 = modal_model(case2, 2)
    periodic2 = PeriodicSystem.from_modal(modal2, 16)
    speeds = np.linspace(30.0, 300.0, 50)
    floquet = Floquet()
    few = max(1, repeats // 2)
    # case 4's unstable ranges below 500 rad/s (the top one, unbounded from 249.8 rad/s, is scanned to 499.6)
    case4 = stability_analysis(ReducedSystem(load_mechanism("case4")), PAPER)
    case4_ranges = [iv for iv in case4.unstable_ranges if iv.lower < 500.0]
    figures: dict[str, object] = {"blas_threads": blas_thread_counts()}
    figures.update(
        {
            "eigen_sweep_mesh2_s": _median_times_both(lambda: eigen_sweep(mesh2, 1024, 10), repeats),
            "eigen_sweep_mesh3_s": _median_times_both(lambda: eigen_sweep(mesh3, 1024, 10), few),
            # whole pipeline: sweep, derivatives, FFT, HB both periods with the filter, Floquet
            # classification of every interval
            "critical_speeds_case3_s": _median_times_both(lambda: stability_analysis(case3, PAPER), few),
            "chart_case2_s": _median_times_both(
                lambda: stability_chart(periodic2, default_window(periodic2.lam), np.linspace(0, 1, 101)), few
            ),
            # the damping ratio that suppresses each range (the analysis built outside the timed region)
            "suppression_case4_below_500_s": _median_times_both(
                lambda: suppression_thresholds(case4.system, case4_ranges), few
            ),
            "floquet_2mode_per_speed_ms": _median_times_both(
                lambda: floquet.monodromy(periodic2, speeds), few, scale=1e3 / speeds.size
            ),
            "blas_limit_enter_exit_us": limit_overhead_us(),
        }
    )
    figures.update(response_benchmarks(mesh2, few))
    figures["design_map_41x400_2_workers_s"] = design_map_benchmark()
    if converged:
        figures.update(converged_benchmarks())
    if exudyn:
        figures.update(exudyn_benchmarks(repeats=repeats))
    return figures


def format_benchmarks(figures: dict[str, object]) -> str:
    """The figures as text: both BLAS settings side by side with their ratio."""
    threads = figures.get("blas_threads", {})
    lines = [
        f"BLAS threads: {threads.get('single', '?')} (single) against {threads.get('default', '?')} (default); "
        "ratio = default / single",
        f"{'figure':40s} {'single':>10s} {'default':>10s} {'ratio':>7s}",
    ]
    for key, value in figures.items():
        if key == "blas_threads":
            continue
        if isinstance(value, dict):
            lines.append(f"{key:40s} {value['single']:10.4f} {value['default']:10.4f} {value['ratio']:7.2f}")
        else:
            lines.append(f"{key:40s} {value:10.4f}")
    return "\n".join(lines)
