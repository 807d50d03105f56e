"""Single-threaded BLAS in the small-matrix hot loops.

The numerics run thousands of small dense products and solves (eigenproblems of a few dozen
DOFs per crank angle, 2n x 2n Magnus steps, Hill matrices of a few hundred rows). Multi-threaded
OpenBLAS only adds synchronisation to calls of that size, and when the machine has any other
load its threads wait for each other: measured on the project's 2-core machine with another
process busy, the 1024-angle eigen sweep of case 1 at mesh 10/10/10 took 1.35-6.8 s with
OpenBLAS's default 2 threads against 0.34 s single-threaded; the case 2 stability chart 20 s
against 5.2 s (``fourbar bench`` prints both settings side by side).

:data:`single_threaded_blas` limits the BLAS thread pools to one thread while a decorated entry
point (or a ``with single_threaded_blas:`` block) runs, and restores them afterwards. It is
applied at the top-level numeric entry points, not per small call: entering costs about 25 us
(a cached :class:`threadpoolctl.ThreadpoolController`; a fresh ``threadpool_limits`` scans the
loaded libraries, about 0.7 ms, as much as a whole 2-mode Floquet monodromy), and nested entries
(``modal_model`` calling ``eigen_sweep``, the chart calling both stability methods) cost a
counter increment.

Opting out: the environment variable ``FOURBAR_BLAS_THREADS`` sets the limit, read when the
outermost entry point is entered: a whole number N >= 1 (default 1), or ``0`` / ``default`` /
``none`` to leave the BLAS thread pools as they are (OpenBLAS's own default, or whatever
``OPENBLAS_NUM_THREADS`` or an outer ``threadpool_limits`` set). :func:`blas_threads` overrides
the variable inside a block (``fourbar bench`` uses ``blas_threads(None)`` to time the default).

The limit is process-wide (OpenBLAS has one thread count per library), so entries from several
Python threads share one limit, set by the first to enter and restored by the last to leave.
"""

from __future__ import annotations

import functools
import os
import threading
from contextlib import contextmanager

import scipy.linalg  # noqa: F401  (load SciPy's own OpenBLAS before the controller lists the libraries)
from threadpoolctl import ThreadpoolController

from .errors import FourbarInputError

ENV_VAR = "FOURBAR_BLAS_THREADS"
DEFAULT_LIMIT = 1

_UNSET = object()
_lock = threading.Lock()
_depth = 0
_limiter = None  # the active threadpoolctl limiter of the outermost entry, if it set one
_override = _UNSET  # set by blas_threads(); _UNSET: read the environment variable


def _after_fork_in_child() -> None:
    """A forked child has only the forking thread: a lock another thread held at the fork would
    stay held for ever in it (a sweep worker hung here). The child gets a fresh lock; the depth
    and limiter stay, since the forking thread may itself be inside a block it will leave."""
    global _lock
    _lock = threading.Lock()


os.register_at_fork(after_in_child=_after_fork_in_child)
_controller = None


def _blas_controller():
    """BLAS libraries loaded at first use (cached: listing them costs about 0.7 ms)."""
    global _controller
    if _controller is None:
        _controller = ThreadpoolController().select(user_api="blas")
    return _controller


def _parse(value) -> int | None:
    if value is None:
        return None
    if isinstance(value, str):
        text = value.strip().lower()
        if text in ("", "0", "default", "none"):
            return None
        try:
            value = int(text)
        except ValueError:
            raise FourbarInputError(
                f"{ENV_VAR} = {value!r}: must be a whole number of at least 1, or 0 / default / none"
            ) from None
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise FourbarInputError(f"BLAS threads = {value!r}: must be a whole number of at least 1, or None")
    return value or None


def configured_limit() -> int | None:
    """The BLAS thread limit the entry points apply (None: leave the thread pools as they are)."""
    if _override is not _UNSET:
        return _override
    return _parse(os.environ.get(ENV_VAR, str(DEFAULT_LIMIT)))


def current_blas_threads() -> list[int]:
    """Thread counts of the loaded BLAS libraries right now (for tests and ``fourbar bench``)."""
    return [lib.get_num_threads() for lib in _blas_controller().lib_controllers]


@contextmanager
def blas_threads(limit: int | None):
    """Within the block, entry points limit BLAS to ``limit`` threads (None: no limit), whatever
    ``FOURBAR_BLAS_THREADS`` says. Takes effect at the next outermost entry, not inside one."""
    global _override
    limit = _parse(limit)
    with _lock:
        saved, _override = _override, limit
    try:
        yield
    finally:
        with _lock:
            _override = saved


class _SingleThreadedBlas:
    """Decorator (``@single_threaded_blas``) and context manager (``with single_threaded_blas:``)."""

    def __enter__(self):
        global _depth, _limiter
        with _lock:
            _depth += 1
            if _depth == 1:
                try:
                    limit = configured_limit()
                    _limiter = None if limit is None else _blas_controller().limit(limits=limit)
                except BaseException:
                    _depth -= 1
                    raise
        return self

    def __exit__(self, *exc):
        global _depth, _limiter
        with _lock:
            _depth -= 1
            if _depth == 0 and _limiter is not None:
                limiter, _limiter = _limiter, None
                limiter.restore_original_limits()
        return False

    def __call__(self, func=None):
        if func is None:  # also usable as single_threaded_blas()
            return self

        @functools.wraps(func)
        def wrapper(*args, **kwargs):
            with self:
                return func(*args, **kwargs)

        return wrapper


single_threaded_blas = _SingleThreadedBlas()

__all__ = ["ENV_VAR", "blas_threads", "configured_limit", "current_blas_threads", "single_threaded_blas"]
