"""A single straight beam with simple supports: the closed-form checks that need no paper.

Used to verify element formulations against Euler-Bernoulli frequencies (cantilever,
pinned-pinned), the Euler buckling load through K_d0, and (with rotation) Southwell's
rotating-cantilever coefficient. Public, not test-only, on purpose: whoever registers a new
element (:func:`fem_core.elements.register_element`) checks it here against these closed forms
before running ``fourbar regress`` on the mechanism.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .assembly import LinkModel
from .dense import inverted_pencil_modes
from .elements import get_element
from .energy import energy_factors
from .mechanism import Link

SUPPORTS = ("clamped-free", "pinned-pinned", "clamped-clamped")


class SingleBeam:
    """One link discretised with ``n_elements`` of the named element, supports applied by
    removing the constrained DOFs.

    ``clamped-free``: u = v = theta = 0 at x = 0. ``pinned-pinned``: u = v = 0 at x = 0 and
    v = 0 at x = L (axially free at the far end). ``clamped-clamped``: all zero at both ends.
    """

    def __init__(self, link: Link, element: str, n_elements: int, supports: str = "clamped-free"):
        if supports not in SUPPORTS:
            raise ValueError(f"supports = {supports!r}: one of {SUPPORTS}")
        self.link = link
        self.model = LinkModel(
            "beam", Link(**{**link.__dict__, "elements": n_elements, "rigid": False}), get_element(element)
        )
        rows = []
        lm = self.model
        if supports == "clamped-free":
            rows = [*lm.translation(0.0), lm.rotation(0.0)]
        elif supports == "pinned-pinned":
            rows = [*lm.translation(0.0), lm.translation(link.length)[1]]
        else:
            rows = [*lm.translation(0.0), lm.rotation(0.0), *lm.translation(link.length), lm.rotation(link.length)]
        fixed = set()
        for row in rows:
            fixed.update(int(i) for i in np.nonzero(np.abs(row) > 1e-12)[0])
        self.free = np.array(sorted(set(range(lm.n_dof)) - fixed))

    def _restrict(self, matrix: np.ndarray) -> np.ndarray:
        return matrix[np.ix_(self.free, self.free)]

    def matrices(self):
        """(M, G, K, K_d0, K_d1, K_d2) on the free DOFs."""
        return tuple(self._restrict(m) for m in self.model.matrices.as_tuple())

    def frequencies(self, n_modes: int = 4, axial_load: float = 0.0, spin: float = 0.0) -> np.ndarray:
        """Lowest natural frequencies (rad/s).

        ``axial_load``: uniform tensile force P (N), adding P K_d0 (negative = compression).
        ``spin``: constant rotation rate W (rad/s) of the beam's frame about its root, in the
        plane of bending; adds the centrifugal stiffening W^2 K_d2 (tension of a rotating
        cantilever, N(x) = 1/2 rhoA W^2 (L^2 - x^2)) and the in-plane softening -W^2 M, and the
        gyroscopic 2 W G (solved as a quadratic eigenproblem). docs/formulation.md section 2.
        """
        mass, gyro, stiff, kd0, _, kd2 = self.matrices()
        rho_a, length = self.link.mass_per_length, self.link.length
        # N(x) = P_o + rhoA a_ox x - 1/2 rhoA w^2 x^2 with P_o = 1/2 rhoA W^2 L^2 for the spin.
        tension = axial_load + 0.5 * rho_a * spin**2 * length**2
        k_eff = stiff + tension * kd0 - spin**2 * kd2 - spin**2 * mass
        if spin == 0.0:
            w2 = self._lowest_eigenvalues(k_eff, mass, n_modes, tension * kd0)
            return np.sqrt(np.abs(w2)) * np.sign(w2)
        n = mass.shape[0]
        # First-order form of M q'' + 2 W G q' + K_eff q = 0.
        a = np.block(
            [[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(mass, k_eff), -np.linalg.solve(mass, 2.0 * spin * gyro)]]
        )
        lam = np.linalg.eigvals(a)
        w = np.sort(np.abs(lam.imag[lam.imag > 0.0]))
        return w[:n_modes]

    def _lowest_eigenvalues(self, k_eff, mass, n_modes, geometric):
        """Lowest eigenvalues of (k_eff, M) to the precision of the modes (docs/formulation.md
        6.2): modes of the inverted pencil, each eigenvalue the Rayleigh quotient with the strain
        and kinetic energy as sums of squares, x^T K x = |R x|^2 (the axial stiffness makes
        ||K|| / lambda_1 about 1e9 here). Where k_eff is not positive definite (at or past the
        Euler load) the plain generalized solver answers, with its eps ||K|| / lambda error."""
        try:
            x = inverted_pencil_modes(k_eff, mass, n_modes)
        except np.linalg.LinAlgError:
            return scipy.linalg.eigh(k_eff, mass, eigvals_only=True, subset_by_index=[0, n_modes - 1])
        strain, motion = energy_factors(self.model)
        r, q = strain[:, self.free] @ x, motion[:, self.free] @ x
        return (np.sum(r * r, axis=0) + np.einsum("im,ij,jm->m", x, geometric, x)) / np.sum(q * q, axis=0)


def cantilever_frequencies(link: Link, n_modes: int = 4) -> np.ndarray:
    """Euler-Bernoulli clamped-free bending frequencies (rad/s): (beta_n L)^2 sqrt(EI / rhoA L^4)."""
    beta_l = np.array(
        [
            1.8751040687119611,
            4.6940911329741745,
            7.8547574382376126,
            10.995540734875467,
            14.137168391046471,
            17.278759532088237,
        ]
    )[:n_modes]
    return beta_l**2 * np.sqrt(link.bending_stiffness / (link.mass_per_length * link.length**4))


def pinned_pinned_frequencies(link: Link, n_modes: int = 4) -> np.ndarray:
    """Euler-Bernoulli simply supported bending frequencies (rad/s): (n pi / L)^2 sqrt(EI / rhoA)."""
    n = np.arange(1, n_modes + 1)
    return (n * np.pi / link.length) ** 2 * np.sqrt(link.bending_stiffness / link.mass_per_length)
