"""Rigid-body dynamic force analysis at constant crank speed (docs/formulation.md section 5).

Links 2-4 and the pin masses are treated as rigid. Newton-Euler for the crank, coupler and
rocker (3 equations each) and for the two pin particles (2 each) gives 13 linear equations in the
pin forces (O12, both sides of O23 and of O34, O41) and the crank torque. The pin masses are
particles of their own, between the links they join, so a link's internal axial force just
inside its ends does not depend on which link one imagines carrying the pin mass.

Everything is proportional to w2^2 and is returned per w2^2 ("normalised").

From the forces, for each link: the tensile axial force at its reference point Pbar_o
(x = 0 at O12, O23, O41) and the axial acceleration of the reference point abar_ox, which fix
the axial force N(x) = w2^2 (Pbar_o + rhoA abar_ox x - 1/2 rhoA w~^2 x^2) of the paper's eq. (8).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kinematics import kinematics
from .mechanism import LINK_NAMES, Mechanism


def _e(angle):
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def _perp(angle):
    return np.stack([-np.sin(angle), np.cos(angle)], axis=-1)


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


@dataclass(frozen=True)
class ForceAnalysis:
    """Normalised (per w2^2) rigid-body forces at crank angles ``phi2``.

    Attributes
    ----------
    axial_force : dict link -> (N,) tensile axial force at the link's reference point, Pbar_o
    axial_acceleration : dict link -> (N,) axial acceleration of the reference point, abar_ox
    rates, accelerations : dict link -> (N,) w~_i and g_i
    joint_forces : dict name -> (N, 2) forces in the ground frame: "O12" ground on crank,
        "O23 crank" / "O23 coupler" pin particle on crank / coupler, "O34 coupler" /
        "O34 rocker", "O41" ground on rocker
    crank_torque : (N,) torque of the shaft on the crank
    kinetic_energy : (N,) rigid-body kinetic energy (per w2^2)
    """

    phi2: np.ndarray
    axial_force: dict
    axial_acceleration: dict
    rates: dict
    accelerations: dict
    joint_forces: dict
    crank_torque: np.ndarray
    kinetic_energy: np.ndarray

    def axial_force_distribution(self, mech: Mechanism, link_name: str, x) -> np.ndarray:
        """N(x) / w2^2 along a link, (N_phi, len(x)): Pbar_o + rhoA abar_ox x - 1/2 rhoA w~^2 x^2."""
        link = getattr(mech, link_name)
        x = np.asarray(x, dtype=float)[None, :]
        rho_a = link.mass_per_length
        return (
            self.axial_force[link_name][:, None]
            + rho_a * self.axial_acceleration[link_name][:, None] * x
            - 0.5 * rho_a * self.rates[link_name][:, None] ** 2 * x**2
        )


def _rigid_bodies(mech: Mechanism, e2, e3, e4, pin_mass_carriers):
    """Mass, mass centre (relative to the point used for moments) and inertia there of each
    link, and the pin particles; ``pin_mass_carriers`` lumps the pin masses into links."""
    l2, l3, l4 = mech.crank.length, mech.coupler.length, mech.rocker.length
    m2, m3, m4 = mech.crank.mass, mech.coupler.mass, mech.rocker.mass
    m23, m34 = mech.pin_masses.crank_coupler, mech.pin_masses.coupler_rocker
    bodies = {
        "crank": dict(m=m2, c=0.5 * l2 * e2, i=m2 * l2**2 / 3.0),  # about O12
        "coupler": dict(m=m3, c=0.5 * l3 * e3, i=m3 * l3**2 / 3.0),  # about O23
        "rocker": dict(m=m4, c=0.5 * l4 * e4, i=m4 * l4**2 / 3.0),  # about O41
    }
    particles = {"O23": m23, "O34": m34}
    if pin_mass_carriers is not None:
        c23, c34 = pin_mass_carriers
        offsets = {
            ("crank", "O23"): l2 * e2,
            ("coupler", "O23"): 0.0 * e3,
            ("coupler", "O34"): l3 * e3,
            ("rocker", "O34"): l4 * e4,
        }
        for carrier, joint, mass in ((c23, "O23", m23), (c34, "O34", m34)):
            if mass == 0.0:
                continue
            body = bodies[carrier]
            off = offsets[(carrier, joint)]
            total = body["m"] + mass
            body["c"] = (body["m"] * body["c"] + mass * off) / total
            body["i"] = body["i"] + mass * np.sum(off * off, axis=-1)
            body["m"] = total
            particles[joint] = 0.0
    return bodies, particles


def _acc_about(body_c, w, g, base):
    """Acceleration of a body point at ``body_c`` from a point with acceleration ``base``."""
    perp_c = np.stack([-body_c[:, 1], body_c[:, 0]], axis=-1)
    return base + g[:, None] * perp_c - (w**2)[:, None] * body_c


def _equilibrium(kin, bodies, particles, r_a, lb, lr, acc_a, acc_b):
    """The 13 equations of motion of the three links and two pin particles, A x = b, for the
    unknowns F12(2) F23c(2) F23l(2) F34l(2) F34r(2) F41(2) tau(1) (per w2^2)."""
    n = r_a.shape[0]
    ones, zeros = np.ones(n), np.zeros(n)
    w3, w4, g3, g4 = kin.w3, kin.w4, kin.g3, kin.g4
    acc_c2 = _acc_about(bodies["crank"]["c"], ones, zeros, 0.0)
    acc_c3 = _acc_about(bodies["coupler"]["c"], w3, g3, acc_a)
    acc_c4 = _acc_about(bodies["rocker"]["c"], w4, g4, 0.0)
    a = np.zeros((n, 13, 13))
    b = np.zeros((n, 13))
    eye = np.eye(2)
    # crank: F12 + F23c = m a_c ; tau + r_a x F23c = dH_O12/dt = I_O12 alpha2 + m c x a_O12 = 0
    a[:, 0:2, 0:2] = eye
    a[:, 0:2, 2:4] = eye
    b[:, 0:2] = bodies["crank"]["m"] * acc_c2
    a[:, 2, 2] = -r_a[:, 1]
    a[:, 2, 3] = r_a[:, 0]
    a[:, 2, 12] = 1.0
    # coupler: F23l + F34l = m a_c ; about O23 (moving): (r_b - r_a) x F34l = I_O23 g3 + m c x a_O23
    a[:, 3:5, 4:6] = eye
    a[:, 3:5, 6:8] = eye
    b[:, 3:5] = bodies["coupler"]["m"] * acc_c3
    a[:, 5, 6] = -lb[:, 1]
    a[:, 5, 7] = lb[:, 0]
    b[:, 5] = bodies["coupler"]["i"] * g3 + bodies["coupler"]["m"] * _cross(bodies["coupler"]["c"], acc_a)
    # rocker: F34r + F41 = m a_c ; about O41 (fixed): (r_b - r_o41) x F34r = I_O41 g4
    a[:, 6:8, 8:10] = eye
    a[:, 6:8, 10:12] = eye
    b[:, 6:8] = bodies["rocker"]["m"] * acc_c4
    a[:, 8, 8] = -lr[:, 1]
    a[:, 8, 9] = lr[:, 0]
    b[:, 8] = bodies["rocker"]["i"] * g4
    # pin particles: -F23c - F23l = m23 a_A ; -F34l - F34r = m34 a_B
    a[:, 9:11, 2:4] = -eye
    a[:, 9:11, 4:6] = -eye
    b[:, 9:11] = particles["O23"] * acc_a
    a[:, 11:13, 6:8] = -eye
    a[:, 11:13, 8:10] = -eye
    b[:, 11:13] = particles["O34"] * acc_b
    return a, b


def _kinetic_energy(mech: Mechanism, kin, bodies, particles, p3):
    """Kinetic energy (per w2^2) of the bodies about their own points and of the particles."""
    l2, l3 = mech.crank.length, mech.coupler.length
    w3, w4 = kin.w3, kin.w4
    v_a = l2 * _perp(kin.phi2)
    kinetic = 0.5 * bodies["crank"]["i"] + 0.5 * bodies["rocker"]["i"] * w4**2
    c3 = bodies["coupler"]["c"]
    v_c3 = v_a + w3[:, None] * np.stack([-c3[:, 1], c3[:, 0]], axis=-1)
    i_c3 = bodies["coupler"]["i"] - bodies["coupler"]["m"] * np.sum(c3 * c3, axis=-1)
    kinetic = kinetic + 0.5 * bodies["coupler"]["m"] * np.sum(v_c3**2, axis=-1) + 0.5 * i_c3 * w3**2
    v_b = v_a + l3 * w3[:, None] * p3
    return kinetic + 0.5 * particles["O23"] * np.sum(v_a**2, axis=-1) + 0.5 * particles["O34"] * np.sum(v_b**2, axis=-1)


def force_analysis(mech: Mechanism, phi2, pin_mass_carriers=None) -> ForceAnalysis:
    """Rigid-body force analysis at crank angles ``phi2`` (rad), per w2^2.

    ``pin_mass_carriers``: None (default) treats each pin mass as a particle between the two
    links; ("crank" | "coupler", "coupler" | "rocker") instead lumps each pin mass into that
    link's rigid body (its mass centre and inertia). Both describe the same mechanism, so the
    axial forces inside the links come out the same; a test checks it.
    """
    phi2 = np.atleast_1d(np.asarray(phi2, dtype=float))
    kin = kinematics(mech, phi2)
    l2, l3 = mech.crank.length, mech.coupler.length
    m23 = mech.pin_masses.crank_coupler
    e2, e3, e4 = _e(kin.phi2), _e(kin.phi3), _e(kin.phi4)
    p3 = _perp(kin.phi3)
    # Positions relative to O12 and accelerations (per w2^2; crank: w~ = 1, g = 0).
    r_a = l2 * e2
    r_b = r_a + l3 * e3
    r_o41 = np.array([mech.ground_length, 0.0])
    acc_a = -l2 * e2
    acc_b = acc_a + l3 * (kin.g3[:, None] * p3 - (kin.w3**2)[:, None] * e3)
    bodies, particles = _rigid_bodies(mech, e2, e3, e4, pin_mass_carriers)
    a, b = _equilibrium(kin, bodies, particles, r_a, r_b - r_a, r_b - r_o41, acc_a, acc_b)
    x = np.linalg.solve(a, b[..., None])[..., 0]
    forces = {
        "O12": x[:, 0:2],
        "O23 crank": x[:, 2:4],
        "O23 coupler": x[:, 4:6],
        "O34 coupler": x[:, 6:8],
        "O34 rocker": x[:, 8:10],
        "O41": x[:, 10:12],
    }
    # Tensile axial force at each link's reference point: minus the axial component of the
    # force applied there (equilibrium of the segment [0, x]).
    axial_force = {
        "crank": -np.sum(forces["O12"] * e2, axis=-1),
        "coupler": -np.sum(forces["O23 coupler"] * e3, axis=-1),
        "rocker": -np.sum(forces["O41"] * e4, axis=-1),
    }
    if pin_mass_carriers is not None and pin_mass_carriers[0] == "coupler" and m23 > 0.0:
        # With a lumped pin mass at a link's reference end, the force "at the reference point"
        # acts on the particle; the link material just inside feels it minus the particle's
        # inertia. Report the force inside the material, comparable with the particle model.
        axial_force["coupler"] = -np.sum((forces["O23 coupler"] - m23 * acc_a) * e3, axis=-1)
    zeros = np.zeros(phi2.size)
    return ForceAnalysis(
        phi2=phi2,
        axial_force=axial_force,
        axial_acceleration={"crank": zeros, "coupler": np.sum(acc_a * e3, axis=-1), "rocker": zeros},
        rates=dict(zip(LINK_NAMES, kin.rates, strict=True)),
        accelerations=dict(zip(LINK_NAMES, kin.accelerations, strict=True)),
        joint_forces=forces,
        crank_torque=x[:, 12],
        kinetic_energy=_kinetic_energy(mech, kin, bodies, particles, p3),
    )
