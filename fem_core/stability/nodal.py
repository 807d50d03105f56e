"""Floquet multipliers of the full nodal equations (the paper's eq. 22), no modal reduction.
(docs/formulation.md section 16)

    M_r q'' + Gbar_r q' + (K_r / w^2 + Kbar_r) q = 0        (' = d/dphi2, e = 1)

Every matrix is evaluated exactly at each integration point from T(phi2), T', T'' and the
rigid-body force analysis, so this route needs no FFT and no numerical mode derivatives: it is
the independent check of the modal pipeline (modal truncation, mode derivatives, coefficient
truncation).

The equations are Lagrangian: with N = skew(Gbar_r) / 2 one has sym(Gbar_r) = M_r' and
skew(Kbar_r) = N' identically, so with the momentum p = M_r q' + N q the state z = (q, p)
obeys the Hamiltonian system

    z' = [[-M^-1 N, M^-1], [-V + N M^-1 N, -N M^-1]] z,    V = K_r / w^2 + sym(Kbar_r),

which the sixth-order Magnus / (3,3) Pade integrator of :mod:`.magnus` keeps symplectic.

Stiffness-proportional material damping D = beta K (``damping`` = beta, s) acts on the link
DOFs: T^T D (T q' + T' q) w / w^2 adds (beta / w) (K_r q' + T^T K T' q) to the equation, i.e.
-(beta / w) [[0, 0], [K_T - K_r M^-1 N, K_r M^-1]] to the generator (K_T = T^T K T').

A modal damping ratio zeta (``damping_ratio``) has no exact counterpart here: it is taken as its
stiffness-proportional equivalent beta = 2 zeta / w_ref (docs/formulation.md section 22), with w_ref
the cycle mean of the frequency of mode ``reference_mode`` (1: the lowest), added to ``damping``.

Weak spot: the nodal system carries the links' axial and high bending modes, up to w_max of
order 1e5 - 1e6 rad/s, so a revolution needs about 2 pi w_max / w steps of (2n x 2n) matrices.
:meth:`NodalFloquet.cost` states it before integrating: steps per revolution, seconds (about
:data:`SECONDS_PER_STEP` (2n)^3 per step, measured) and bytes; speeds whose steps exceed
``max_steps`` or whose estimated time exceeds ``max_seconds`` are refused with a
ResourceLimitError naming the estimate and the budget. Links with the paper's E = 68900 GPa make
it far stiffer; use ``rigid = true`` for such links (or the modal route).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..assembly import ReducedSystem
from ..errors import FourbarInputError, ResourceLimitError
from ..modal import force_analysis_scales, reduced_motion_matrices
from ..threads import single_threaded_blas
from .floquet_inputs import checked_speeds
from .magnus import GAUSS3, magnus_alphas, magnus_steps
from .results import GENERAL_STABILITY_TOLERANCE, STABILITY_TOLERANCE, StabilityResult

#: Seconds per integration step per (2n)^3 (n independent DOFs): measured 2.6e-8 .. 6.3e-8 on
#: the steel crank-rocker and case 1 (n = 60) and case 4 with rigid crank and rocker (n = 12).
SECONDS_PER_STEP = 6e-8
#: Numbers (float64) in one array of a chunk of steps: 2e6 (16 MB).
_CHUNK_NUMBERS = 2e6


@dataclass(frozen=True)
class NodalCost:
    """Estimated cost of one monodromy matrix of the nodal route."""

    speed: float  # rad/s
    steps: int  # per revolution
    dofs: int  # independent DOFs n (the state has 2n)
    seconds: float
    bytes: float

    def describe(self) -> str:
        return (
            f"{self.steps} steps per revolution x {self.dofs} DOF: about {self.seconds:.3g} s and "
            f"{self.bytes / 2**20:.3g} MiB"
        )


class NodalFloquet:
    """Monodromy of eq. (22) over one crank revolution.

    Parameters
    ----------
    step_norm : h w_max / w per step, the fastest mode's phase advance per step (2: the low
        modes' multipliers agree with step_norm 0.5 to 1e-10; the high modes stay symplectic)
    chunk : steps processed at once (bounds memory; default: arrays of about 16 MB)
    max_steps : budget of steps per revolution; slower speeds are refused (ResourceLimitError)
    max_seconds : budget of estimated seconds per speed (None: no limit); above it refused
    axial_force_scale, force_analysis_scale : research knobs on N(x) (1 = physics,
        docs/formulation.md section 20)
    progress : False, True (a tqdm bar on stderr over the steps of all speeds) or a callable
        ``progress(done_steps, total_steps)`` called after every chunk
    damping : beta (s) of D = beta K; damping_ratio : a modal damping ratio, taken as
        beta = 2 zeta / w_ref at mode ``reference_mode`` and added to it
    """

    name = "floquet-nodal"

    def __init__(
        self,
        system: ReducedSystem,
        axial_force_scale: float = 1.0,
        step_norm: float = 2.0,
        chunk: int | None = None,
        damping: float = 0.0,
        max_steps: int = 1 << 15,
        max_seconds: float | None = 600.0,
        progress=False,
        damping_ratio: float = 0.0,
        reference_mode: int = 1,
        force_analysis_scale: float | tuple[float, float] = 1.0,
    ):
        from .damping import check_damping_ratio, equivalent_stiffness_damping, reference_frequency

        if not np.isfinite(damping) or damping < 0.0:
            raise FourbarInputError(f"damping = {damping!r}: must be zero or positive (s)")
        #: the modal damping ratio asked for, the frequency it is matched at and its beta (s)
        self.damping_ratio = check_damping_ratio(damping_ratio)
        self.reference_frequency = reference_frequency(system, reference_mode) if self.damping_ratio else None
        self.equivalent_beta = (
            equivalent_stiffness_damping(self.damping_ratio, self.reference_frequency) if self.damping_ratio else 0.0
        )
        self.damping = float(damping) + self.equivalent_beta
        self.system = system
        self.axial_force_scale = axial_force_scale
        self.force_analysis_scale = force_analysis_scales(force_analysis_scale)
        self.step_norm = step_norm
        n2 = 2 * system.n
        self.chunk = int(chunk) if chunk else int(min(256, max(8, _CHUNK_NUMBERS // (3 * n2 * n2))))
        self.max_steps = int(max_steps)
        self.max_seconds = max_seconds
        self.progress = progress
        k0, m0 = system.stiffness([0.0])[0], system.mass([0.0])[0]
        eig = scipy.linalg.eigh(k0, m0, eigvals_only=True)
        self.w_max = float(np.sqrt(eig[-1]))
        self.w_min = float(np.sqrt(max(eig[0], 0.0)))

    def steps(self, speed: float) -> int:
        """Steps per revolution at ``speed`` (a power of two, at least 256), not capped."""
        (speed,) = checked_speeds([speed])
        need = 2 * np.pi * (self.w_max / speed) / self.step_norm
        if not need < 2.0**62:
            raise ResourceLimitError(
                f"speed = {speed:g} rad/s: the nodal route would need {need:.3g} steps per revolution "
                f"(budget max_steps = {self.max_steps})"
            )
        return int(2 ** np.ceil(np.log2(max(need, 256))))

    @property
    def max_speed(self) -> float:
        """Above this speed (rad/s) the lowest stiffness term K / w^2 is lost in round-off."""
        return self.w_min / np.sqrt(np.finfo(float).eps) if self.w_min > 0.0 else np.inf

    def min_speed(self) -> float:
        """Lowest speed (rad/s) within the budgets ``max_steps`` and ``max_seconds``."""
        n2 = 2 * self.system.n
        steps = self.max_steps
        if self.max_seconds is not None:
            steps = min(steps, self.max_seconds / (SECONDS_PER_STEP * n2**3))
        steps = 2 ** np.floor(np.log2(max(steps, 1.0)))  # the step count is a power of two
        return float(2 * np.pi * self.w_max / (self.step_norm * steps))

    def cost(self, speed: float, n_steps: int | None = None) -> NodalCost:
        """Estimated steps, seconds and bytes of :meth:`monodromy` at ``speed``."""
        steps = int(n_steps or self.steps(speed))
        n2 = 2 * self.system.n
        n_full = self.system.n_full
        chunk = min(self.chunk, steps)
        numbers = 12 * 3 * chunk * n2 * n2 + 3 * 3 * chunk * (n_full * n_full + 9 * self.system.n)
        return NodalCost(float(speed), steps, self.system.n, steps * SECONDS_PER_STEP * n2**3, 8.0 * numbers)

    def check(self, speed: float, n_steps: int | None = None) -> NodalCost:
        """The cost at ``speed``, or a FourbarInputError (ResourceLimitError for the budgets)."""
        (speed,) = checked_speeds([speed])
        if speed > self.max_speed:
            raise FourbarInputError(
                f"speed = {speed:g} rad/s: above the highest speed the model resolves ({self.max_speed:.3g} rad/s, "
                "where the stiffness term K / w^2 is lost in round-off)"
            )
        cost = self.cost(speed, n_steps)
        over_steps = cost.steps > self.max_steps
        over_time = self.max_seconds is not None and cost.seconds > self.max_seconds
        if over_steps or over_time:
            budget = f"max_steps = {self.max_steps}" + (
                f", max_seconds = {self.max_seconds:g}" if self.max_seconds is not None else ""
            )
            # name the limit that binds: a larger time budget cannot lift the step limit
            remedy = (
                "use the modal route, rigid = true for stiff links, or raise the time budget (max_seconds, "
                "`fourbar growth --max-seconds`)"
                if not over_steps
                else f"use the modal route or rigid = true for stiff links ({cost.steps} steps per revolution are "
                "above max_steps, which a larger --max-seconds does not lift)"
            )
            raise ResourceLimitError(
                f"speed = {speed:g} rad/s: the nodal Floquet route needs {cost.describe()}, above the budget "
                f"({budget}; w_max = {self.w_max:.3g} rad/s); the lowest speed within it is {self.min_speed():.3g} "
                f"rad/s: {remedy}"
            )
        return cost

    def _generator_parts(self, phi):
        """A = A_fixed + (1 / w^2) A_stiff + (beta / w) A_damp at the angles ``phi``:
        (len(phi), 2n, 2n) each (A_damp None without damping)."""
        system = self.system
        n = system.n
        mass, stiff = system.mass(phi), system.stiffness(phi)
        gbar, kbar = reduced_motion_matrices(system, phi, self.axial_force_scale, self.force_analysis_scale)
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
    def monodromy(self, speed: float, n_steps: int | None = None, _report=None) -> np.ndarray:
        """Monodromy matrix (2n, 2n) at crank speed ``speed`` (rad/s); refuses speeds beyond the
        budgets (:meth:`check`) before integrating."""
        n_steps = self.check(speed, n_steps).steps
        report = _report if _report is not None else self._reporter(n_steps)
        h = 2.0 * np.pi / n_steps
        n2 = 2 * self.system.n
        total = np.eye(n2)
        inv_w2 = 1.0 / speed**2
        for start in range(0, n_steps, self.chunk):
            k = min(self.chunk, n_steps - start)
            base = (start + np.arange(k)) * h
            phi = np.concatenate([base + c * h for c in GAUSS3])
            fixed, stiff_part, damp_part = self._generator_parts(phi)
            a = fixed + inv_w2 * stiff_part
            if damp_part is not None:
                a += (self.damping / speed) * damp_part
            g1, g2, g3 = a[:k], a[k : 2 * k], a[2 * k :]
            steps = magnus_steps(*magnus_alphas(g1, g2, g3, h))
            for i in range(k):
                total = steps[i] @ total
            report(k)
        if _report is None:
            report(None)
        return total

    def _reporter(self, total: int):
        """A function report(k) advancing the progress by k steps (None: finished)."""
        if not self.progress:
            return lambda k: None
        if callable(self.progress):
            done = [0]

            def call(k):
                if k is not None:
                    done[0] += k
                    self.progress(done[0], total)

            return call
        import sys

        from tqdm import tqdm

        # a bar on stderr, and only on a terminal (disable=None)
        bar = tqdm(total=total, unit="step", desc="floquet-nodal", file=sys.stderr, leave=False, disable=None)
        return lambda k: bar.close() if k is None else bar.update(k)

    def stability(self, speeds, n_steps: int | None = None) -> StabilityResult:
        """Multipliers at ``speeds``; every speed is checked against the budgets first."""
        speeds = checked_speeds(speeds)
        costs = [self.check(w, n_steps) for w in speeds]
        report = self._reporter(sum(c.steps for c in costs))
        mult = np.array([np.linalg.eigvals(self.monodromy(w, n_steps, _report=report)) for w in speeds])
        report(None)
        tolerance = STABILITY_TOLERANCE if not self.damping else GENERAL_STABILITY_TOLERANCE
        return StabilityResult(speeds=speeds, multipliers=mult, e=1.0, method=self.name, tolerance=tolerance)
