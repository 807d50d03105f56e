"""The element interface: what an element declares and what fem_core integrates from it
(docs/formulation.md sections 2, 3 and 3.1). :class:`BeamElement` is the base of every element,
:class:`ShapeFunctions` what its shape functions return, :class:`ElementMatrices` what its
integration gives, :class:`Section` the link properties it reads. The shipped elements and the
registry that chooses them by name are in :mod:`fem_core.elements`."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Section:
    """Section properties of a link: rho A (kg/m), E A (N), E I (N m^2), and for elements with
    shear deformation kappa G A (N) and the rotary inertia rho I (kg m). Euler-Bernoulli elements
    read only the first three; the defaults (rigid in shear, no rotary inertia) are that limit."""

    mass_per_length: float
    axial_stiffness: float
    bending_stiffness: float
    shear_stiffness: float = math.inf
    rotary_inertia: float = 0.0

    @classmethod
    def of(cls, link) -> Section:
        return cls(
            link.mass_per_length,
            link.axial_stiffness,
            link.bending_stiffness,
            link.shear_stiffness,
            link.rotary_inertia,
        )


@dataclass(frozen=True)
class ShapeFunctions:
    """Shape functions at points along an element, each of shape (n_points, n_dof).

    ``u`` = N_u B_u and ``v`` = N_v B_v in the paper's notation; derivatives are with respect to
    the physical coordinate x (not the normalised one).

    ``psi`` and ``psi_x``: the rows of an independent rotation of the cross-section and of its
    derivative, for an element with shear deformation (shear strain v_x - psi, curvature psi_x);
    None for an Euler-Bernoulli element, whose section turns with the centre line
    (:attr:`rotation` is then v_x and :attr:`curvature` v_xx).
    """

    u: np.ndarray
    u_x: np.ndarray
    v: np.ndarray
    v_x: np.ndarray
    v_xx: np.ndarray
    psi: np.ndarray | None = None
    psi_x: np.ndarray | None = None

    @property
    def rotation(self) -> np.ndarray:
        """Rows of the cross-section's rotation: what a clamp holds."""
        return self.v_x if self.psi is None else self.psi

    @property
    def curvature(self) -> np.ndarray:
        """Rows of the bending curvature: the bending moment is E I times it."""
        return self.v_xx if self.psi_x is None else self.psi_x


@dataclass(frozen=True)
class ElementMatrices:
    """Element matrices of docs/formulation.md section 2-3 (all n_dof x n_dof).

    mass : M_e = int rhoA (N_u^T N_u + N_v^T N_v)
    gyroscopic : G_e = int rhoA (N_v^T N_u - N_u^T N_v)  (skew; qdot^T G q = int rhoA (u vdot - v udot))
    stiffness : K_e = int EA N_u,x^T N_u,x + EI N_v,xx^T N_v,xx
    geometric_force : K_d0 = int N_v,x^T N_v,x
    geometric_acceleration : K_d1 = int rhoA x N_v,x^T N_v,x
    geometric_centrifugal : K_d2 = 1/2 int rhoA x^2 N_v,x^T N_v,x
    (x is the link coordinate: element offset plus local coordinate.)

    With shear deformation, K_e adds int kappa G A (N_v,x - N_psi)^T (N_v,x - N_psi) and uses
    EI N_psi,x^T N_psi,x for bending, and M_e adds the rotary inertia R_e = int rhoI N_psi^T N_psi,
    kept also on its own as ``rotary_mass`` (None: no rotary inertia): the centrifugal softening
    -w^2 M of the moving frame acts on translations only (docs/formulation.md 3.1), so it uses
    :attr:`translational_mass`.
    """

    mass: np.ndarray
    gyroscopic: np.ndarray
    stiffness: np.ndarray
    geometric_force: np.ndarray
    geometric_acceleration: np.ndarray
    geometric_centrifugal: np.ndarray
    rotary_mass: np.ndarray | None = None

    @property
    def translational_mass(self) -> np.ndarray:
        """M_e without the rotary inertia: int rhoA (N_u^T N_u + N_v^T N_v)."""
        return self.mass if self.rotary_mass is None else self.mass - self.rotary_mass

    def as_tuple(self):
        return (
            self.mass,
            self.gyroscopic,
            self.stiffness,
            self.geometric_force,
            self.geometric_acceleration,
            self.geometric_centrifugal,
        )


class BeamElement(ABC):
    """Interface of a planar beam element for axial (u) and lateral (v) deformation.

    Subclasses set ``name``, ``description``, ``node_positions`` (fractions of the element
    length, first 0 and last 1; a node at 0 and at 1 is required because links connect there),
    ``dofs_per_node`` (names, one tuple per node) and ``quadrature_points``, and implement
    :meth:`shape_functions`. The element DOF vector lists the DOFs node by node. The end nodes
    are shared with the neighbouring elements and must carry the same DOFs; interior nodes may
    carry any (an element's own interior DOFs). An element with shear deformation returns the
    rows of its section rotation (``psi``, ``psi_x``) from :meth:`shape_functions`; the matrices,
    the energy rows, the clamp and the stress then use them (docs/formulation.md 3.1).
    """

    name: str = ""
    description: str = ""
    node_positions: tuple[float, ...] = ()
    dofs_per_node: tuple[tuple[str, ...], ...] = ()
    quadrature_points: int = 8
    #: True for an element with shear deformation and rotary inertia (its own physics, which
    #: ``fourbar regress`` separates from discretisation against an Euler-Bernoulli baseline)
    shear_deformable: bool = False

    def euler_bernoulli_limit(self) -> BeamElement:
        """The same discretisation with the shear and rotary-inertia effects scaled down by the
        returned element's ``factor`` (``fourbar regress`` extrapolates from it); an
        Euler-Bernoulli element is its own limit."""
        return self

    @property
    def n_dof(self) -> int:
        return sum(len(d) for d in self.dofs_per_node)

    def link_dofs(self, n_elements: int) -> tuple[int, list[np.ndarray]]:
        """The DOF numbering of a link of ``n_elements`` of these elements, end nodes shared:
        (link DOF count, each element's link DOF indices in element order). The one place the
        count is made; the assembly and the memory estimate both use it."""
        ends = len(self.dofs_per_node[0])
        if len(self.dofs_per_node[-1]) != ends:
            raise ValueError(f"element {self.name!r}: its end nodes must carry the same DOFs")
        per_element = self.n_dof - ends  # everything but the shared first node
        dofs = [np.arange(e * per_element, e * per_element + self.n_dof) for e in range(n_elements)]
        return n_elements * per_element + ends, dofs

    def link_dof_count(self, n_elements: int) -> int:
        """DOFs of a link of ``n_elements`` of these elements (:meth:`link_dofs`)."""
        return self.link_dofs(n_elements)[0]

    @property
    def dof_labels(self) -> list[tuple[int, str]]:
        """(node index, DOF name) for each element DOF, in element order."""
        return [(i, name) for i, names in enumerate(self.dofs_per_node) for name in names]

    @abstractmethod
    def shape_functions(self, s: np.ndarray, length: float, section: Section | None = None) -> ShapeFunctions:
        """Shape functions at normalised positions ``s`` in [0, 1] (x = s * length); ``section``
        for an element whose interpolation depends on it (the shear-deformable one)."""

    def _gauss(self, length: float, section: Section):
        gauss_s, gauss_w = np.polynomial.legendre.leggauss(self.quadrature_points)
        s = 0.5 * (gauss_s + 1.0)
        return s, 0.5 * gauss_w * length, self.shape_functions(s, length, section)

    def matrices(self, length: float, section: Section, x_offset: float = 0.0) -> ElementMatrices:
        """Element matrices for an element of ``length`` starting at link coordinate ``x_offset``.

        Gauss-Legendre with ``quadrature_points`` points; exact when the integrands are
        polynomials of degree below ``2 * quadrature_points``.
        """
        s, w, sf = self._gauss(length, section)
        x = x_offset + s * length
        rho_a, ea, ei = section.mass_per_length, section.axial_stiffness, section.bending_stiffness

        def integral(a, b, weight):
            return np.einsum("p,pi,pj->ij", w * weight, a, b)

        ones = np.ones_like(s)
        vx_vx = (sf.v_x, sf.v_x)
        mass = integral(sf.u, sf.u, rho_a * ones) + integral(sf.v, sf.v, rho_a * ones)
        stiffness = integral(sf.u_x, sf.u_x, ea * ones) + integral(sf.curvature, sf.curvature, ei * ones)
        rotary = None
        if sf.psi is not None:
            shear = sf.v_x - sf.psi
            stiffness = stiffness + integral(shear, shear, section.shear_stiffness * ones)
            rotary = integral(sf.psi, sf.psi, section.rotary_inertia * ones)
            mass = mass + rotary
        return ElementMatrices(
            mass=mass,
            gyroscopic=integral(sf.v, sf.u, rho_a * ones) - integral(sf.u, sf.v, rho_a * ones),
            stiffness=stiffness,
            geometric_force=integral(*vx_vx, ones),
            geometric_acceleration=integral(*vx_vx, rho_a * x),
            geometric_centrifugal=integral(*vx_vx, 0.5 * rho_a * x**2),
            rotary_mass=rotary,
        )

    def energy_rows(self, length: float, section: Section, x_offset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Square roots of the element's stiffness and mass as Gauss-point rows (R, Q), with
        R^T R = K_e and Q^T Q = M_e: sqrt(w EA) N_u,x and sqrt(w EI) times the curvature rows
        (and sqrt(w kappa G A) times the shear strain rows); sqrt(w rhoA) N_u and sqrt(w rhoA) N_v
        (and sqrt(w rhoI) N_psi). The eigenvalues are evaluated from them (:mod:`fem_core.energy`,
        docs/formulation.md 6.2); an element that overrides :meth:`matrices` should override this
        too, or its eigenvalues fall back to factors of its matrices (about 1e-10 relative)."""
        _, w, sf = self._gauss(length, section)
        ea, ei, rho_a = section.axial_stiffness, section.bending_stiffness, section.mass_per_length
        strain = [np.sqrt(w * ea)[:, None] * sf.u_x, np.sqrt(w * ei)[:, None] * sf.curvature]
        motion = [np.sqrt(w * rho_a)[:, None] * sf.u, np.sqrt(w * rho_a)[:, None] * sf.v]
        if sf.psi is not None:
            strain.append(np.sqrt(w * section.shear_stiffness)[:, None] * (sf.v_x - sf.psi))
            motion.append(np.sqrt(w * section.rotary_inertia)[:, None] * sf.psi)
        return np.vstack(strain), np.vstack(motion)
