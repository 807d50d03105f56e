"""The Floquet kernel: numba's compiled loop and numpy's batched products give the same
monodromy matrices to round-off, and the choice is checked."""

import numpy as np
import pytest

from fem_core.assembly import ReducedSystem
from fem_core.errors import FourbarInputError
from fem_core.mechanism import load_mechanism
from fem_core.modal import modal_model
from fem_core.stability import Floquet, PeriodicSystem
from fem_core.stability.kernel import kernel_name, numba_available, use_kernel

pytestmark = pytest.mark.skipif(not numba_available(), reason="numba is not installed")


@pytest.fixture(scope="module")
def case1():
    return ReducedSystem(load_mechanism("case1"))


@pytest.mark.parametrize("n_modes, n1", [(2, 16), (10, 64)])
def test_numba_and_numpy_give_the_same_monodromy(case1, n_modes, n1):
    # Measured: 4.4e-15 (2 modes) and 5.1e-14 (10 modes) relative to the largest entry; 1e-11 is
    # 200 times the larger. The speeds straddle stable and unstable ones (114.7, 195.7 rad/s grow
    # with 10 modes).
    periodic = PeriodicSystem.from_modal(modal_model(case1, n_modes), n1)
    speeds = [114.7, 150.0, 195.7]
    out = {}
    for kernel in ("numba", "numpy"):
        with use_kernel(kernel):
            assert kernel_name() == kernel
            out[kernel] = Floquet().monodromy(periodic, speeds, n_steps=256)
    scale = np.max(np.abs(out["numpy"]), axis=(1, 2))
    assert np.all(np.max(np.abs(out["numba"] - out["numpy"]), axis=(1, 2)) <= 1e-11 * scale)


def test_an_unknown_kernel_is_refused_by_name(monkeypatch):
    monkeypatch.setenv("FOURBAR_KERNEL", "fortran")
    with pytest.raises(FourbarInputError, match="FOURBAR_KERNEL = 'fortran': one of numba, numpy"):
        kernel_name()
    with pytest.raises(FourbarInputError, match="kernel = 'fortran'"):
        with use_kernel("fortran"):
            pass


@pytest.mark.parametrize("n_modes", [4, 8])
def test_the_thread_count_does_not_change_a_bit(monkeypatch, n_modes):
    # Speeds are split into chunks run on threads (docs/formulation.md section 9.1); each speed's
    # product is the same loop whatever the chunking, so 1, 2 and 3 threads give identical bits:
    # with the compiled products (4 modes, 8 x 8) and with BLAS's (8 modes, 16 x 16).
    from fem_core.assembly import ReducedSystem
    from fem_core.mechanism import load_mechanism
    from fem_core.modal import modal_model
    from fem_core.stability import Floquet, PeriodicSystem
    from fem_core.stability.kernel import THREADS_VAR

    periodic = PeriodicSystem.from_modal(modal_model(ReducedSystem(load_mechanism("case1")), n_modes, 256), 32)
    speeds = np.linspace(100.0, 200.0, 7)
    out = []
    for threads in ("1", "2", "3"):
        monkeypatch.setenv(THREADS_VAR, threads)
        out.append(Floquet().monodromy(periodic, speeds, n_steps=256))
    assert np.array_equal(out[0], out[1]) and np.array_equal(out[0], out[2])


def test_a_bad_thread_count_is_refused(monkeypatch):
    from fem_core.errors import FourbarInputError
    from fem_core.stability.kernel import THREADS_VAR, floquet_threads

    monkeypatch.setenv(THREADS_VAR, "zero")
    with pytest.raises(FourbarInputError, match="FOURBAR_FLOQUET_THREADS = 'zero'"):
        floquet_threads()
