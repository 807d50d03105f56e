"""Motion-dependent matrices and the modal reduction (paper eq. 22 and 28-32).

At constant crank speed w2 each link obeys, in its rotating frame (docs/formulation.md section 2),

    M q'' + w2 Gbar q' + (K + w2^2 Kbar) q = 0        (time derivatives)
    Gbar = 2 w~ G,   Kbar = S (Pbar_o K_d0 + abar_ox K_d1 - w~^2 K_d2) - w~^2 M + g G

where S = 1 is the physical axial force (``axial_force_scale`` is a research knob that scales
the rigid-body axial force N(x), nothing else; ``force_analysis_scale`` (S_P, S_a) is another,
on the two parts of N(x) that come from the rigid-body force analysis only:
Pbar_o -> S_P Pbar_o and abar_ox -> S_a abar_ox, docs/formulation.md section 20).
With q_full = T(phi2) q_r (eq. 17-22):

    M_r q_r'' + w2 Gbar_r q_r' + (K_r + w2^2 Kbar_r) q_r = 0
    Gbar_r = T^T Gbar T + 2 T^T M T',   Kbar_r = T^T Kbar T + T^T M T'' + T^T Gbar T'

and with q_r = Phi(phi2) f, Phi the tracked mass-normalised modes (eq. 28-31), in the crank angle

    f'' + (1/w2^2) Lambda f + e C f' + e P f = 0                                       (eq. 32)
    C = Phi^T Gbar_r Phi + 2 Phi^T M_r Phi',   P = Phi^T Kbar_r Phi + Phi^T M_r Phi'' + Phi^T Gbar_r Phi'.

They are evaluated in link coordinates, psi = T Phi, where the link matrices are constant:
C = 2 psi^T M psi' + psi^T Gbar psi and P = psi^T M psi'' + psi^T Gbar psi' + psi^T Kbar psi, with
psi' = T' Phi + T Phi' and psi'' = T'' Phi + 2 T' Phi' + T Phi'' (algebraically the same).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import fourier
from .assembly import ReducedSystem
from .eigen import EigenSweep, eigen_sweep
from .errors import FourbarInputError
from .forces import force_analysis
from .mechanism import LINK_NAMES
from .threads import single_threaded_blas


@dataclass(frozen=True)
class LinkMotion:
    """Per-link scalars of the motion terms at angles phi2 (each (N,)): w~, g, Pbar_o, abar_ox."""

    rate: dict
    acceleration: dict
    axial_force: dict
    axial_acceleration: dict


def link_motion(system: ReducedSystem, phi2) -> LinkMotion:
    """The normalised rigid-body scalars that enter Gbar and Kbar of each link."""
    fa = force_analysis(system.mechanism, phi2)
    return LinkMotion(
        rate=fa.rates,
        acceleration=fa.accelerations,
        axial_force=fa.axial_force,
        axial_acceleration=fa.axial_acceleration,
    )


def force_analysis_scales(force_analysis_scale) -> tuple[float, float]:
    """(S_P, S_a) from ``force_analysis_scale``: one number for both, or a pair (joint force
    Pbar_o, axial acceleration abar_ox). Each must be finite and >= 0."""
    pair = np.broadcast_to(np.asarray(force_analysis_scale, dtype=float), (2,))
    if not np.all(np.isfinite(pair)) or np.any(pair < 0.0):
        raise FourbarInputError(f"force_analysis_scale = {force_analysis_scale!r}: needs finite values >= 0")
    return float(pair[0]), float(pair[1])


def _link_terms(system: ReducedSystem, motion: LinkMotion, axial_force_scale: float, force_analysis_scale=1.0):
    """For each link: (slice, [(coefficient (N,), constant matrix)] for Gbar, same for Kbar).

    Multiplying by scales of exactly 1.0 leaves every coefficient bit-identical, so the physical
    model is the knobs' default and not an approximation of it."""
    s_joint, s_acc = force_analysis_scales(force_analysis_scale)
    out = []
    for lm in system.links:
        name = lm.name
        mats = lm.matrices
        w, g = motion.rate[name], motion.acceleration[name]
        s = axial_force_scale
        gbar = [(2.0 * w, mats.gyroscopic)]
        kbar = [
            (s * (s_joint * motion.axial_force[name]), mats.geometric_force),
            (s * (s_acc * motion.axial_acceleration[name]), mats.geometric_acceleration),
            (-s * w**2, mats.geometric_centrifugal),
            (-(w**2), mats.translational_mass),  # no centrifugal term on a section's rotation
            (g, mats.gyroscopic),
        ]
        out.append((system.link_slices[name], gbar, kbar))
    return out


def motion_matrices_full(system: ReducedSystem, phi2, axial_force_scale: float = 1.0, force_analysis_scale=1.0):
    """Gbar and Kbar over the link DOFs q_full, batched over ``phi2``: (N, n_full, n_full)."""
    phi2 = np.atleast_1d(np.asarray(phi2, dtype=float))
    motion = link_motion(system, phi2)
    gbar = np.zeros((phi2.size, system.n_full, system.n_full))
    kbar = np.zeros_like(gbar)
    for sl, gterms, kterms in _link_terms(system, motion, axial_force_scale, force_analysis_scale):
        for target, terms in ((gbar, gterms), (kbar, kterms)):
            for coef, mat in terms:
                target[:, sl, sl] += coef[:, None, None] * mat
    return gbar, kbar


def reduced_motion_matrices(system: ReducedSystem, phi2, axial_force_scale: float = 1.0, force_analysis_scale=1.0):
    """Gbar_r(phi2) and Kbar_r(phi2) of the paper's eq. (22), (N, n, n) each."""
    s, s1, s2 = system.dependent_map(phi2, 2)
    mass = system.full_matrix("mass")
    gbar, kbar = motion_matrices_full(system, phi2, axial_force_scale, force_analysis_scale)
    t, t1, t2 = (s, True), (s1, False), (s2, False)
    g_r = system.project(gbar, t, t) + 2.0 * system.project(mass, t, t1)
    k_r = system.project(kbar, t, t) + system.project(mass, t, t2) + system.project(gbar, t, t1)
    return g_r, k_r


@dataclass
class ModalModel:
    """The reduced periodic system of eq. (32), sampled at phi2_k = 2 pi k / N.

    Attributes
    ----------
    phi2 : (N,)
    lam : (N, m, m) Lambda = diag(w_n^2) (rad^2/s^2)
    c, p : (N, m, m) the gyroscopic-like and stiffness-like coefficient matrices (dimensionless)
    sweep : the EigenSweep the modes come from
    link_energy_share : (m, 3) each mode's kinetic-energy share per link (crank, coupler,
        rocker), averaged over the cycle
    derivative : "five-point" or "spectral"
    axial_force_scale : the factor on the rigid-body axial force (1 = physical)
    force_analysis_scale : (S_P, S_a), the factors on the force analysis' Pbar_o and abar_ox
        only ((1, 1) = physical; docs/formulation.md section 20)
    damping_c, damping_p : (N, m, m) Psi^T K Psi (= lam) and Psi^T K Psi', with Psi the modes
        over all link DOFs and K the links' elastic stiffness: stiffness-proportional material
        damping D = beta K adds (beta / w) (damping_c f' + damping_p f) to eq. (32)
    """

    phi2: np.ndarray
    lam: np.ndarray
    c: np.ndarray
    p: np.ndarray
    sweep: EigenSweep
    link_energy_share: np.ndarray
    derivative: str
    axial_force_scale: float
    lagrangian_defect: float = 0.0
    force_analysis_scale: tuple[float, float] = (1.0, 1.0)
    damping_c: np.ndarray | None = None
    damping_p: np.ndarray | None = None

    @property
    def n_modes(self) -> int:
        return self.c.shape[1]


def lagrangian_defect(c: np.ndarray, p: np.ndarray) -> float:
    """How far (C, P) are from an exactly Lagrangian system: the larger of
    max |C + C^T| / max |C| and max |skew(P) - C'/2| / max |P|.

    Eq. (32) is the Galerkin projection of a Lagrangian system onto a phi-dependent basis, so the
    exact C is skew-symmetric (psi^T M psi' is skew because psi^T M psi = I) and the skew part of
    P equals C'/2. Numerical mode derivatives break both at the level of the mode shapes'
    round-off amplified by differentiation (~1e-5 here).
    """
    skew_c = 0.5 * (c - np.swapaxes(c, 1, 2))
    skew_p = 0.5 * (p - np.swapaxes(p, 1, 2))
    dc = fourier.derivative(skew_c, 1, "spectral")
    return max(
        float(np.max(np.abs(c + np.swapaxes(c, 1, 2))) / np.max(np.abs(c))),
        float(np.max(np.abs(skew_p - 0.5 * dc)) / np.max(np.abs(p))),
    )


def enforce_lagrangian(c: np.ndarray, p: np.ndarray):
    """(C, P) with the identities of the exact equations imposed: C <- skew(C),
    skew(P) <- C'/2 (spectral derivative). A denoising of the numerical derivatives: it keeps
    the stable multipliers of eq. (32) exactly on the unit circle (Floquet, Hill), where the
    raw coefficients would put them off it by about the defect."""
    skew_c = 0.5 * (c - np.swapaxes(c, 1, 2))
    sym_p = 0.5 * (p + np.swapaxes(p, 1, 2))
    dc = fourier.derivative(skew_c, 1, "spectral")
    return skew_c, sym_p + 0.5 * dc


def _link_shapes(system: ReducedSystem, modes: np.ndarray, phi2: np.ndarray, derivative: str):
    """psi = T(phi2) X and its first two phi2-derivatives in link coordinates, (N, n_full, m)
    each, from the independent-coordinate modes X (eq. 27 for the derivatives of X)."""
    d1 = fourier.derivative(modes, 1, derivative)
    d2 = fourier.derivative(modes, 2, derivative)
    s, s1, s2 = system.dependent_map(phi2, 2)
    psi = system.mapped(modes, s)
    psi1 = system.mapped(d1, s) + system.mapped(modes, s1, False)
    psi2 = system.mapped(d2, s) + 2.0 * system.mapped(d1, s1, False) + system.mapped(modes, s2, False)
    return psi, psi1, psi2


@single_threaded_blas
def modal_model(
    system: ReducedSystem,
    n_modes: int = 2,
    n_fft: int = 1024,
    derivative: str = "five-point",
    axial_force_scale: float = 1.0,
    sweep: EigenSweep | None = None,
    lagrangian: bool = True,
    memory_limit: float | None = None,
    force_analysis_scale: float | tuple[float, float] = 1.0,
) -> ModalModel:
    """Modal reduction of the mechanism onto its first ``n_modes`` tracked modes (eq. 30-32).

    Parameters
    ----------
    derivative : "five-point" (the paper's eq. 27, O(h^4)) or "spectral" (FFT differentiation)
        for the phi2-derivatives of the modal matrix.
    sweep : reuse an eigen sweep with at least ``n_modes`` modes and ``n_fft`` angles.
    lagrangian : impose the exact identities C = -C^T, skew(P) = C'/2 on the numerical
        coefficients (see :func:`enforce_lagrangian`); the defect before is kept in
        ``lagrangian_defect``.
    memory_limit : bytes for the sweep and reduction (default
        :func:`fem_core.resources.memory_limit`); above it a ResourceLimitError before solving.
    axial_force_scale, force_analysis_scale : research knobs, 1 = physics (see the module
        docstring and docs/formulation.md section 20). The eigen sweep does not depend on them,
        so a study over the scales can pass one ``sweep`` to every call.
    """
    if sweep is None:
        sweep = eigen_sweep(system, n_fft, n_modes, memory_limit=memory_limit)
    phi2 = sweep.phi2
    psi, psi1, psi2 = _link_shapes(system, sweep.modes[:, :, :n_modes], phi2, derivative)
    motion = link_motion(system, phi2)
    n = phi2.size
    c = np.zeros((n, n_modes, n_modes))
    p = np.zeros_like(c)
    damping_c, damping_p = np.zeros_like(c), np.zeros_like(c)
    energy = np.zeros((n_modes, 3))
    for i, (sl, gterms, kterms) in enumerate(_link_terms(system, motion, axial_force_scale, force_analysis_scale)):
        lm = system.links[i]
        a, a1, a2 = psi[:, sl], psi1[:, sl], psi2[:, sl]
        at = np.swapaxes(a, 1, 2)
        m_a = lm.matrices.mass
        c += 2.0 * at @ (m_a @ a1)
        p += at @ (m_a @ a2)
        damping_c += at @ (lm.matrices.stiffness @ a)
        damping_p += at @ (lm.matrices.stiffness @ a1)
        for coef, mat in gterms:
            c += coef[:, None, None] * (at @ (mat @ a))
            p += coef[:, None, None] * (at @ (mat @ a1))
        for coef, mat in kterms:
            p += coef[:, None, None] * (at @ (mat @ a))
        energy[:, i] = np.mean(np.einsum("nim,ij,njm->nm", a, m_a, a), axis=0)
    lam = np.zeros((n, n_modes, n_modes))
    idx = np.arange(n_modes)
    lam[:, idx, idx] = sweep.omega[:, :n_modes] ** 2
    share = energy / energy.sum(axis=1, keepdims=True)
    defect = lagrangian_defect(c, p)
    if lagrangian:
        c, p = enforce_lagrangian(c, p)
    return ModalModel(
        phi2=phi2,
        lam=lam,
        c=c,
        p=p,
        sweep=sweep,
        link_energy_share=share,
        derivative=derivative,
        axial_force_scale=axial_force_scale,
        lagrangian_defect=defect,
        force_analysis_scale=force_analysis_scales(force_analysis_scale),
        damping_c=0.5 * (damping_c + np.swapaxes(damping_c, 1, 2)),
        damping_p=damping_p,
    )


def predominant_link(share: np.ndarray) -> list[str]:
    """Name of the link with the largest kinetic-energy share, for each row of ``share``."""
    return [LINK_NAMES[int(i)] for i in np.argmax(share, axis=-1)]
