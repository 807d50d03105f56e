"""A user-defined element for flexible-fourbar, written from scratch: the classical two-node beam
(linear axial, cubic Hermite lateral, 6 DOF) in closed form.

It lives outside the package and reaches every command by its path or module name:

    fourbar regress --element examples/hermite_element.py:HermiteElement
    fourbar critical-speeds case1 --element examples/hermite_element.py:HermiteElement

An element declares its nodes (fractions of its length), the DOFs each node carries, how many
Gauss points integrate its matrices exactly, and its shape functions: the rows that give u, u',
v, v', v'' (and, for a shear-deformable element, the section rotation psi and psi') from the
element's DOF vector, at normalised positions s = x / l. fem_core integrates the mass,
gyroscopic, stiffness and geometric matrices from them (fem_core/elements.py).
"""

import numpy as np

from fem_core.elements import BeamElement, ShapeFunctions


class HermiteElement(BeamElement):
    name = "my-hermite"
    description = "two-node Hermite beam in closed form (an example of a user-defined element)"
    node_positions = (0.0, 1.0)
    dofs_per_node = (("u", "v", "theta"), ("u", "v", "theta"))  # theta = dv/dx
    quadrature_points = 4  # the mass and K_d2 integrands have degree 6 in s: 4 points are exact

    def shape_functions(self, s, length, section=None):
        s = np.atleast_1d(np.asarray(s, dtype=float))
        one, zero, h = np.ones_like(s), np.zeros_like(s), length
        # DOF order: u1 v1 theta1 u2 v2 theta2; theta columns carry the factor h (physical slopes)
        u = np.column_stack([1 - s, zero, zero, s, zero, zero])
        u_x = np.column_stack([-one, zero, zero, one, zero, zero]) / h
        v = np.column_stack(
            [zero, 1 - 3 * s**2 + 2 * s**3, h * (s - 2 * s**2 + s**3), zero, 3 * s**2 - 2 * s**3, h * (s**3 - s**2)]
        )
        v_x = np.column_stack(
            [zero, (6 * s**2 - 6 * s) / h, 1 - 4 * s + 3 * s**2, zero, (6 * s - 6 * s**2) / h, 3 * s**2 - 2 * s]
        )
        v_xx = np.column_stack([zero, (12 * s - 6) / h**2, (6 * s - 4) / h, zero, (6 - 12 * s) / h**2, (6 * s - 2) / h])
        return ShapeFunctions(u=u, u_x=u_x, v=v, v_x=v_x, v_xx=v_xx)
