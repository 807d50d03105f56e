"""A single straight beam with simple supports: the closed-form checks that need no paper.

Used to verify element formulations against Euler-Bernoulli frequencies (cantilever,
pinned-pinned), Timoshenko frequencies (the exact solution of the shear-deformable beam's
equations, :func:`timoshenko_frequencies`), the Euler buckling load through K_d0, and (with
rotation) Southwell's rotating-cantilever coefficient. Public, not test-only, on purpose: whoever
registers a new element (:func:`fem_core.elements.register_element`) checks it here against these
closed forms before running ``fourbar regress`` on the mechanism.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.optimize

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

    def __init__(
        self, link: Link, element: str, n_elements: int, supports: str = "clamped-free", bending_only: bool = False
    ):
        """``bending_only``: hold every axial DOF too, leaving the bending spectrum alone (a
        straight beam's axial and lateral motions are uncoupled when it is not spinning, so its
        bending frequencies are unchanged; for thick beams the axial modes fall between them)."""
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
        if bending_only:
            fixed.update(int(i) for i in np.nonzero(np.any(np.abs(lm.element_samples(3)[1].u) > 1e-12, axis=0))[0])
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
        translational = self._restrict(self.model.matrices.translational_mass)
        rho_a, length = self.link.mass_per_length, self.link.length
        # N(x) = P_o + rhoA a_ox x - 1/2 rhoA w^2 x^2 with P_o = 1/2 rhoA W^2 L^2 for the spin.
        tension = axial_load + 0.5 * rho_a * spin**2 * length**2
        k_eff = stiff + tension * kd0 - spin**2 * kd2 - spin**2 * translational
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


def timoshenko_pinned_pinned_frequencies(link: Link, n_modes: int = 4) -> np.ndarray:
    """Timoshenko simply supported bending frequencies (rad/s), the lower root in w^2 of

        rhoA rhoI w^4 - [rhoA (EI k^2 + kGA) + rhoI kGA k^2] w^2 + kGA EI k^4 = 0,  k = n pi / L

    (v = V sin kx, psi = Psi cos kx in the two equations of docs/formulation.md 3.1)."""
    k = np.arange(1, n_modes + 1) * np.pi / link.length
    rho_a, rho_i = link.mass_per_length, link.rotary_inertia
    ei, kga = link.bending_stiffness, link.shear_stiffness
    b = rho_a * (ei * k**2 + kga) + rho_i * kga * k**2
    c = kga * ei * k**4
    # the smaller root of a x^2 - b x + c = 0 in the cancellation-free form 2c / (b + sqrt(disc))
    x = 2.0 * c / (b + np.sqrt(b * b - 4.0 * rho_a * rho_i * c))
    return np.sqrt(x)


def _timoshenko_transfer(link: Link, omega: float) -> np.ndarray:
    """exp(A L) of y' = A y, y = (v, v', psi, psi') of the free vibration at ``omega``, with x in
    units of L (so the matrix's entries are of order one)."""
    L = link.length
    rho_a, rho_i = link.mass_per_length, link.rotary_inertia
    ei, kga = link.bending_stiffness, link.shear_stiffness
    w2 = omega * omega
    # kGA (v'' - psi') + rhoA w^2 v = 0;  EI psi'' + kGA (v' - psi) + rhoI w^2 psi = 0
    a = np.array(
        [
            [0.0, L, 0.0, 0.0],
            [-rho_a * w2 / kga * L, 0.0, 0.0, L],
            [0.0, 0.0, 0.0, L],
            [0.0, -kga / ei * L, (kga - rho_i * w2) / ei * L, 0.0],
        ]
    )
    return scipy.linalg.expm(a)


_TRANSFER_ENDS = {
    # (state components free at x = 0, combinations of y(L) that vanish)
    "clamped-free": ((1, 3), ("psi'", "v' - psi")),
    "pinned-pinned": ((1, 2), ("v", "psi'")),
    "clamped-clamped": ((1, 3), ("v", "psi")),
}


def _end_rows(condition: str) -> np.ndarray:
    return {
        "v": np.array([1.0, 0.0, 0.0, 0.0]),
        "psi": np.array([0.0, 0.0, 1.0, 0.0]),
        "psi'": np.array([0.0, 0.0, 0.0, 1.0]),
        "v' - psi": np.array([0.0, 1.0, -1.0, 0.0]),
    }[condition]


def timoshenko_frequencies(link: Link, supports: str = "clamped-free", n_modes: int = 4) -> np.ndarray:
    """Exact Timoshenko bending frequencies (rad/s) of a uniform beam: the roots of the frequency
    equation det B(w) = 0, B the 2 x 2 block of the transfer matrix exp(A L) of the beam's four
    first-order equations that maps the free end values at x = 0 onto the conditions at x = L
    (clamped: v = psi = 0; pinned: v = psi' = 0; free: moment psi' = 0 and shear v' - psi = 0).
    No discretisation: exp(A L) is the exact solution. Weak where the beam is slender: exp(A L)
    then spans exp(+-L sqrt(kGA / EI)), and past exp(25) (h / L below about 1/13 for a steel
    rectangle) the determinant cancels to noise, so it refuses. Roots are bracketed on a grid of w
    fine against the Euler-Bernoulli spacing and refined by Brent's method to 1e-13 relative."""
    if supports not in _TRANSFER_ENDS:
        raise ValueError(f"supports = {supports!r}: one of {tuple(_TRANSFER_ENDS)}")
    exponent = link.length * np.sqrt(link.shear_stiffness / link.bending_stiffness)
    if exponent > 25.0:
        raise ValueError(
            f"L sqrt(kappa G A / E I) = {exponent:.3g}: too slender for the transfer matrix (at most 25, "
            "h / L above about 1/13); use the Euler-Bernoulli or the pinned-pinned closed form"
        )
    free, conditions = _TRANSFER_ENDS[supports]
    rows = np.vstack([_end_rows(c) for c in conditions])

    def determinant(omega):
        return float(np.linalg.det(rows @ _timoshenko_transfer(link, omega)[:, free]))

    # Timoshenko frequencies lie below Euler-Bernoulli ones: search up to the EB frequency of
    # mode n_modes + 1, with 200 grid points per mode
    top = ((n_modes + 1.5) * np.pi / link.length) ** 2 * np.sqrt(link.bending_stiffness / link.mass_per_length)
    grid = np.linspace(1e-6 * top, top, 200 * (n_modes + 2))
    values = np.array([determinant(w) for w in grid])
    roots = [
        scipy.optimize.brentq(determinant, lo, hi, xtol=1e-14 * hi, rtol=1e-13)
        for lo, hi, a, b in zip(grid[:-1], grid[1:], values[:-1], values[1:], strict=True)
        if a * b < 0.0
    ]
    if len(roots) < n_modes:
        raise ValueError(f"found {len(roots)} of {n_modes} Timoshenko frequencies below {top:.6g} rad/s")
    return np.array(roots[:n_modes])
