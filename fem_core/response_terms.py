"""The two terms of the forced response's equation (R1) that come from the mechanism rather
than from the modal model (docs/formulation.md section 23): the d'Alembert load of the
rigid-body motion on the link DOFs, and the viscous damping that scales with 1 / w2."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .assembly import ReducedSystem
from .errors import FourbarInputError
from .kinematics import kinematics
from .modal import ModalModel, link_motion


# ------------------------------------------------------------------------------ the load
def reference_normal_acceleration(system: ReducedSystem, phi2) -> dict:
    """abar_on per link, (N,) each: the normal acceleration (per w2^2) of each link's reference
    point in its own frame; 0 for crank and rocker, -L2 sin(phi2 - phi3) for the coupler."""
    phi2 = np.atleast_1d(np.asarray(phi2, dtype=float))
    kin = kinematics(system.mechanism, phi2)
    zeros = np.zeros(phi2.size)
    return {"crank": zeros, "coupler": -system.mechanism.crank.length * np.sin(phi2 - kin.phi3), "rocker": zeros}


def _load_integrals(lm) -> tuple[np.ndarray, ...]:
    """int rhoA N_u^T, int rhoA x N_u^T, int rhoA N_v^T, int rhoA x N_v^T and int rhoI N_psi^T
    (None without a section rotation) over a link (Gauss points of each element: exact, the
    integrands have at most the mass matrix's degree)."""
    gauss_s, gauss_w = np.polynomial.legendre.leggauss(lm.element.quadrature_points)
    le = lm.length / lm.n_elements
    x = np.concatenate([e * le + 0.5 * (gauss_s + 1.0) * le for e in range(lm.n_elements)])
    weight = np.tile(0.5 * gauss_w * le, lm.n_elements)
    rho_a = weight * lm.link.mass_per_length
    sf = lm.rows(x)
    rotary = None
    if lm.matrices.rotary_mass is not None:
        rotary = (weight * lm.link.rotary_inertia) @ sf.rotation
    return rho_a @ sf.u, (rho_a * x) @ sf.u, rho_a @ sf.v, (rho_a * x) @ sf.v, rotary


def inertia_load(system: ReducedSystem, phi2) -> np.ndarray:
    """The d'Alembert load of the rigid-body motion on the link DOFs, per w2^2: Fbar (N, n_full)
    (module docstring)."""
    phi2 = np.atleast_1d(np.asarray(phi2, dtype=float))
    motion = link_motion(system, phi2)
    normal = reference_normal_acceleration(system, phi2)
    load = np.zeros((phi2.size, system.n_full))
    for lm in system.links:
        name = lm.name
        rate2, g = motion.rate[name] ** 2, motion.acceleration[name]
        axial, across = motion.axial_acceleration[name], normal[name]
        fu0, fu1, fv0, fv1, f_rotary = _load_integrals(lm)
        part = -(np.outer(axial, fu0) - np.outer(rate2, fu1) + np.outer(across, fv0) + np.outer(g, fv1))
        if f_rotary is not None:  # the sections' rotary inertia under the link's angular acceleration
            part -= np.outer(g, f_rotary)
        for pm in lm.point_masses:
            n_u, n_v = lm.translation(pm.x)
            part -= pm.mass * (np.outer(axial - rate2 * pm.x, n_u) + np.outer(across + g * pm.x, n_v))
        load[:, system.link_slices[name]] = part
    return load


# ------------------------------------------------------------------------------ damping
@dataclass(frozen=True)
class ViscousDamping:
    """A damping term of (R1) that scales with 1/w2: (1/w2) (velocity(phi2) f' + displacement(phi2) f),
    both sampled (N, m, m) at the modal model's angles. ``beta``: the stiffness-proportional
    beta (s) it stands for, where it is one (0 otherwise); ``label`` says what it is."""

    velocity: np.ndarray
    displacement: np.ndarray
    label: str
    beta: float = 0.0

    @classmethod
    def stiffness_proportional(cls, modal: ModalModel, beta: float) -> ViscousDamping:
        """D = beta K on the link DOFs (docs/formulation.md section 15)."""
        beta = float(beta)
        if not (np.isfinite(beta) and beta >= 0.0):
            raise FourbarInputError(f"damping = {beta!r}: must be zero or positive (s)")
        return cls(beta * modal.damping_c, beta * modal.damping_p, f"beta K, beta = {beta:g} s", beta)

    @classmethod
    def modal_ratio(cls, modal: ModalModel, ratio) -> ViscousDamping:
        """A damping ratio per retained mode (a scalar or one per mode): 2 zeta_j w_n,j(phi2) / w2 on
        f_j' in (R1), w_n,j(phi2) the frozen-configuration frequency."""
        ratio = np.broadcast_to(np.asarray(ratio, dtype=float), (modal.n_modes,))
        if not np.all(np.isfinite(ratio) & (ratio >= 0.0)):
            raise FourbarInputError(f"damping ratio = {ratio.tolist()!r}: must be zero or positive")
        omega = np.sqrt(np.maximum(np.diagonal(modal.lam, axis1=1, axis2=2), 0.0))
        velocity = np.zeros_like(modal.lam)
        idx = np.arange(modal.n_modes)
        velocity[:, idx, idx] = 2.0 * ratio * omega
        return cls(velocity, np.zeros_like(velocity), f"modal damping ratio {ratio.tolist()}")
