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


def test_without_numba_the_numba_kernel_is_refused_and_numpy_is_the_default(monkeypatch):
    # Where numba does not import, _COMPILED is empty: asking for the numba kernel is one clear
    # error (not a NameError or a crash inside the loop), and the default is the numpy path.
    from fem_core.stability import kernel

    monkeypatch.setattr(kernel, "_COMPILED", {})
    monkeypatch.setattr(kernel, "njit", None)
    monkeypatch.delenv("FOURBAR_KERNEL", raising=False)
    alphas = np.zeros((1, 3, 2, 4, 4))
    with pytest.raises(FourbarInputError, match="numba is not installed"):
        kernel.block_products(alphas, "numba")
    with pytest.raises(FourbarInputError, match="numba is not installed"):
        kernel.combined_products(np.zeros((4, 3, 2, 4, 4)), np.ones((1, 4)), "numba")
    assert kernel_name() == "numpy"
    assert np.array_equal(kernel.block_products(alphas), np.broadcast_to(np.eye(4), (1, 4, 4)))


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


@pytest.mark.parametrize("n_modes, damped", [(2, False), (4, False), (5, True), (10, False)])
def test_the_combination_inside_the_loop_gives_the_bits_of_the_combination_beforehand(case1, n_modes, damped):
    # numba combines a step's Magnus parts with each speed's weights inside its loop
    # (kernel.combined_products, from 4 modes on, and at 2 modes in the loop compiled for 4 x 4);
    # numpy's combination of the whole block first,
    # then the same loop, must give identical bits: the same operations in the same order (4
    # parts, or 5 with a damping term; the 20 x 20 products through BLAS).
    from fem_core.stability.kernel import block_products, combined_products

    periodic = PeriodicSystem.from_modal(modal_model(case1, n_modes), 32)
    parts = Floquet()._step_parts(periodic, 128, ("ratio",) if damped else ())
    speeds = np.linspace(110.0, 200.0, 5)
    coef = np.column_stack(
        [np.ones(5), np.linspace(0.8, 1.2, 5), np.linspace(0.8, 1.2, 5) ** 2, 1.0 / speeds**2]
        + ([0.01 / speeds] if damped else [])
    )
    flat = parts.reshape(parts.shape[0], -1)
    alphas = coef[:, :1] * flat[0]
    for k in range(1, parts.shape[0]):
        alphas += coef[:, k : k + 1] * flat[k]
    m = 2 * n_modes
    before = block_products(alphas.reshape(5, 3, 128, m, m), "numba")
    assert np.array_equal(combined_products(parts, coef, "numba"), before)


@pytest.mark.parametrize("n_modes", [2, 4])
def test_the_loops_compiled_for_a_size_give_the_generic_loops_bits(case1, n_modes):
    # At 4 x 4 and 8 x 8 (kernel.CONSTANT_SIZES) the loops are compiled again with the size a
    # constant (1.3-2 times faster). The same operations in the same order: identical bits to the
    # loops compiled for any size, the fused and the pre-combined one alike, on a real system
    # (case 1's Magnus parts, speeds straddling stable and unstable ones).
    from fem_core.stability import kernel

    periodic = PeriodicSystem.from_modal(modal_model(case1, n_modes), 16)
    parts = Floquet()._step_parts(periodic, 128)
    speeds = np.array([114.7, 150.0, 195.7])
    coef = np.column_stack([np.ones(3), np.linspace(0.8, 1.2, 3), np.linspace(0.8, 1.2, 3) ** 2, 1.0 / speeds**2])
    m = 2 * n_modes
    assert m in kernel.CONSTANT_SIZES
    sized, generic_loops = kernel._compiled(m), kernel._COMPILED[0]
    assert sized is kernel._COMPILED[m] and sized is not generic_loops  # the size has loops of its own
    generic = generic_loops["_combined_loop"](parts, coef, False)
    assert np.array_equal(kernel.combined_products(parts, coef, "numba"), generic)
    alphas = np.einsum("sp,pqkij->sqkij", coef, parts)
    assert np.array_equal(kernel.block_products(alphas, "numba"), generic_loops["_products_loop"](alphas, False))
    assert not np.allclose(generic[0], np.eye(m))  # a real product, not the identity
