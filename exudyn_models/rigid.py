"""Rigid-body motion of the four-bar for the Exudyn models, independent of ``fem_core``.

Only the position analysis (the loop-closure angles) is shared with ``fem_core``; everything
else here is derived separately so that the Exudyn model stays an independent referee:

* rates and accelerations from the loop closure written with complex numbers and solved by
  Cramer's rule;
* the *normal* (lateral) components of the rigid-body joint forces on each link, which the
  linear-stability mode cancels, from moment balances of single links and the crank torque from
  the rate of change of kinetic energy (tau w2 = dT/dt), so no global force system is solved.

All quantities are per unit crank speed (rates) or per w2^2 (accelerations, forces).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fem_core.kinematics import link_angles
from fem_core.mechanism import Mechanism


@dataclass(frozen=True)
class RigidState:
    """The rigidly moving mechanism at one crank angle, normalised by the crank speed.

    Angles phi (rad), rates w (= d phi_i / d phi2), accelerations g (= d^2 phi_i / d phi2^2) of
    crank (2), coupler (3), rocker (4); joint positions; and the normal components of the joint
    forces acting on each link, per w2^2, along each link's normal n_i = (-sin phi_i, cos phi_i):
    ``normal_force[(link, joint)]``.
    """

    phi: tuple[float, float, float]
    w: tuple[float, float, float]
    g: tuple[float, float, float]
    o23: tuple[float, float]
    o34: tuple[float, float]
    normal_force: dict
    axial_force: dict  # tensile force at each link's reference point (O12, O23, O41), per w2^2
    axial_acceleration: dict  # of the reference point along the link, per w2^2


def _rates(l2, l3, l4, p2, p3, p4):
    """Velocity and acceleration loop closure, L2 e^(i p2) + L3 e^(i p3) - L4 e^(i p4) = const,
    differentiated in phi2 and solved by Cramer's rule for (w3, w4) and (g3, g4)."""
    # i L2 e2 + i L3 w3 e3 - i L4 w4 e4 = 0 -> real and imaginary parts
    a11, a12 = -l3 * math.sin(p3), l4 * math.sin(p4)
    a21, a22 = l3 * math.cos(p3), -l4 * math.cos(p4)
    det = a11 * a22 - a12 * a21
    b1, b2 = l2 * math.sin(p2), -l2 * math.cos(p2)
    w3 = (b1 * a22 - a12 * b2) / det
    w4 = (a11 * b2 - b1 * a21) / det
    # second derivative: i L3 g3 e3 - L3 w3^2 e3 - i L4 g4 e4 + L4 w4^2 e4 - L2 e2 = 0
    c1 = l2 * math.cos(p2) + l3 * w3**2 * math.cos(p3) - l4 * w4**2 * math.cos(p4)
    c2 = l2 * math.sin(p2) + l3 * w3**2 * math.sin(p3) - l4 * w4**2 * math.sin(p4)
    g3 = (c1 * a22 - a12 * c2) / det
    g4 = (a11 * c2 - c1 * a21) / det
    return w3, w4, g3, g4


def rigid_state(mech: Mechanism, phi2: float) -> RigidState:
    """Rigid-body state at crank angle ``phi2`` (rad)."""
    l2, l3, l4 = mech.crank.length, mech.coupler.length, mech.rocker.length
    p3, p4 = (float(a) for a in link_angles(mech, phi2))
    p2 = float(phi2)
    w3, w4, g3, g4 = _rates(l2, l3, l4, p2, p3, p4)
    m2, m3, m4 = mech.crank.mass, mech.coupler.mass, mech.rocker.mass
    m23, m34 = mech.pin_masses.crank_coupler, mech.pin_masses.coupler_rocker
    # acceleration of O23 (crank at constant speed): -L2 e2; its normal component on the coupler
    a_a_n3 = -l2 * math.sin(p2 - p3)
    # rocker about the fixed O41: L4 F34r_n = (m4 L4^2 / 3) g4; normal balance F41_n + F34r_n = m4 L4/2 g4
    f34r = m4 * l4 * g4 / 3.0
    f41 = m4 * l4 * g4 / 2.0 - f34r
    # coupler about the moving O23: L3 F34l_n = (m3 L3^2 / 3) g3 + m3 L3/2 (a_A . n3)
    f34l = m3 * l3 * g3 / 3.0 + 0.5 * m3 * a_a_n3
    f23l = m3 * (a_a_n3 + 0.5 * l3 * g3) - f34l
    # crank: tau + L2 F23c_n = 0 and tau = dT/dphi2 = sum m v.a + I w alpha (per w2^3)
    v_a = (-l2 * math.sin(p2), l2 * math.cos(p2))
    a_a = (-l2 * math.cos(p2), -l2 * math.sin(p2))
    e3, n3 = (math.cos(p3), math.sin(p3)), (-math.sin(p3), math.cos(p3))
    v_g3 = (v_a[0] + 0.5 * l3 * w3 * n3[0], v_a[1] + 0.5 * l3 * w3 * n3[1])
    a_g3 = (a_a[0] + 0.5 * l3 * (g3 * n3[0] - w3**2 * e3[0]), a_a[1] + 0.5 * l3 * (g3 * n3[1] - w3**2 * e3[1]))
    v_b = (v_a[0] + l3 * w3 * n3[0], v_a[1] + l3 * w3 * n3[1])
    a_b = (a_a[0] + l3 * (g3 * n3[0] - w3**2 * e3[0]), a_a[1] + l3 * (g3 * n3[1] - w3**2 * e3[1]))
    dot = lambda u, v: u[0] * v[0] + u[1] * v[1]  # noqa: E731
    power = (
        m3 * dot(v_g3, a_g3)
        + m3 * l3**2 / 12.0 * w3 * g3
        + m4 * l4**2 / 3.0 * w4 * g4
        + m23 * dot(v_a, a_a)
        + m34 * dot(v_b, a_b)
    )  # the crank turns uniformly: no term
    f23c = -power / l2
    o23 = (l2 * math.cos(p2), l2 * math.sin(p2))
    o34 = (o23[0] + l3 * e3[0], o23[1] + l3 * e3[1])
    # Axial components, link by link: at O34 the pin particle links the coupler's and the
    # rocker's forces, -F34l - F34r = m34 a_B, whose normal parts are known: solve the 2 x 2 for
    # the two axial parts; then each link's force balance gives its other end.
    e2 = (math.cos(p2), math.sin(p2))
    e4, n4 = (math.cos(p4), math.sin(p4)), (-math.sin(p4), math.cos(p4))
    rhs = (-m34 * a_b[0] - f34l * n3[0] - f34r * n4[0], -m34 * a_b[1] - f34l * n3[1] - f34r * n4[1])
    det = e3[0] * e4[1] - e4[0] * e3[1]
    t34l = (rhs[0] * e4[1] - e4[0] * rhs[1]) / det
    t34r = (e3[0] * rhs[1] - rhs[0] * e3[1]) / det
    f34l_vec = (t34l * e3[0] + f34l * n3[0], t34l * e3[1] + f34l * n3[1])
    f34r_vec = (t34r * e4[0] + f34r * n4[0], t34r * e4[1] + f34r * n4[1])
    f23l_vec = (m3 * a_g3[0] - f34l_vec[0], m3 * a_g3[1] - f34l_vec[1])
    f23c_vec = (-f23l_vec[0] - m23 * a_a[0], -f23l_vec[1] - m23 * a_a[1])
    a_g2 = (0.5 * a_a[0], 0.5 * a_a[1])
    f12_vec = (m2 * a_g2[0] - f23c_vec[0], m2 * a_g2[1] - f23c_vec[1])
    a_g4 = (0.5 * l4 * (g4 * n4[0] - w4**2 * e4[0]), 0.5 * l4 * (g4 * n4[1] - w4**2 * e4[1]))
    f41_vec = (m4 * a_g4[0] - f34r_vec[0], m4 * a_g4[1] - f34r_vec[1])
    return RigidState(
        phi=(p2, p3, p4),
        w=(1.0, w3, w4),
        g=(0.0, g3, g4),
        o23=o23,
        o34=o34,
        normal_force={
            ("crank", "O23"): f23c,
            ("coupler", "O23"): f23l,
            ("coupler", "O34"): f34l,
            ("rocker", "O34"): f34r,
            ("rocker", "O41"): f41,
        },
        # tensile force at the reference point: minus the axial component of the force there
        axial_force={"crank": -dot(f12_vec, e2), "coupler": -dot(f23l_vec, e3), "rocker": -dot(f41_vec, e4)},
        axial_acceleration={"crank": 0.0, "coupler": dot(a_a, e3), "rocker": 0.0},
    )


def axial_force(mech: Mechanism, state: RigidState, link: str, x):
    """Rigid-body axial force N(x) along a link, per w2^2 (equilibrium of the segment [0, x])."""
    rho_a = getattr(mech, link).mass_per_length
    w = state.w[("crank", "coupler", "rocker").index(link)]
    return state.axial_force[link] + rho_a * state.axial_acceleration[link] * x - 0.5 * rho_a * w**2 * x**2


def elongation(mech: Mechanism, state: RigidState, link: str, x):
    """Axial displacement u(x) = int_0^x N / EA of a flexible link under the rigid-body axial force,
    per w2^2 (zero for a rigid link)."""
    lk = getattr(mech, link)
    if lk.rigid:
        return 0.0 * x
    rho_a = lk.mass_per_length
    w = state.w[("crank", "coupler", "rocker").index(link)]
    return (
        state.axial_force[link] * x + 0.5 * rho_a * state.axial_acceleration[link] * x**2 - rho_a * w**2 * x**3 / 6.0
    ) / lk.axial_stiffness


def normal_acceleration(mech: Mechanism, state: RigidState, link: str):
    """(c0, c1) with the rigid-body normal acceleration of the link's material points
    a . n_i = c0 + c1 x (per w2^2), x the link coordinate from its reference point."""
    p2, p3, _ = state.phi
    if link == "crank":
        return 0.0, 0.0
    if link == "coupler":
        return -mech.crank.length * math.sin(p2 - p3), state.g[1]
    return 0.0, state.g[2]
