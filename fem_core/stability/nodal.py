"""Floquet multipliers of the full nodal equations (the paper's eq. 22), no modal reduction.

    M_r q'' + Gbar_r q' + (K_r / w^2 + Kbar_r) q = 0        (' = d/dphi2, e = 1)

Every matrix is evaluated exactly at each integration point from T(phi2), T', T'' and the
rigid-body force analysis, so this route needs no FFT and no numerical mode derivatives: it is
the independent check of the modal pipeline (modal truncation, mode derivatives, coefficient
truncation).

The equations are Lagrangian: with N = skew(Gbar_r) / 2 one has sym(Gbar_r) = M_r' and
skew(Kbar_r) = N' identically, so with the momentum p = M_r q' + N q the state z = (q, p)
obeys the Hamiltonian system

    z' = [[-M^-1 N, M^-1], [-V + N M^-1 N, -N M^-1]] z,    V = K_r / w^2 + sym(Kbar_r),

which the sixth-order Magnus / (3,3) Pade integrator of :mod:`.floquet` keeps symplectic.

Stiffness-proportional material damping D = beta K (``damping`` = beta, s) acts on the link
DOFs: T^T D (T q' + T' q) w / w^2 adds (beta / w) (K_r q' + T^T K T' q) to the equation, i.e.
-(beta / w) [[0, 0], [K_T - K_r M^-1 N, K_r M^-1]] to the generator (K_T = T^T K T').

Weak spot: the nodal system carries the links' axial and high bending modes, up to w_max of
order 1e5 rad/s, so a revolution needs about 2 pi w_max / w steps of (2n x 2n) matrices: seconds
per speed for a few tens of DOFs. Links with the paper's E = 68900 GPa make it far stiffer; use
``rigid = true`` for such links (or the modal route).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..assembly import ReducedSystem
from ..errors import FourbarInputError
from ..modal import reduced_motion_matrices
from ..threads import single_threaded_blas
from .floquet import _GAUSS3, _commutator
from .results import STABILITY_TOLERANCE, StabilityResult


class NodalFloquet:
    """Monodromy of eq. (22) over one crank revolution.

    Parameters
    ----------
    step_norm : h w_max / w per step, the fastest mode's phase advance per step (2: the low
        modes' multipliers agree with step_norm 0.5 to 1e-10; the high modes stay symplectic)
    chunk : steps processed at once (bounds memory)
    """

    name = "floquet-nodal"

    def __init__(
        self,
        system: ReducedSystem,
        axial_force_scale: float = 1.0,
        step_norm: float = 2.0,
        chunk: int = 256,
        damping: float = 0.0,
    ):
        if not np.isfinite(damping) or damping < 0.0:
            raise FourbarInputError(f"damping = {damping!r}: must be zero or positive (s)")
        self.damping = float(damping)
        self.system = system
        self.axial_force_scale = axial_force_scale
        self.step_norm = step_norm
        self.chunk = chunk
        k0, m0 = system.stiffness([0.0])[0], system.mass([0.0])[0]
        self.w_max = float(np.sqrt(scipy.linalg.eigh(k0, m0, eigvals_only=True)[-1]))

    def steps(self, speed: float) -> int:
        need = 2 * np.pi * (self.w_max / speed) / self.step_norm
        return int(2 ** np.ceil(np.log2(max(need, 256))))

    def _generator_parts(self, phi):
        """A = A_fixed + (1 / w^2) A_stiff + (beta / w) A_damp at the angles ``phi``:
        (len(phi), 2n, 2n) each (A_damp None without damping)."""
        system = self.system
        n = system.n
        mass, stiff = system.mass(phi), system.stiffness(phi)
        gbar, kbar = reduced_motion_matrices(system, phi, self.axial_force_scale)
        half_skew = 0.25 * (gbar - np.swapaxes(gbar, 1, 2))  # N
        sym_k = 0.5 * (kbar + np.swapaxes(kbar, 1, 2))
        minv = np.linalg.inv(mass)
        minv_n = minv @ half_skew
        fixed = np.zeros((phi.size, 2 * n, 2 * n))
        fixed[:, :n, :n] = -minv_n
        fixed[:, :n, n:] = minv
        fixed[:, n:, :n] = -sym_k + half_skew @ minv_n
        fixed[:, n:, n:] = -half_skew @ minv
        stiff_part = np.zeros_like(fixed)
        stiff_part[:, n:, :n] = -stiff
        damp_part = None
        if self.damping:
            s_map, s1_map = system.dependent_map(phi, 1)
            k_t = system.project(system.full_matrix("stiffness"), (s_map, True), (s1_map, False))
            k_minv = stiff @ minv
            damp_part = np.zeros_like(fixed)
            damp_part[:, n:, :n] = k_minv @ half_skew - k_t
            damp_part[:, n:, n:] = -k_minv
        return fixed, stiff_part, damp_part

    @single_threaded_blas
    def monodromy(self, speed: float, n_steps: int | None = None) -> np.ndarray:
        """Monodromy matrix (2n, 2n) at crank speed ``speed`` (rad/s)."""
        n_steps = n_steps or self.steps(speed)
        h = 2.0 * np.pi / n_steps
        n2 = 2 * self.system.n
        total = np.eye(n2)
        inv_w2 = 1.0 / speed**2
        for start in range(0, n_steps, self.chunk):
            k = min(self.chunk, n_steps - start)
            base = (start + np.arange(k)) * h
            phi = np.concatenate([base + c * h for c in _GAUSS3])
            fixed, stiff_part, damp_part = self._generator_parts(phi)
            a = fixed + inv_w2 * stiff_part
            if damp_part is not None:
                a += (self.damping / speed) * damp_part
            g1, g2, g3 = a[:k], a[k : 2 * k], a[2 * k :]
            a1 = h * g2
            a2 = (np.sqrt(15.0) * h / 3.0) * (g3 - g1)
            a3 = (10.0 * h / 3.0) * (g3 - 2.0 * g2 + g1)
            c12 = _commutator(a1, a2)
            omega = (
                a1 + a3 / 12.0 + _commutator(-20.0 * a1 - a3 + c12, a2 - _commutator(a1, 2.0 * a3 + c12) / 60.0) / 240.0
            )
            omega2 = omega @ omega
            even = np.eye(n2) + omega2 / 10.0
            odd = 0.5 * omega + (omega2 @ omega) / 120.0
            steps = np.linalg.solve(even - odd, even + odd)
            for i in range(k):
                total = steps[i] @ total
        return total

    def stability(self, speeds, n_steps: int | None = None) -> StabilityResult:
        speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
        mult = np.array([np.linalg.eigvals(self.monodromy(w, n_steps)) for w in speeds])
        tolerance = STABILITY_TOLERANCE if not self.damping else 1e-6
        return StabilityResult(speeds=speeds, multipliers=mult, e=1.0, method=self.name, tolerance=tolerance)
