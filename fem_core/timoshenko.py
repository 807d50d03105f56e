"""Shear-deformable (Timoshenko) beam elements: shear strain and rotary inertia
(docs/formulation.md 3.1).

The section turns by its own angle psi; the shear strain is v' - psi, the curvature psi', and the
section's rotary inertia rho I joins the mass (not the centrifugal softening of the moving frame).

``timoshenko`` (:class:`HierarchicalTimoshenkoElement`): two end nodes with (u, v, psi) and four
interior bubble DOFs, 10 DOF; u and psi quadratic, v cubic, each field independent and fully
integrated. It does not lock: as h / L -> 0 the constraint v' = psi is met exactly by cubic v and
quadratic psi (the Hermite element's C1 cubics), and its frequencies converge at fourth order.

``timoshenko-iie`` (:class:`InterdependentTimoshenkoElement`): two nodes with (u, v, psi), 6 DOF,
by Reddy's (1997) interdependent interpolation: v and psi are the exact solution of the
homogeneous static Timoshenko equations on the element,

    E I psi'' + kappa G A (v' - psi) = 0,    (kappa G A (v' - psi))' = 0,

that is v = a0 + a1 s + a2 s^2 + a3 s^3 (s = x / l) and psi = v' + (E I / kappa G A) v''',

    psi = (1 / l) [ a1 + 2 a2 s + a3 (3 s^2 + phi / 2) ],   phi = 12 E I / (kappa G A l^2).

Its static stiffness is exact and it does not lock, but its shear strain is constant along the
element, so its frequencies converge at second order only (measured 2.0): shipped for comparison.
Its interpolation depends on the section (phi), so it is built per element from the link's
section (``shape_functions(s, l, section)``).

Where both are weak: the shear correction factor is a modelling choice (5/6 for a rectangle by
default, the link's ``shear_correction``); the geometric stiffness acts on the centre line's slope
v', the usual choice for a Timoshenko beam under axial load.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .elements import BeamElement, ElementMatrices, Section, ShapeFunctions, register_element
from .errors import FourbarInputError


def shear_parameter(length: float, section: Section) -> float:
    """phi = 12 E I / (kappa G A l^2) of an element of ``length``: 0 for a section rigid in shear."""
    if section is None:
        raise FourbarInputError("element = 'timoshenko': its shape functions need the link's section")
    if math.isinf(section.shear_stiffness):
        return 0.0
    return 12.0 * section.bending_stiffness / (section.shear_stiffness * length**2)


class _ShearDeformable(BeamElement):
    shear_deformable = True

    def euler_bernoulli_limit(self) -> BeamElement:
        """:class:`EulerBernoulliLimit`: the element with its shear and rotary effects / 10."""
        limit = EulerBernoulliLimit(self)
        return register_element(_LIMITS.setdefault(limit.name, limit))


class HierarchicalTimoshenkoElement(_ShearDeformable):
    """Two end nodes with (u, v, psi) and four interior (bubble) DOFs, 10 DOF: quadratic u and
    psi, cubic v, each field independent (module docstring)."""

    name = "timoshenko"
    description = "Timoshenko beam: quadratic u and psi, cubic v, independent fields (2 nodes + 4 bubbles), 10 DOF"
    node_positions = (0.0, 0.5, 1.0)
    # the interior 'node' carries the bubble amplitudes: u and psi of s (1 - s) and v of s (1 - s)
    # and s (1 - s) (1 - 2 s)
    dofs_per_node = (("u", "v", "psi"), ("u_b", "v_b2", "v_b3", "psi_b"), ("u", "v", "psi"))
    # the highest integrand degree in s is 6 (v^2 in the mass, v'^2 x^2 in K_d2): 4 points
    # integrate degree 7 exactly (full integration: this element does not need reduced integration
    # to avoid locking)
    quadrature_points = 4

    def shape_functions(self, s, length, section=None):
        s = np.atleast_1d(np.asarray(s, dtype=float))
        ones = np.ones_like(s)
        linear = (np.column_stack([1.0 - s, s]), np.column_stack([-ones, ones]))
        bubble2 = (s * (1.0 - s), 1.0 - 2.0 * s, -2.0 * ones)
        bubble3 = (s * (1.0 - s) * (1.0 - 2.0 * s), 1.0 - 6.0 * s + 6.0 * s**2, -6.0 + 12.0 * s)
        ends, u_b, v_b, psi_b = [0, 1, 2, 7, 8, 9], 3, (4, 5), 6

        def field(first_end_dof, bubbles, order):
            """Rows of a field with end DOFs at first_end_dof (+7) and the given bubbles."""
            out = np.zeros((s.size, 10))
            if order < 2:
                out[:, [ends[first_end_dof], ends[first_end_dof + 3]]] = linear[order]
            for dof, bubble in bubbles:
                out[:, dof] = bubble[order]
            return out / length**order

        u = [field(0, [(u_b, bubble2)], k) for k in (0, 1)]
        v = [field(1, [(v_b[0], bubble2), (v_b[1], bubble3)], k) for k in (0, 1, 2)]
        psi = [field(2, [(psi_b, bubble2)], k) for k in (0, 1)]
        return ShapeFunctions(u=u[0], u_x=u[1], v=v[0], v_x=v[1], v_xx=v[2], psi=psi[0], psi_x=psi[1])


class InterdependentTimoshenkoElement(_ShearDeformable):
    """Two nodes, (u, v, psi) each, 6 DOF: linear u, interdependent cubic v and quadratic psi."""

    name = "timoshenko-iie"
    description = "two-node Timoshenko beam, interdependent interpolation (Reddy 1997), 6 DOF"
    node_positions = (0.0, 1.0)
    dofs_per_node = (("u", "v", "psi"), ("u", "v", "psi"))
    # the highest integrand degree in s is 6 (v^2 in the mass, v'^2 x^2 in K_d2): 4 points
    # integrate degree 7 exactly
    quadrature_points = 4

    def _lateral_coefficients(self, length: float, section: Section) -> np.ndarray:
        """(4, 4): the cubic's coefficients a0..a3 from (v1, l psi1, v2, l psi2)."""
        half_phi = 0.5 * shear_parameter(length, section)
        conditions = np.array(
            [
                [1.0, 0.0, 0.0, 0.0],  # v(0)
                [0.0, 1.0, 0.0, half_phi],  # l psi(0)
                [1.0, 1.0, 1.0, 1.0],  # v(1)
                [0.0, 1.0, 2.0, 3.0 + half_phi],  # l psi(1)
            ]
        )
        return np.linalg.inv(conditions)

    def shape_functions(self, s, length, section=None):
        s = np.atleast_1d(np.asarray(s, dtype=float))
        coef = self._lateral_coefficients(length, section)
        half_phi = 0.5 * shear_parameter(length, section)
        ones, zeros = np.ones_like(s), np.zeros_like(s)
        # rows of (a0, a1, a2, a3) for v, v', v'', psi, psi' in the physical x
        basis = {
            "v": np.column_stack([ones, s, s**2, s**3]),
            "v_x": np.column_stack([zeros, ones, 2.0 * s, 3.0 * s**2]) / length,
            "v_xx": np.column_stack([zeros, zeros, 2.0 * ones, 6.0 * s]) / length**2,
            "psi": np.column_stack([zeros, ones, 2.0 * s, 3.0 * s**2 + half_phi]) / length,
        }
        basis["psi_x"] = basis["v_xx"]
        slope_scale = np.array([1.0, length, 1.0, length])  # psi DOFs are physical rotations
        lateral_dofs, axial_dofs = [1, 2, 4, 5], [0, 3]
        rows = {}
        for key, b in basis.items():
            full = np.zeros((s.size, 6))
            full[:, lateral_dofs] = (b @ coef) * slope_scale
            rows[key] = full
        u, u_x = np.zeros((s.size, 6)), np.zeros((s.size, 6))
        u[:, axial_dofs] = np.column_stack([1.0 - s, s])
        u_x[:, axial_dofs] = np.column_stack([-ones, ones]) / length
        return ShapeFunctions(u=u, u_x=u_x, **rows)


class EulerBernoulliLimit(BeamElement):
    """A shear-deformable element with its shear stiffness times :attr:`factor` and its rotary
    inertia divided by it: the same discretisation with the shear and rotary effects reduced to
    about 1 / factor of their size (both enter to first order in 1 / factor). ``fourbar regress``
    extrapolates to the Euler-Bernoulli limit from it and the element itself,
    Q_EB = (factor Q_factor - Q_1) / (factor - 1), to separate the element's physics from its
    discretisation. The factor is 10, not more: a penalty of 1000 spreads the links' fixed-interface
    eigenvalues over 4.6e14 and costs the eigen solvers digits (fem_core.substructure); the
    extrapolation leaves a second-order residue, 0.1 of the square of the relative effect."""

    factor = 10.0

    def __init__(self, element: BeamElement):
        self.element = element
        self.name = f"{element.name}@shear-x{self.factor:g}"
        self.description = f"{element.name} with kappa G A x {self.factor:g} and rho I / {self.factor:g}"
        self.node_positions = element.node_positions
        self.dofs_per_node = element.dofs_per_node
        self.quadrature_points = element.quadrature_points

    def _limit(self, section: Section | None) -> Section | None:
        if section is None:
            return None
        return dataclasses.replace(
            section,
            shear_stiffness=section.shear_stiffness * self.factor,
            rotary_inertia=section.rotary_inertia / self.factor,
        )

    def shape_functions(self, s, length, section=None):
        return self.element.shape_functions(s, length, section)

    def matrices(self, length: float, section: Section, x_offset: float = 0.0) -> ElementMatrices:
        return super().matrices(length, self._limit(section), x_offset)

    def energy_rows(self, length: float, section: Section, x_offset: float = 0.0):
        return super().energy_rows(length, self._limit(section), x_offset)


_LIMITS: dict[str, EulerBernoulliLimit] = {}

register_element(HierarchicalTimoshenkoElement())
register_element(InterdependentTimoshenkoElement())
