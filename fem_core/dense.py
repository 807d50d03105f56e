"""The dense eigensolver: the lowest eigenpairs of (K_r, M_r) at frozen configurations, one
LAPACK call per crank angle. The reference for :mod:`fem_core.substructure`, which falls back on
it, and the solver of :func:`fem_core.eigen.natural_frequencies` (docs/formulation.md section 6.1).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg.lapack

from .assembly import ReducedSystem
from .errors import FourbarInputError

_ABSTOL = 2.0 * np.finfo(float).tiny


def dense_solve(system: ReducedSystem, phi2, n_modes: int):
    """Lowest ``n_modes`` eigenpairs of (K_r, M_r) at each angle, one LAPACK call per angle.

    LAPACK dsygvx with the bisection tolerance at its most accurate (``abstol`` = 2 * tiny).
    Its default, eps * ||T||, is what ``scipy.linalg.eigh(..., subset_by_index=...)`` uses; the
    axial stiffness of the links, and far more the paper's E = 68900 GPa links, make ||T||
    huge, and the default then shifts the first frequency of case 2 by 1e-4 relative.
    """
    phi2 = check_angles(phi2)
    omega = np.empty((phi2.size, n_modes))
    modes = np.empty((phi2.size, system.n, n_modes))
    chunk = max(1, int(4e6 // (system.n * system.n)))  # bound the dense batch to ~32 MB
    for start in range(0, phi2.size, chunk):
        sel = slice(start, min(start + chunk, phi2.size))
        mass, stiffness = system.mass(phi2[sel]), system.stiffness(phi2[sel])
        for i in range(mass.shape[0]):
            w2, x, found, _, info = scipy.linalg.lapack.dsygvx(
                stiffness[i], mass[i], jobz="V", range="I", il=1, iu=n_modes, abstol=_ABSTOL
            )
            if info != 0 or found != n_modes:
                raise RuntimeError(f"LAPACK dsygvx failed (info = {info}) at phi2 = {phi2[start + i]:.6g} rad")
            omega[start + i] = np.sqrt(np.maximum(w2[:n_modes], 0.0))
            modes[start + i] = x[:, :n_modes]
    return omega, modes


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
