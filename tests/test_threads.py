"""Single-threaded BLAS at the numeric entry points (fem_core.threads): the limit is 1 inside each
entry point (read from within by a spy on a hot function), restored afterwards, the results do
not depend on it, and FOURBAR_BLAS_THREADS overrides it. No timings here (``fourbar bench``)."""

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

import fem_core.eigen
import fem_core.modal
from fem_core import threads
from fem_core.eigen import eigen_sweep, natural_frequencies
from fem_core.errors import FourbarInputError
from fem_core.modal import modal_model
from fem_core.stability import Floquet, HarmonicBalance, PeriodicSystem
from fem_core.stability.chart import stability_chart
from fem_core.stability.nodal import NodalFloquet
from fem_core.substructure import SubstructureSolver


def blas_threads_now() -> set[int]:
    return {lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"}


@pytest.fixture
def two_threads(monkeypatch):
    """BLAS at 2 threads outside the entry points (whatever the machine's default), so that a
    limit of 1 inside is visible; the environment variable at its default."""
    monkeypatch.delenv(threads.ENV_VAR, raising=False)
    with threadpool_limits(limits=2, user_api="blas"):
        if blas_threads_now() != {2}:
            pytest.skip("the BLAS libraries here do not take 2 threads")
        yield


def spy(monkeypatch, owner, name, seen: list):
    """Replace ``owner.name`` by a wrapper that records the BLAS thread counts when called."""
    original = getattr(owner, name)

    def wrapper(*args, **kwargs):
        seen.append(blas_threads_now())
        return original(*args, **kwargs)

    monkeypatch.setattr(owner, name, wrapper)


@pytest.fixture(scope="module")
def periodic2(case1_mesh2):
    return PeriodicSystem.from_modal(modal_model(case1_mesh2, 2, n_fft=64), 8)


def test_each_entry_point_runs_its_hot_loop_single_threaded(monkeypatch, two_threads, case1_mesh2, periodic2):
    calls = {
        "natural_frequencies": (fem_core.eigen, "dense_solve", lambda: natural_frequencies(case1_mesh2, [0.0, 1.0], 4)),
        "eigen_sweep": (SubstructureSolver, "solve", lambda: eigen_sweep(case1_mesh2, 64, 4)),
        "modal_model": (fem_core.modal, "force_analysis", lambda: modal_model(case1_mesh2, 2, n_fft=64)),
        "Floquet.monodromy": (Floquet, "_batched", lambda: Floquet().monodromy(periodic2, [150.0], n_steps=64)),
        "HarmonicBalance.critical_speeds": (
            HarmonicBalance,
            "_solve",
            lambda: HarmonicBalance(8, 8).critical_speeds(periodic2),
        ),
        "stability_chart": (
            HarmonicBalance,
            "critical_speeds_only",
            lambda: stability_chart(periodic2, (100.0, 300.0), [0.0, 1.0], n_harmonics=8, floquet_steps=64),
        ),
        "HarmonicBalance.critical_speeds_only": (
            HarmonicBalance,
            "_eigen",
            lambda: HarmonicBalance(8, 8).critical_speeds_only(periodic2),
        ),
        "HarmonicBalance.stability (Hill)": (
            HarmonicBalance,
            "_hill_exponents",
            lambda: HarmonicBalance(8, 8).stability(periodic2, [150.0]),
        ),
        "NodalFloquet.monodromy": (
            NodalFloquet,
            "_generator_parts",
            lambda: NodalFloquet(case1_mesh2).monodromy(150.0, n_steps=16),
        ),
    }
    for name, (owner, hot, call) in calls.items():
        seen = []
        with monkeypatch.context() as m:
            spy(m, owner, hot, seen)
            call()
        assert seen, f"{name}: the spied function was not called"
        assert all(s == {1} for s in seen), f"{name}: BLAS threads inside {seen}"
        assert blas_threads_now() == {2}, f"{name}: the outer limit was not restored"


def test_results_do_not_depend_on_the_limit(two_threads, case1_mesh2, periodic2):
    single = eigen_sweep(case1_mesh2, 64, 6)
    omega1, _ = natural_frequencies(case1_mesh2, single.phi2, 6)
    mono1 = Floquet().monodromy(periodic2, [120.0, 200.0], n_steps=128)
    with threads.blas_threads(None):
        default = eigen_sweep(case1_mesh2, 64, 6)
        omega2, _ = natural_frequencies(case1_mesh2, single.phi2, 6)
        mono2 = Floquet().monodromy(periodic2, [120.0, 200.0], n_steps=128)
    np.testing.assert_allclose(single.omega, default.omega, rtol=1e-12, atol=0)
    np.testing.assert_allclose(omega1, omega2, rtol=1e-12, atol=0)
    np.testing.assert_allclose(mono1, mono2, rtol=0, atol=1e-12 * np.max(np.abs(mono1)))


def test_nested_entries_restore_once_and_exceptions_restore(two_threads):
    with threads.single_threaded_blas:
        with threads.single_threaded_blas:
            assert blas_threads_now() == {1}
        assert blas_threads_now() == {1}  # the inner exit leaves the outer limit alone
    assert blas_threads_now() == {2}

    @threads.single_threaded_blas
    def fails():
        assert blas_threads_now() == {1}
        raise RuntimeError("inside")

    with pytest.raises(RuntimeError, match="inside"):
        fails()
    assert blas_threads_now() == {2}
    assert fails.__name__ == "fails"


def test_environment_variable_sets_or_lifts_the_limit(monkeypatch, two_threads):
    with threadpool_limits(limits=1, user_api="blas"):
        monkeypatch.setenv(threads.ENV_VAR, "2")
        with threads.single_threaded_blas:
            assert blas_threads_now() == {2}  # N threads, even above the outer setting
        assert blas_threads_now() == {1}
    for lifted in ("0", "default", "none"):
        monkeypatch.setenv(threads.ENV_VAR, lifted)
        assert threads.configured_limit() is None
        with threads.single_threaded_blas:
            assert blas_threads_now() == {2}  # left as it was
    monkeypatch.setenv(threads.ENV_VAR, "1")
    with threads.single_threaded_blas:
        assert blas_threads_now() == {1}
    monkeypatch.setenv(threads.ENV_VAR, "two")
    with pytest.raises(FourbarInputError, match=threads.ENV_VAR):
        with threads.single_threaded_blas:
            pass
    assert blas_threads_now() == {2}
    with threads.blas_threads(1):  # the in-process override wins over the variable
        with threads.single_threaded_blas:
            assert blas_threads_now() == {1}
    monkeypatch.delenv(threads.ENV_VAR)
    assert threads.configured_limit() == 1
    with threads.blas_threads(None):
        assert threads.configured_limit() is None
        with threads.single_threaded_blas:
            assert blas_threads_now() == {2}
    assert threads.configured_limit() == 1


def test_bench_prints_both_settings_side_by_side():
    from compare.bench import format_benchmarks

    text = format_benchmarks(
        {
            "blas_threads": {"single": 1, "default": 2},
            "eigen_sweep_mesh3_s": {"single": 0.25, "default": 1.0, "ratio": 4.0},
            "blas_limit_enter_exit_us": 25.0,
        }
    )
    lines = text.splitlines()
    assert lines[0].startswith("BLAS threads: 1 (single) against 2 (default)")
    assert lines[1].split() == ["figure", "single", "default", "ratio"]
    assert lines[2].split() == ["eigen_sweep_mesh3_s", "0.2500", "1.0000", "4.00"]
    assert lines[3].split() == ["blas_limit_enter_exit_us", "25.0000"]


def test_a_fork_while_another_thread_holds_the_blas_limiter_does_not_hang_the_child():
    # The report hands out its sweep from a background thread while this process computes
    # under single_threaded_blas; a worker forked then inherited the limiter's lock held, and
    # hung for ever at its first single_threaded_blas (CI, 2026-12-18). The child must get a
    # lock of its own: here it enters and leaves a block within 10 s (it takes milliseconds).
    import os
    import threading
    import time

    from fem_core import threads

    held, release = threading.Event(), threading.Event()

    def hold():
        with threads._lock:
            held.set()
            release.wait()

    holder = threading.Thread(target=hold)
    holder.start()
    held.wait()
    pid = os.fork()
    if pid == 0:  # the child: only the forking thread exists here
        with threads.single_threaded_blas:
            pass
        os._exit(0)
    try:
        deadline, done = time.time() + 10, 0
        while time.time() < deadline and not done:
            done, status = os.waitpid(pid, os.WNOHANG)
            time.sleep(0.02)
        assert done and os.waitstatus_to_exitcode(status) == 0
    finally:
        if not done:
            os.kill(pid, 9)
            os.waitpid(pid, 0)
        release.set()
        holder.join()
