"""The dense eigensolver: the lowest eigenpairs of (K_r, M_r) at frozen configurations, one
factorisation per crank angle. The reference for :mod:`fem_core.substructure`, which falls back on
it, and the solver of :func:`fem_core.eigen.natural_frequencies` (docs/formulation.md sections
6.1 and 6.2).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.linalg.lapack

from .assembly import ReducedSystem
from .energy import modal_energies
from .errors import FourbarInputError

_ABSTOL = 2.0 * np.finfo(float).tiny


def dense_solve(system: ReducedSystem, phi2, n_modes: int):
    """Lowest ``n_modes`` eigenpairs of (K_r, M_r) at each angle (docs/formulation.md 6.2).

    The pencil is inverted: K_r = L L^T (Cholesky), and the *largest* eigenvalues mu = 1 / lambda
    of the standard problem L^-1 M_r L^-T y = mu y give the lowest modes x = L^-T y. A symmetric
    eigensolver finds every eigenvalue to about eps times the largest, so the largest come out
    to eps relatively; solving (K_r, M_r) directly (LAPACK dsygvx) finds the lowest to eps times
    lambda_max / lambda_min, which the paper's stiff links make 1e10 or more (case 4's first
    frequency to 1e-7 - 1e-6, different under every BLAS kernel). Each frequency is then the
    Rayleigh quotient of its mode in square-root form (:mod:`fem_core.energy`), which removes
    the rounding of K_r itself, and each mode is scaled to unit modal mass in the same form.

    Weak spot: K_r must be positive definite (the crank clamped, the rocker pinned). A
    configuration where it is not falls back on dsygvx, with its precision.
    """
    phi2 = check_angles(phi2)
    modes = np.empty((phi2.size, system.n, n_modes))
    chunk = max(1, int(4e6 // (system.n * system.n)))  # bound the dense batch to ~32 MB
    for start in range(0, phi2.size, chunk):
        sel = slice(start, min(start + chunk, phi2.size))
        mass, stiffness = system.mass(phi2[sel]), system.stiffness(phi2[sel])
        for i in range(mass.shape[0]):
            modes[start + i] = _lowest_modes(stiffness[i], mass[i], n_modes, phi2[start + i])
    strain, kinetic = modal_energies(system, system.full_vectors(modes, phi2))
    modes /= np.sqrt(kinetic)[:, None, :]
    omega = np.sqrt(np.maximum(strain / kinetic, 0.0))
    return omega, modes


def _lowest_modes(stiffness: np.ndarray, mass: np.ndarray, n_modes: int, angle: float) -> np.ndarray:
    """The ``n_modes`` lowest eigenvectors of (K, M), lowest first, by the inverted pencil."""
    try:
        return inverted_pencil_modes(stiffness, mass, n_modes)
    except np.linalg.LinAlgError:
        return _dsygvx_modes(stiffness, mass, n_modes, angle)


def inverted_pencil_modes(stiffness: np.ndarray, mass: np.ndarray, n_modes: int) -> np.ndarray:
    """The ``n_modes`` lowest eigenvectors of (K, M), lowest first: K = L L^T, the largest
    eigenvectors y of L^-1 M L^-T, x = L^-T y (docs/formulation.md 6.2). Raises
    ``numpy.linalg.LinAlgError`` if K is not positive definite."""
    n = stiffness.shape[0]
    lower = scipy.linalg.cholesky(stiffness, lower=True, check_finite=False)
    half = scipy.linalg.solve_triangular(lower, mass, lower=True, check_finite=False)
    pencil = scipy.linalg.solve_triangular(lower, half.T, lower=True, check_finite=False)
    _, y = scipy.linalg.eigh(0.5 * (pencil + pencil.T), subset_by_index=[n - n_modes, n - 1], check_finite=False)
    return scipy.linalg.solve_triangular(lower, y[:, ::-1], lower=True, trans="T", check_finite=False)


def _dsygvx_modes(stiffness: np.ndarray, mass: np.ndarray, n_modes: int, angle: float) -> np.ndarray:
    """dsygvx with the bisection tolerance at its most accurate (``abstol`` = 2 * tiny; the
    default eps * ||T|| shifts the first frequency of case 2 by 1e-4 relative)."""
    _, x, found, _, info = scipy.linalg.lapack.dsygvx(
        stiffness, mass, jobz="V", range="I", il=1, iu=n_modes, abstol=_ABSTOL
    )
    if info != 0 or found != n_modes:
        raise RuntimeError(f"LAPACK dsygvx failed (info = {info}) at phi2 = {angle:.6g} rad")
    return x[:, :n_modes]


def check_angles(phi2, name: str = "phi2") -> np.ndarray:
    """Crank angles (rad) as a 1-D float array, or a FourbarInputError naming the first that is
    not a finite number."""
    try:
        phi2 = np.atleast_1d(np.asarray(phi2, dtype=float))
    except (TypeError, ValueError):
        raise FourbarInputError(f"{name} = {phi2!r}: must be numbers (crank angles, rad)") from None
    if phi2.ndim != 1:
        raise FourbarInputError(f"{name}: expected a list of crank angles, got shape {phi2.shape}")
    bad = np.nonzero(~np.isfinite(phi2))[0]
    if bad.size:
        raise FourbarInputError(f"{name} = {float(phi2[bad[0]])!r}: must be a finite crank angle (rad)")
    return phi2


def ldlt_trace(a: np.ndarray, b: np.ndarray | None):
    """Pivots of the LDL^T factorisation of symmetric A and tr(A^-1 B), entry-major; with
    ``b`` None the pivots only.

    ``a``, ``b``: (p, p, Q) stacks of symmetric matrices (entries first, so every operation
    is a contiguous vector operation over the Q matrices). No pivoting: by Sylvester's law of
    inertia the number of negative pivots is the number of negative eigenvalues; a zero pivot
    (probability zero here) shows up as inf/nan, which the caller rejects.
    """
    p = a.shape[0]
    work = np.array(a, copy=True)
    lower = [[None] * p for _ in range(p)]
    pivots = np.empty((p,) + a.shape[2:])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for j in range(p):
            pivots[j] = work[j, j]
            inv_pivot = 1.0 / work[j, j]
            for i in range(j + 1, p):
                lower[i][j] = work[i, j] * inv_pivot
            for i in range(j + 1, p):
                for k in range(j + 1, i + 1):
                    work[i, k] -= lower[i][j] * work[k, j]
        if b is None:
            return pivots
        # X = L^-1 (unit lower triangular), row by row.
        x = [[None] * p for _ in range(p)]
        for i in range(p):
            for k in range(i):
                acc = -lower[i][k]
                for jj in range(k + 1, i):
                    acc = acc - lower[i][jj] * x[jj][k]
                x[i][k] = acc
        # tr(A^-1 B) = sum_i (X B X^T)_ii / d_i, with X_ii = 1.
        trace = np.zeros(a.shape[2:])
        for i in range(p):
            row = [x[i][k] for k in range(i)] + [None]
            quad = b[i, i].copy()
            for k in range(i):
                quad += 2.0 * row[k] * b[k, i]
                for kk in range(i):
                    quad += row[k] * row[kk] * b[k, kk]
            trace += quad / pivots[i]
    return pivots, trace
