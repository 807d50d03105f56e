"""The hot loop of Floquet: the product of a block of sixth-order Magnus / (3,3) Pade steps for
many speeds at once (docs/formulation.md section 9.1).

Two interchangeable implementations give the same numbers to round-off (a test holds them to
1e-11 relative of the product, 200 times the 5e-14 measured at 10 modes):

``numba`` (the default when numba imports)
    One compiled loop per speed over the steps: the Magnus exponent, the Pade step by Gaussian
    elimination with partial pivoting and the running product, in preallocated n x n scratch
    arrays. From 4 modes on (:data:`FUSED_MIN_SIZE`) the loop runs over the steps outside and
    the speeds inside and combines each step's Magnus quantities from its speed-independent
    parts and the speeds' weights itself (:func:`combined_products`: a step's parts are read
    once for all speeds of a batch); below it numpy combines them first. Small matrices (4 x 4
    at 2 modes, 20 x 20 at 10) are where numpy's per-call overhead and temporaries dominate.
    At 4 x 4 and 8 x 8 (:data:`CONSTANT_SIZES`) the loops are compiled again with the size a
    constant, and the combination is fused at 4 x 4 too: bit-identical, 1.3-2 times faster; at
    4 x 4 numba also inlines the helpers (:data:`INLINED_SIZES`, 1.56 times faster again).
    From :data:`BLAS_MIN_SIZE` on the products are BLAS's dgemm called from the loop (numba's
    ``np.dot``).
``numpy``
    The same formulas on stacks of matrices (:mod:`.magnus`), then a balanced tree of batched
    products. No compiler needed.

``FOURBAR_KERNEL=numpy`` (or ``numba``) chooses; :func:`kernel_name` says which is in use.

Speeds are independent, so a batch of them is split into chunks run on a few threads
(:func:`parallel_map`; the numba loop releases the GIL, numpy's batched products do too). Every
speed's product is computed by the same loop whatever the chunking, so the numbers do not depend
on the thread count (a test holds them bit-identical). ``FOURBAR_FLOQUET_THREADS`` sets the count
(default: the CPUs this process may use, at most 4); worker processes of a sweep set it to 1, as
they do BLAS's, so that a pool never runs more threads than cores.
Weak spot: the first calls in a fresh installation compile the loops (about 14 s of CPU on a
quiet machine for the generic ones and those of the constant sizes, 5 s of it the inlining at
4 x 4, :data:`INLINED_SIZES`; then cached on disk beside this module).
"""

from __future__ import annotations

import os
import threading
import types
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager

import numpy as np

from ..errors import FourbarInputError
from .magnus import magnus_steps

ENV_VAR = "FOURBAR_KERNEL"
KERNELS = ("numba", "numpy")
THREADS_VAR = "FOURBAR_FLOQUET_THREADS"
MAX_DEFAULT_THREADS = 4

try:  # numba is a dependency, but a platform without its wheels still has the numpy path
    from numba import njit
except ImportError:  # pragma: no cover - exercised only where numba is missing
    njit = None


_override: str | None = None


@contextmanager
def use_kernel(name: str | None):
    """Within the block, :func:`block_products` uses ``name`` (None: as configured)."""
    global _override
    if name is not None and name not in KERNELS:
        raise FourbarInputError(f"kernel = {name!r}: one of {', '.join(KERNELS)}")
    previous, _override = _override, name
    try:
        yield
    finally:
        _override = previous


def kernel_name() -> str:
    """The kernel in use: :func:`use_kernel`'s, else ``FOURBAR_KERNEL`` if set, else numba when
    it imports."""
    wanted = _override or os.environ.get(ENV_VAR, "").strip().lower()
    if wanted and wanted not in KERNELS:
        raise FourbarInputError(f"{ENV_VAR} = {wanted!r}: one of {', '.join(KERNELS)}")
    if wanted == "numba" and njit is None:
        raise FourbarInputError(f"{ENV_VAR} = 'numba': numba is not installed")
    return wanted or ("numba" if njit is not None else "numpy")


def numba_available() -> bool:
    return njit is not None


def floquet_threads() -> int:
    """Threads for the independent speeds of one integration (module docstring)."""
    text = os.environ.get(THREADS_VAR, "").strip()
    if text:
        try:
            count = int(text)
        except ValueError:
            count = 0
        if count < 1:
            raise FourbarInputError(f"{THREADS_VAR} = {text!r}: a whole number of threads, at least 1")
        return count
    try:
        available = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        available = os.cpu_count() or 1
    return max(1, min(MAX_DEFAULT_THREADS, available))


_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_pool_lock = threading.Lock()


def _forget_pool() -> None:  # a forked child has none of its parent's threads
    global _pool, _pool_size
    _pool, _pool_size = None, 0


os.register_at_fork(after_in_child=_forget_pool)


def parallel_map(func, items: list) -> list:
    """``[func(item) for item in items]``, on :func:`floquet_threads` threads when there are
    several items (in order; an exception is raised as in the serial loop)."""
    global _pool, _pool_size
    threads = min(floquet_threads(), len(items))
    if threads <= 1:
        return [func(item) for item in items]
    with _pool_lock:
        if _pool is None or _pool_size < threads:
            if _pool is not None:
                _pool.shutdown(wait=False)
            _pool, _pool_size = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="floquet"), threads
        pool = _pool
    return list(pool.map(func, items))


def block_products(alphas: np.ndarray, kernel: str | None = None) -> np.ndarray:
    """E_(K-1) ... E_1 E_0 for each speed: ``alphas`` (S, 3, K, m, m) holds the Magnus
    quantities a1, a2, a3 of K steps; returns (S, m, m)."""
    if (kernel or kernel_name()) == "numba":
        m = alphas.shape[-1]
        return _compiled(m)["_products_loop"](np.ascontiguousarray(alphas, dtype=np.float64), m >= BLAS_MIN_SIZE)
    return _numpy_products(alphas)


def combined_products(parts: np.ndarray, coef: np.ndarray, kernel: str | None = None) -> np.ndarray:
    """:func:`block_products` of the steps whose Magnus quantities are a_q of step k =
    sum_p coef[s, p] parts[p, q, k] (``parts`` (P, 3, K, m, m), ``coef`` (S, P): the parts that
    do not depend on the speed and each speed's weights). From :data:`FUSED_MIN_SIZE` on, numba
    combines them inside its loop, step by step for all speeds, so that a step's parts are read
    from memory once per batch, not once per speed (numpy's combination beforehand read all of
    them for every speed: at 10 modes 10 of the 24 us per step and speed); the same operations
    in the same order, so the same bits. Below it numpy's vectorised combination is cheaper, except
    at the :data:`CONSTANT_SIZES`, whose fused loop is compiled for its size."""
    n_parts, _, n_steps, m, _ = parts.shape
    if (kernel or kernel_name()) == "numba" and (m >= FUSED_MIN_SIZE or m in CONSTANT_SIZES):
        parts = np.ascontiguousarray(parts, dtype=np.float64)
        return _compiled(m)["_combined_loop"](parts, np.ascontiguousarray(coef, dtype=np.float64), m >= BLAS_MIN_SIZE)
    # a fixed sum over the parts, not a matrix product: BLAS would pick another kernel (and
    # another rounding) for a batch of one speed, and a speed's bits would depend on its batch
    flat = parts.reshape(n_parts, -1)
    alphas = coef[:, :1] * flat[0]
    for k in range(1, n_parts):
        alphas += coef[:, k : k + 1] * flat[k]
    return block_products(alphas.reshape(coef.shape[0], 3, n_steps, m, m), kernel)


def _numpy_products(alphas: np.ndarray) -> np.ndarray:
    s, _, _, m, _ = alphas.shape
    steps = magnus_steps(alphas[:, 0], alphas[:, 1], alphas[:, 2])
    eye = np.eye(m)
    while steps.shape[1] > 1:  # a balanced tree of batched products
        if steps.shape[1] % 2:
            steps = np.concatenate([steps, np.broadcast_to(eye, (s, 1, m, m))], axis=1)
        steps = steps[:, 1::2] @ steps[:, 0::2]
    return steps[:, 0]


#: The matrix size the loops below are compiled for: 0, any (read from the arrays' shapes); the
#: copies of :data:`CONSTANT_SIZES` are compiled with it a constant (:func:`_compile_for_size`).
_SIZE = 0

#: Matrix sizes (2n) with loops of their own, compiled with the size a constant, which lets numba
#: unroll and vectorise the loops over it. Measured on the fused loop (256-512 speeds x 128 steps,
#: against the generic path of the same size): 1.5-2.0 times faster at 4 x 4 (2 modes), 1.3 at
#: 8 x 8 (4 modes), 1.05 at 12 x 12 (not kept); the same bits (a test holds them identical).
CONSTANT_SIZES = (4, 8)

#: Sizes whose helpers numba inlines into the loops (its own inlining, before LLVM, which left
#: the calls in): 1.56 times faster at 4 x 4 (2 modes: 0.48 against 0.75 us per speed-step,
#: single-threaded), 1.06 at 8 x 8, 1.17 at 12 x 12, 1.05 at 20 x 20; the same bits. Only 4 x 4
#: is kept: inlining everywhere tripled a test compile of the loops at 4, 6, 8 and 20 (7 -> 24 s
#: of CPU; at 4 x 4 alone 13 s); the package's whole first compile takes 14.0 s against 8.6 s.
INLINED_SIZES = (4,)

#: Systems of at least this size (2n, at 4 modes and more) have their Magnus parts combined inside
#: the numba loop (:func:`combined_products`); at 2 modes the generic loop's scalar combination
#: cost more than numpy's vectorised one (the case-3 pipeline 1.68 against 1.51 s, back to back),
#: the loop compiled for 4 x 4 (:data:`CONSTANT_SIZES`) less, so it is fused there too.
FUSED_MIN_SIZE = 8

#: Matrices of at least this size (2n, at 8 modes and more) are multiplied by BLAS's dgemm, called
#: from the compiled loop; smaller ones by the loop below, which at 4 x 4 costs a third of the
#: call. Measured single-threaded: 20 x 20 1.7 against 2.6 us, 28 x 28 3.5 against 6.2 us.
BLAS_MIN_SIZE = 16


def _product(a, b, out):
    """out = a @ b for small square matrices (loop order i, k, j: unit stride in b and out)."""
    n = _SIZE if _SIZE else a.shape[0]
    for i in range(n):
        for j in range(n):
            out[i, j] = 0.0
        for k in range(n):
            aik = a[i, k]
            for j in range(n):
                out[i, j] += aik * b[k, j]


def _mul(a, b, out, blas):
    """out = a @ b: BLAS (numba's np.dot, scipy's dgemm; cacheable, unlike a ctypes pointer)
    from :data:`BLAS_MIN_SIZE` on, the loop below it."""
    if blas:
        np.dot(a, b, out)
    else:
        _product(a, b, out)


def _commutator(a, b, out, scratch, blas):
    """out = a b - b a."""
    _mul(a, b, out, blas)
    _mul(b, a, scratch, blas)
    n = _SIZE if _SIZE else a.shape[0]
    for i in range(n):
        for j in range(n):
            out[i, j] -= scratch[i, j]


def _solve_in_place(a, b):
    """b = a^-1 b by Gaussian elimination with partial pivoting (a is overwritten)."""
    n = _SIZE if _SIZE else a.shape[0]
    m = _SIZE if _SIZE else b.shape[1]  # square here (the Pade step)
    for c in range(n):
        p = c
        big = abs(a[c, c])
        for r in range(c + 1, n):
            if abs(a[r, c]) > big:
                big = abs(a[r, c])
                p = r
        if p != c:
            for j in range(n):
                a[c, j], a[p, j] = a[p, j], a[c, j]
            for j in range(m):
                b[c, j], b[p, j] = b[p, j], b[c, j]
        inv = 1.0 / a[c, c]
        for r in range(c + 1, n):
            f = a[r, c] * inv
            if f != 0.0:
                for j in range(c + 1, n):
                    a[r, j] -= f * a[c, j]
                for j in range(m):
                    b[r, j] -= f * b[c, j]
    for c in range(n - 1, -1, -1):  # by rows (unit stride in b); per entry the same operations
        for k in range(c + 1, n):
            f = a[c, k]
            for j in range(m):
                b[c, j] -= f * b[k, j]
        inv = 1.0 / a[c, c]
        for j in range(m):
            b[c, j] *= inv


def _pade_step(a1, a2, a3, work, step, blas):
    """step = r(Omega(a1, a2, a3)) (the formulas of :mod:`.magnus`); ``work`` (6, m, m) scratch."""
    n = _SIZE if _SIZE else a1.shape[0]
    c12, inner, t1, t2, omega, omega2 = work[0], work[1], work[2], work[3], work[4], work[5]
    _commutator(a1, a2, c12, t2, blas)
    for i in range(n):
        for j in range(n):
            inner[i, j] = 2.0 * a3[i, j] + c12[i, j]
    _commutator(a1, inner, t1, t2, blas)
    for i in range(n):
        for j in range(n):
            inner[i, j] = -20.0 * a1[i, j] - a3[i, j] + c12[i, j]  # X
            omega2[i, j] = a2[i, j] - t1[i, j] / 60.0  # Y
    _commutator(inner, omega2, t1, t2, blas)
    for i in range(n):
        for j in range(n):
            omega[i, j] = a1[i, j] + a3[i, j] / 12.0 + t1[i, j] / 240.0
    _mul(omega, omega, omega2, blas)
    _mul(omega2, omega, t1, blas)
    for i in range(n):
        for j in range(n):
            even = omega2[i, j] / 10.0 + (1.0 if i == j else 0.0)
            odd = t1[i, j] / 120.0 + 0.5 * omega[i, j]
            t2[i, j] = even - odd
            step[i, j] = even + odd
    _solve_in_place(t2, step)


def _products_loop(alphas, blas):
    s_count, _, k_count, shape_n, _ = alphas.shape
    n = _SIZE if _SIZE else shape_n
    out = np.empty((s_count, n, n))
    work = np.empty((6, n, n))
    step = np.empty((n, n))
    running = np.empty((n, n))
    scratch = np.empty((n, n))
    for s in range(s_count):
        for i in range(n):
            for j in range(n):
                running[i, j] = 1.0 if i == j else 0.0
        for k in range(k_count):
            _pade_step(alphas[s, 0, k], alphas[s, 1, k], alphas[s, 2, k], work, step, blas)
            _mul(step, running, scratch, blas)
            running[:, :] = scratch
        out[s] = running
    return out


def _combined_loop(parts, coef, blas):
    """:func:`_products_loop` with the Magnus quantities combined here (:func:`combined_products`),
    steps outside and speeds inside; each speed's numbers as there."""
    n_parts, _, k_count, shape_n, _ = parts.shape
    n = _SIZE if _SIZE else shape_n
    s_count = coef.shape[0]
    out = np.empty((s_count, n, n))  # the running products
    for s in range(s_count):
        for i in range(n):
            for j in range(n):
                out[s, i, j] = 1.0 if i == j else 0.0
    alphas = np.empty((3, n, n))
    work = np.empty((6, n, n))
    step = np.empty((n, n))
    scratch = np.empty((n, n))
    for k in range(k_count):
        for s in range(s_count):
            for q in range(3):  # numpy's order: the first part's product, then each further one added
                for i in range(n):
                    for j in range(n):
                        value = coef[s, 0] * parts[0, q, k, i, j]
                        for p in range(1, n_parts):
                            value += coef[s, p] * parts[p, q, k, i, j]
                        alphas[q, i, j] = value
            _pade_step(alphas[0], alphas[1], alphas[2], work, step, blas)
            running = out[s]
            _mul(step, running, scratch, blas)
            running[:, :] = scratch
    return out


#: The functions of the compiled loop, helpers before their callers (the loops, which release the GIL).
_HELPERS = ("_product", "_mul", "_commutator", "_solve_in_place", "_pade_step")
_LOOPS = ("_products_loop", "_combined_loop")


def _compile_for_size(size: int) -> dict:
    """The loop's functions compiled with the matrix size ``size`` (0: any), by name: each a copy
    of the function above whose globals say ``_SIZE = size`` and name the copies of its helpers
    (this module's own names stay the Python functions). A copy's qualified name carries the
    size, so that numba's disk cache keeps the variants apart."""
    namespace = dict(globals(), _SIZE=size)
    for name in _HELPERS + _LOOPS:
        py = globals()[name]
        copy = types.FunctionType(py.__code__, namespace, py.__name__, py.__defaults__, py.__closure__)
        copy.__qualname__ = py.__qualname__ if size == 0 else f"{py.__qualname__}_size{size}"
        loop = name in _LOOPS
        inline = "always" if size in INLINED_SIZES and not loop else "never"
        namespace[name] = njit(cache=True, error_model="numpy", nogil=loop, inline=inline)(copy)
    return {name: namespace[name] for name in _HELPERS + _LOOPS}


#: The compiled loops by matrix size: 0, the generic ones, and each of :data:`CONSTANT_SIZES`.
_COMPILED = {size: _compile_for_size(size) for size in (0, *CONSTANT_SIZES)} if njit is not None else {}


def _compiled(m: int) -> dict:
    """The compiled functions for m x m matrices: their own where the size is constant, else the generic ones."""
    if not _COMPILED:
        raise FourbarInputError(f"{ENV_VAR} = 'numba': numba is not installed")
    return _COMPILED.get(m, _COMPILED[0])
