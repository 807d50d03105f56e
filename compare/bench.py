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
from fem_core.stability import Floquet, PeriodicSystem
from fem_core.stability.analysis import stability_analysis
from fem_core.stability.chart import default_window, stability_chart


def _median_time(func, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def run_benchmarks(repeats: int = 5) -> dict[str, float]:
    case1 = load_mechanism("case1")
    mesh2 = ReducedSystem(case1.with_mesh((2, 4, 4)))
    mesh3 = ReducedSystem(case1.with_mesh((10, 10, 10)))
    case3 = ReducedSystem(load_mechanism("case3"))
    case2 = ReducedSystem(load_mechanism("case2"))
    modal2 = modal_model(case2, 2)
    periodic2 = PeriodicSystem(modal2.lam, modal2.c, modal2.p, 16)
    speeds = np.linspace(30.0, 300.0, 50)
    floquet = Floquet()
    few = max(1, repeats // 2)
    return {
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
