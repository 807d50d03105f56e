"""``fourbar bench``: wall-clock figures of the expensive stages (median of repeats).

Timings on a shared machine are noisy: compare ratios measured in one run, not absolute
seconds across runs. Each benchmark builds its model outside the timed region.
"""

from __future__ import annotations

import statistics
import time

from fem_core.assembly import ReducedSystem
from fem_core.eigen import eigen_sweep
from fem_core.mechanism import load_mechanism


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
    return {
        "eigen_sweep_mesh2_s": _median_time(lambda: eigen_sweep(mesh2, 1024, 10), repeats),
        "eigen_sweep_mesh3_s": _median_time(lambda: eigen_sweep(mesh3, 1024, 10), max(1, repeats // 2)),
    }
