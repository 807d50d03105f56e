"""The sixth-order Magnus step with the (3,3) Pade approximant of the exponential, shared by the
modal (:mod:`.floquet`) and the nodal (:mod:`.nodal`) Floquet routes (docs/formulation.md
section 9).

Over a step of length h the generator A(phi) is sampled at the three Gauss points
c = 1/2 - sqrt(15)/10, 1/2, 1/2 + sqrt(15)/10 (Blanes, Casas & Ros 2000):

    a1 = h A(c2),  a2 = sqrt(15) h / 3 (A(c3) - A(c1)),  a3 = 10 h / 3 (A(c3) - 2 A(c2) + A(c1))
    Omega = a1 + a3/12 + [-20 a1 - a3 + [a1, a2], a2 - [a1, 2 a3 + [a1, a2]] / 60] / 240

and the step is r(Omega) = (I - Omega/2 + Omega^2/10 - Omega^3/120)^-1 (I + Omega/2 + Omega^2/10
+ Omega^3/120). With a Hamiltonian generator Omega is Hamiltonian and r(Omega) exactly
symplectic. Every function works on stacks of matrices (..., m, m).
"""

from __future__ import annotations

import numpy as np

GAUSS3 = (0.5 - np.sqrt(15.0) / 10.0, 0.5, 0.5 + np.sqrt(15.0) / 10.0)


def commutator(a, b):
    return a @ b - b @ a


def magnus_alphas(g1, g2, g3, h: float):
    """a1, a2, a3 from the generator at the three Gauss points of a step of length h."""
    return h * g2, (np.sqrt(15.0) * h / 3.0) * (g3 - g1), (10.0 * h / 3.0) * (g3 - 2.0 * g2 + g1)


def magnus_omega(a1, a2, a3):
    """The sixth-order Magnus exponent Omega of a step."""
    c12 = commutator(a1, a2)
    return a1 + a3 / 12.0 + commutator(-20.0 * a1 - a3 + c12, a2 - commutator(a1, 2.0 * a3 + c12) / 60.0) / 240.0


def pade33(omega):
    """The diagonal (3,3) Pade approximant of exp(Omega), for a stack of Omega."""
    n = omega.shape[-1]
    omega2 = omega @ omega
    even = omega2 / 10.0
    even += np.eye(n)
    odd = omega2 @ omega
    odd /= 120.0
    odd += 0.5 * omega
    return np.linalg.solve(even - odd, even + odd)


def magnus_steps(a1, a2, a3):
    """The step matrices r(Omega(a1, a2, a3))."""
    return pade33(magnus_omega(a1, a2, a3))
