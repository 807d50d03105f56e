"""Constrained natural frequencies of the Exudyn model at any crank angle.

``ComputeODE2Eigenvalues`` with the algebraic constraints taken into account: Exudyn projects
its mass and stiffness matrices onto the null space of the constraint Jacobian (dense SVD), so
the joints and the clamp act exactly as in the mechanism, not as penalty springs. The model is
straight and unstressed at the rigid-body configuration, so these are the frozen-configuration
frequencies of the paper's eq. (24), the same quantity as ``fem_core.eigen``.
"""

from __future__ import annotations

import numpy as np

from fem_core.errors import FourbarInputError
from fem_core.mechanism import Mechanism
from fem_core.threads import single_threaded_blas

from .beams import DEFAULT_BEAM
from .builder import build_fourbar


def exudyn_frequencies(
    mech: Mechanism, phi2, n_modes: int = 10, elements_per_link: int = 8, beam: str = DEFAULT_BEAM
) -> np.ndarray:
    """Natural frequencies (Hz), shape (len(phi2), n_modes), of the constrained Exudyn model
    straight at the rigid-body configuration of each crank angle phi2 (rad), its flexible links
    made of ``beam`` elements (:mod:`exudyn_models.beams`)."""
    if n_modes < 1:
        raise FourbarInputError(f"modes = {n_modes}: must be at least 1")
    phi2 = np.atleast_1d(np.asarray(phi2, dtype=float))
    out = np.empty((phi2.size, n_modes))
    for i, angle in enumerate(phi2):
        model = build_fourbar(mech, float(angle), elements_per_link, beam=beam)
        omega, _ = constrained_modes(model.mbs, f"phi2 = {angle:.4g}")
        if omega.size < n_modes:
            raise FourbarInputError(f"modes = {n_modes}: the Exudyn model has only {omega.size} modes")
        out[i] = omega[:n_modes] / (2.0 * np.pi)
    return out


def cycle_mean_frequency(mech: Mechanism, mode: int = 1, n_angles: int = 8, elements_per_link: int = 8) -> float:
    """Mean over ``n_angles`` crank angles of the circular frequency (rad/s) of ``mode`` (1 = the
    lowest): the frequency at which a modal damping ratio is matched by stiffness-proportional
    damping, beta = 2 zeta / w (docs/formulation.md section 22)."""
    angles = 2.0 * np.pi * np.arange(n_angles) / n_angles
    return float(2.0 * np.pi * np.mean(exudyn_frequencies(mech, angles, mode, elements_per_link)[:, mode - 1]))


@single_threaded_blas
def constrained_modes(mbs, where: str = "") -> tuple[np.ndarray, np.ndarray]:
    """All constrained natural frequencies (rad/s, ascending) of an assembled Exudyn system at
    its initial state, and the mode shapes as columns in its ODE2 coordinates, mass-orthonormal
    (Exudyn's null-space eigenproblem: the shapes satisfy the linearised constraints). A
    non-positive eigenvalue (a degree of freedom no joint holds) raises RuntimeError."""
    values, vectors = mbs.ComputeODE2Eigenvalues(ignoreAlgebraicEquations=False, useAbsoluteValues=False)
    values, vectors = np.asarray(values), np.asarray(vectors)
    order = np.argsort(values)
    values, vectors = values[order], vectors[:, order]
    if values[0] <= 0.0:
        raise RuntimeError(
            f"Exudyn model has a non-positive eigenvalue {values[0]:.3g}{' at ' + where if where else ''}: "
            "a mechanism DOF is not constrained"
        )
    return np.sqrt(values), vectors


def mesh_convergence(
    mech: Mechanism, phi2: float = 0.0, n_modes: int = 10, elements=(2, 4, 8, 16), beam: str = DEFAULT_BEAM
) -> dict[int, np.ndarray]:
    """Frequencies (Hz) at one crank angle for several element counts per link: {count: row}."""
    return {int(n): exudyn_frequencies(mech, [phi2], n_modes, int(n), beam)[0] for n in elements}
