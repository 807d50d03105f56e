"""Strain and kinetic energy in square-root form: the eigenvalues to the precision the modes have.

Why (docs/formulation.md section 6.2): the reduced stiffness K_r = T^T K T of a mechanism with
stiff links (the paper's E = 68900 GPa crank and rocker, and the axial stiffness of any thin
link) spans ten or more decades. A quadratic form x^T K_r x evaluated from K_r carries a
rounding error of about eps |x|^T |K_r| |x|, which for the lowest modes is eps times the
stiffness ratio relative to the result: 1e-7 to 1e-5 on the paper's case 4, and it changes with
the BLAS kernel and thread count. The energy of the same mode written as a sum of squares,

    x^T K_r x = sum_links |R_l psi_l|^2,   x^T M_r x = sum_links |Q_l psi_l|^2,   psi = T(phi2) x,

where R_l, Q_l are square roots of the link's matrices (K_l = R_l^T R_l, M_l = Q_l^T Q_l, built
from each element's Gauss-point rows), has no such cancellation: R_l psi_l measures the link's
strain, small for a nearly rigid link because the link barely strains, not because large terms
cancel. Its rounding error relative to the energy is a few eps. The Rayleigh quotient of an
eigenvector is stationary, so a mode accurate to delta in the energy norm gives the eigenvalue to
about delta^2: with the modes of the
inverted pencil (:mod:`fem_core.dense`) or of the substructure solver, the lowest frequencies
come out to about 1e-13 relative, whatever the stiffness ratio, the solver, the BLAS kernel or
its thread count (measured: docs/formulation.md section 6.2).

Weak spot: the quotient is only as good as the mode. A mode from a solver that loses the stiff
directions (LAPACK's dsygvx on (K_r, M_r)) has errors of eps times the stiffness ratio in the
energy norm, and the quotient squares the error but also weights it by that ratio: no gain.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.sparse


def energy_factors(link_model) -> tuple[np.ndarray, np.ndarray]:
    """Upper-triangular (R, Q) with K_l = R^T R and M_l = Q^T Q for one link (n_dof x n_dof).

    From each element's Gauss-point rows (:meth:`~fem_core.elements.BeamElement.energy_rows`,
    the square roots of the quadrature that integrates K_e and M_e) and sqrt(m) rows for point
    masses, compressed by a QR factorisation, which keeps |R psi| to a few eps of |R| |psi|
    (backward stability) and makes the products n_dof wide. Checked against the link's
    assembled matrices: an element whose :meth:`matrices` were changed without its energy rows
    is factored from its matrices instead (:func:`_rows_of_matrices`, less precise). Cached on
    the link model (the factors are constant: the link's own frame).
    """
    cached = getattr(link_model, "_energy_factors", None)
    if cached is not None:
        return cached
    factors = _link_factors(link_model, link_model.element.energy_rows)
    mats = link_model.matrices
    if not (_reproduces(factors[0], mats.stiffness) and _reproduces(factors[1], mats.mass)):
        factors = _link_factors(link_model, _rows_of_matrices(link_model.element))
    link_model._energy_factors = factors
    return factors


def _link_factors(link_model, element_rows) -> tuple[np.ndarray, np.ndarray]:
    """(R, Q) of a link from ``element_rows(length, section, x_offset)`` -> (strain rows,
    motion rows) over one element's DOFs, plus sqrt(m) rows for point masses."""
    n = link_model.n_dof
    length = link_model.length / link_model.n_elements
    strain, motion = [], []
    for e, dofs in enumerate(link_model._element_dofs):
        r, q = element_rows(length, link_model.section, x_offset=e * length)
        for rows, out in ((r, strain), (q, motion)):
            block = np.zeros((rows.shape[0], n))
            block[:, dofs] = rows
            out.append(block)
    for pm in link_model.point_masses:
        n_u, n_v = link_model.translation(pm.x)
        motion.append(np.sqrt(pm.mass) * np.vstack([n_u, n_v]))
    return _triangular(np.vstack(strain), n), _triangular(np.vstack(motion), n)


def _reproduces(factor: np.ndarray, matrix: np.ndarray) -> bool:
    """factor^T factor equals ``matrix`` to rounding (1e-12 of its largest entry)."""
    scale = float(np.max(np.abs(matrix)))
    return bool(np.max(np.abs(factor.T @ factor - matrix)) <= 1e-12 * scale) if scale else not np.any(factor)


#: Eigenvalues of an element stiffness matrix below this fraction of its largest are its
#: rigid-body motions (rounding: about 1e-16 here).
RIGID_BODY_CUTOFF = 1e-12


def _rows_of_matrices(element):
    """``energy_rows`` from the element's own matrices, by their eigenvectors,
    K_e = sum_k s_k v_k v_k^T, the rigid-body eigenvalues (below :data:`RIGID_BODY_CUTOFF` of the
    largest, zero in exact arithmetic) dropped. Weak spot: the element's soft eigenvectors carry
    eps times its stiffness ratio, so the eigenvalues come out to about 1e-10 (case 1 at
    10/10/10), not 1e-13."""

    def rows(length, section, x_offset=0.0):
        matrices = element.matrices(length, section, x_offset=x_offset)
        return _square_root_rows(matrices.stiffness, RIGID_BODY_CUTOFF), _square_root_rows(matrices.mass, 0.0)

    return rows


def _square_root_rows(matrix: np.ndarray, cutoff: float) -> np.ndarray:
    """Rows W with W^T W = ``matrix`` (eigenvalues below ``cutoff`` times the largest dropped)."""
    values, vectors = np.linalg.eigh(0.5 * (matrix + matrix.T))
    keep = values > cutoff * max(float(values[-1]), 0.0)
    return np.sqrt(values[keep])[:, None] * vectors[:, keep].T


def _triangular(rows: np.ndarray, n: int) -> np.ndarray:
    """The n x n triangular factor U of ``rows`` (U^T U = rows^T rows), zero-padded if short."""
    upper = scipy.linalg.qr(rows, mode="r")[0][:n]
    if upper.shape[0] < n:
        upper = np.vstack([upper, np.zeros((n - upper.shape[0], n))])
    return upper


def modal_energies(system, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Twice the strain and kinetic energy, psi^T K psi and psi^T M psi per mode, as sums of
    squares: ``psi`` (N, n_full, m) link-coordinate modes; returns two (N, m) arrays.

    One sparse product per link over all configurations and modes (the factors are banded: an
    element's rows touch its own DOFs only); mode-major rows (N, m, n_full) are the layout the
    substructure solver builds."""
    rows = np.swapaxes(psi, 1, 2)
    shape = rows.shape[:2]
    strain = np.zeros(shape)
    kinetic = np.zeros(shape)
    for lm in system.links:
        stacked, n = _stacked_factors(lm)
        squares = np.square(stacked @ rows[..., system.link_slices[lm.name]].reshape(-1, n).T)
        strain += squares[:n].sum(axis=0).reshape(shape)
        kinetic += squares[n:].sum(axis=0).reshape(shape)
    return strain, kinetic


def _stacked_factors(link_model):
    """[R; Q] as one sparse matrix, and n_dof (cached on the link model)."""
    cached = getattr(link_model, "_stacked_factors", None)
    if cached is None:
        r, q = energy_factors(link_model)
        cached = (scipy.sparse.csr_array(np.vstack([r, q])), r.shape[0])
        link_model._stacked_factors = cached
    return cached
