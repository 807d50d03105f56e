"""Floquet analysis: the monodromy matrix of eq. (32) over one crank revolution
(docs/formulation.md section 9).

For a Lagrangian system (c skew, skew(p) = c'/2, as eq. 32 is; see
:func:`fem_core.modal.enforce_lagrangian`) the state is taken in canonical coordinates
z = (f, pi), pi = f' + S f with S = e c / 2, where

    z' = [[-S, I], [-Q, -S]] z,   Q = lam / w^2 + e sym(p) - S^2,

a Hamiltonian generator. Otherwise (any other periodic system) y = (f, f') and
A = [[0, I], [-(lam / w^2 + e p), -e c]]. Either is integrated over phi in [0, 2 pi] from the
identity with the sixth-order Magnus step (Blanes, Casas & Ros 2000) on the three Gauss points
c = 1/2 - sqrt(15)/10, 1/2, 1/2 + sqrt(15)/10:

    a1 = h A(c2),  a2 = sqrt(15) h / 3 (A(c3) - A(c1)),  a3 = 10 h / 3 (A(c3) - 2 A(c2) + A(c1))
    Omega = a1 + a3/12 + [-20 a1 - a3 + [a1, a2], a2 - [a1, 2 a3 + [a1, a2]] / 60] / 240

and exp(Omega) replaced by its diagonal (3,3) Pade approximant
r(Omega) = (I - Omega/2 + Omega^2/10 - Omega^3/120)^-1 (I + Omega/2 + Omega^2/10 + Omega^3/120).
Both keep the structure of the problem: with a Hamiltonian generator Omega is Hamiltonian and
r(Omega) exactly symplectic, so the multipliers of stable motion stay on the unit circle to
round-off whatever the step size, and the step size only moves the stability boundaries (by
O(h^6)). The multipliers do not depend on the choice of coordinates, since S(0) = S(2 pi).
The steps per revolution double until the monodromy matrix changes by less than 63 rtol
(Richardson's estimate for a sixth-order method). All speeds are integrated at once; the
revolution is taken in blocks of steps whose arrays stay within 16 MB, each block's product a
tree of batched matrix products, so memory does not grow with the step count.

With stiffness-proportional damping (``damping`` beta > 0, a system with damping matrices) the
(f, f') form is used with the extra term -(beta / w) (damping_p, damping_c) in its second row;
with a modal damping ratio (``damping_ratio`` zeta > 0, one value or one per speed) the term
-(zeta / w) (0, 2 lam^(1/2)) (docs/formulation.md section 22). The multipliers then move inside
the unit circle and the Hamiltonian structure is gone. Both terms scale with 1/w, so each is one
more speed-independent array of the Magnus step, weighted per speed like e and 1/w^2.

Limits, refused rather than answered (:class:`~fem_core.errors.FourbarInputError`): the error of
a revolution at N steps is about K (2 pi / N)^6 int_0^(2 pi) nu(phi)^7 dphi, nu the fastest phase
rate sqrt(lam_max) / w (:data:`ERROR_CONSTANT` K, fitted on the steel crank-rocker and case 4
with a margin of 6), so at low speed the steps needed to converge grow like w^(-7/6);
:meth:`Floquet.min_speed` is the speed below which they exceed ``max_steps`` and the adaptive
integration refuses such speeds before integrating. An adaptation that reaches ``max_steps``
without converging raises too, as do speeds that are not finite and positive or above
:meth:`Floquet.max_speed` (where lam / w^2 is lost in round-off against the motion terms).

Weak spots: the coefficients between samples come from their trigonometric interpolant, so they
are only as good as the sampling.
"""

from __future__ import annotations

import threading

import numpy as np

from ..errors import FourbarInputError
from ..threads import single_threaded_blas
from .floquet_inputs import checked_speeds, damping_terms, select_terms, system_scales
from .kernel import combined_products, floquet_threads, parallel_map
from .magnus import GAUSS3, magnus_alphas
from .periodic import PeriodicSystem
from .results import GENERAL_STABILITY_TOLERANCE, CriticalSpeeds, StabilityResult, stability_tolerance

#: Numbers (float64) in one batch of step arrays: 16 MB.
_BATCH_NUMBERS = 2e6
#: Step arrays of a whole revolution up to this size (64 MB) are computed once and cached.
_CACHE_NUMBERS = 8e6
#: lam, c, p (and the damping matrices) at a revolution's Gauss points, all of them together up to
#: this size (128 MB: lam, c, p at 10 modes and 16384 steps; with damping there the damping
#: matrices exceed it), come from one FFT each and are kept while its blocks are integrated (then
#: dropped); beyond it each block sums the harmonics at its own points, 5 to 10 times the work.
_GRID_NUMBERS = 1.6e7


#: K of the a-priori error model K h^6 int nu^7 dphi of the monodromy over a revolution (see the
#: module docstring): measured 1e-4 .. 1.7e-3 on the steel crank-rocker (2 modes, 0.3 .. 10 rad/s,
#: 2048 .. 262144 steps; 10 modes, 20 .. 80 rad/s) and case 4 (10 modes, 20 .. 80 rad/s), taken 6
#: times the largest.
ERROR_CONSTANT = 1e-2
#: The adaptation counts a change that stops shrinking as converged (round-off reached) only
#: below this many machine epsilons per step of the revolution.
_ROUNDOFF_PER_STEP = 100.0


def _power_of_two_below(limit: float, cap: int) -> int:
    """Largest power of two not above ``limit`` (at least 1, at most ``cap``)."""
    return int(min(cap, 2 ** max(0, int(np.floor(np.log2(max(limit, 1.0)))))))


class Floquet:
    """Monodromy matrices and Floquet multipliers of a :class:`PeriodicSystem`.

    Parameters
    ----------
    rtol : accepted error of the monodromy matrix (relative, max norm), estimated from its
        change when the steps are doubled divided by 63 (Richardson, sixth order); the
        multipliers of a double root at a stability boundary move like the square root of it
    step_norm : first guess of h ||A|| per step
    min_steps, max_steps : bounds on the steps per revolution
    canonical : None (default) uses the canonical, exactly symplectic form whenever the system
        is Lagrangian; False forces the (f, f') form (an independent integration path, used by
        the tests to cross-check the canonical one)
    """

    name = "floquet"

    def __init__(
        self,
        rtol: float = 1e-10,
        step_norm: float = 1.0,
        min_steps: int = 32,
        max_steps: int = 1 << 15,
        canonical: bool | None = None,
    ):
        self.canonical = canonical
        self.rtol = rtol
        self.step_norm = step_norm
        self.min_steps = min_steps
        self.max_steps = max_steps

    # ------------------------------------------------------------------ step count
    def steps(self, system: PeriodicSystem, speeds, e: float = 1.0) -> np.ndarray:
        """First guess of the steps per revolution for each speed (powers of two)."""
        speeds = checked_speeds(speeds)
        lam_top, c_max, p_max = system_scales(system)
        lam_max = np.max(lam_top)
        norm = np.sqrt(np.maximum(lam_max, 0.0) / speeds**2 + abs(e) * p_max) + abs(e) * c_max + 1.0
        need = np.maximum(2 * np.pi * norm / self.step_norm, 2 * np.pi * system.bandwidth)
        need = np.maximum(need, self.min_steps)
        steps = 2 ** np.ceil(np.log2(need)).astype(int)
        return np.minimum(steps, self.max_steps)

    # ------------------------------------------------------------------ limits
    def error_estimate(self, system: PeriodicSystem, speeds, e: float = 1.0, n_steps=None) -> np.ndarray:
        """A-priori relative error of the monodromy matrix with ``n_steps`` steps per revolution
        (default ``max_steps``): K (2 pi / N)^6 int nu^7 dphi (module docstring). ``e`` is
        accepted for symmetry with the other methods; the model does not depend on it."""
        speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
        n_steps = self.max_steps if n_steps is None else n_steps
        lam_top, _, _ = system_scales(system)
        # The stiffness term sets the phase rate at the low speeds this model is for; the motion
        # terms (e c, e p) would make it far too pessimistic for stiff links (case 4: |p| = 7600)
        # and are left to the adaptation and its convergence check.
        nu = np.sqrt(np.maximum(lam_top, 0.0)[None, :]) / speeds[:, None]
        return ERROR_CONSTANT * (2.0 * np.pi / n_steps) ** 6 * 2.0 * np.pi * np.mean(nu**7, axis=1)

    def min_speed(self, system: PeriodicSystem, e: float = 1.0, rtol=None) -> float:
        """Lowest crank speed (rad/s) this integrator resolves for ``system`` within
        ``max_steps`` steps per revolution: where :meth:`error_estimate` at ``max_steps`` equals
        the accepted change 63 ``rtol`` (default ``self.rtol``). Cheap (no integration): the
        adaptive :meth:`monodromy` refuses slower speeds with a FourbarInputError saying so."""
        tol = float(self.rtol if rtol is None else np.min(rtol))
        target = 63.0 * tol
        lam_top, _, _ = system_scales(system)
        w_n = float(np.sqrt(max(np.max(lam_top), 0.0)))
        if w_n == 0.0 or self.error_estimate(system, [w_n * 1e6], e)[0] > target:
            return np.inf if w_n else 0.0
        lo, hi = np.log(w_n * 1e-12), np.log(w_n * 1e6)
        for _ in range(100):  # bisection in log w: the estimate falls with w
            mid = 0.5 * (lo + hi)
            if self.error_estimate(system, [np.exp(mid)], e)[0] > target:
                lo = mid
            else:
                hi = mid
            if hi - lo < 1e-10:
                break
        return float(np.exp(hi))

    @staticmethod
    def max_speed(system: PeriodicSystem, e: float = 1.0) -> float:
        """Highest crank speed (rad/s) at which the stiffness term lam / w^2 of the lowest
        eigenvalue still counts against the motion terms (e p, e c^2, 1) in double precision:
        above it the equations no longer depend on w."""
        lam_top, c_max, p_max = system_scales(system)
        lam_low = float(np.min(np.linalg.eigvalsh(0.5 * (system.lam + np.swapaxes(system.lam, 1, 2)))))
        lam_ref = lam_low if lam_low > 0.0 else float(np.max(lam_top))
        if lam_ref <= 0.0:
            return np.inf
        others = abs(float(e)) * (p_max + c_max**2) + 1.0
        return float(np.sqrt(lam_ref / (np.finfo(float).eps * others)))

    def check_speeds(self, system: PeriodicSystem, speeds, e: float = 1.0, rtol=None) -> np.ndarray:
        """The speeds as an array, or a FourbarInputError for the first one that is not finite
        and positive, below :meth:`min_speed` or above :meth:`max_speed`."""
        speeds = checked_speeds(speeds)
        e_max = float(np.max(np.abs(e)))
        top = self.max_speed(system, e_max)
        high = np.nonzero(speeds > top)[0]
        if high.size:
            raise FourbarInputError(
                f"speed = {speeds[high[0]]:g} rad/s: above the highest speed the model resolves ({top:.3g} rad/s, "
                "where the stiffness term lam / w^2 is lost in round-off)"
            )
        low = self.min_speed(system, e_max, rtol)
        slow = np.nonzero(speeds < low)[0]
        if slow.size:
            raise FourbarInputError(
                f"speed = {speeds[slow[0]]:g} rad/s: below the lowest speed Floquet resolves for this system with "
                f"{system.n} modes ({low:.3g} rad/s at {self.max_steps} steps per revolution, rtol "
                f"{float(self.rtol if rtol is None else np.min(rtol)):.0e}); at lower speeds the modes are a slowly "
                "varying stable oscillator whose verdict this integration cannot support (raise max_steps to go lower)"
            )
        return speeds

    # ------------------------------------------------------------------ monodromy
    @single_threaded_blas
    def monodromy(
        self,
        system: PeriodicSystem,
        speeds,
        e: float = 1.0,
        n_steps=None,
        rtol=None,
        damping: float = 0.0,
        damping_ratio=0.0,
    ) -> np.ndarray:
        """Monodromy matrices (S, 2n, 2n) over phi in [0, 2 pi] for speeds w (rad/s).

        With ``n_steps`` None the steps adapt per speed: doubled until the monodromy matrix
        changes by less than 63 ``rtol`` (relative, max norm; a scalar or one value per speed,
        default ``self.rtol``); ``self.last_steps`` records the steps used. A fixed
        ``n_steps`` skips the adaptation. ``damping``: beta (s) of stiffness-proportional
        material damping, used with the system's damping matrices; ``damping_ratio``: the modal
        damping ratio zeta (0 <= zeta < 1), a scalar or one value per speed (docs/formulation.md
        section 22). Both may be given; they add.

        Raises FourbarInputError for speeds the adaptive integration cannot resolve
        (:meth:`check_speeds`: not finite, below :meth:`min_speed`, above :meth:`max_speed`)
        and when the adaptation reaches ``max_steps`` without converging;
        ``self.last_change`` records the last relative change of each monodromy matrix.
        """
        speeds = checked_speeds(speeds)
        terms = damping_terms(system, speeds, damping, damping_ratio)
        tol = np.broadcast_to(np.asarray(self.rtol if rtol is None else rtol, dtype=float), speeds.shape)
        e = np.broadcast_to(np.asarray(e, dtype=float), speeds.shape)  # one value per speed allowed
        out = np.empty((speeds.size, 2 * system.n, 2 * system.n))
        if n_steps is not None:
            top = self.max_speed(system, float(np.max(np.abs(e))))
            if np.any(speeds > top):
                raise FourbarInputError(
                    f"speed = {float(speeds[speeds > top][0]):g} rad/s: above the highest speed the model resolves "
                    f"({top:.3g} rad/s, where the stiffness term lam / w^2 is lost in round-off)"
                )
            self.last_steps = np.full(speeds.size, int(n_steps))
            self.last_change = np.full(speeds.size, np.nan)
            return self._batched(system, speeds, e, int(n_steps), terms)
        self.check_speeds(system, speeds, e, tol)
        steps = self.steps(system, speeds, float(np.max(np.abs(e))))
        previous = np.full_like(out, np.nan)
        for count in np.unique(steps):
            sel = np.nonzero(steps == count)[0]
            previous[sel] = self._batched(system, speeds[sel], e[sel], int(count), select_terms(terms, sel))
        pending = np.arange(speeds.size)
        last_change = np.full(speeds.size, np.inf)
        while pending.size:
            steps[pending] *= 2
            for count in np.unique(steps[pending]):
                sel = pending[steps[pending] == count]
                out[sel] = self._batched(system, speeds[sel], e[sel], int(count), select_terms(terms, sel))
            scale = np.max(np.abs(out[pending]), axis=(1, 2))
            change = np.max(np.abs(out[pending] - previous[pending]), axis=(1, 2)) / scale
            # Converged, or round-off reached: a sixth-order method shrinks the change 64-fold
            # per doubling until round-off in the long product takes over.
            # Only a small change counts as round-off: a change that stops shrinking well above it
            # means the steps do not resolve the motion yet.
            roundoff = _ROUNDOFF_PER_STEP * np.finfo(float).eps * steps[pending]
            stalled = (change > 0.25 * last_change[pending]) & (change <= roundoff)
            converged = (change <= 63.0 * tol[pending]) | stalled
            failed = ~converged & (steps[pending] >= self.max_steps)
            if np.any(failed):
                i = int(np.nonzero(failed)[0][0])
                w = speeds[pending[i]]
                raise FourbarInputError(
                    f"speed = {w:g} rad/s: the Floquet integration did not converge within max_steps = "
                    f"{self.max_steps} steps per revolution (monodromy change {change[i]:.1e}, accepted "
                    f"{63.0 * tol[pending[i]]:.1e}); the lowest speed it resolves for this system with {system.n} "
                    f"modes is estimated at {self.min_speed(system, float(np.max(np.abs(e))), tol[pending[i]]):.3g} "
                    "rad/s (raise max_steps or rtol)"
                )
            last_change[pending] = change
            previous[pending] = out[pending]
            pending = pending[~converged]
        self.last_steps = steps
        self.last_change = last_change
        return out

    def _batched(self, system, speeds, e, n_steps, terms=()):
        """Monodromy matrices at ``speeds`` with a fixed step count; ``terms`` the damping terms
        [(name, coefficient per speed)] of :func:`damping_terms`.

        The revolution is integrated in blocks of steps, each block's product over all speeds
        at once: the step arrays of a block are a bounded batch (:data:`_BATCH_NUMBERS`), so
        memory does not grow with the step count (10 modes at 32768 steps would otherwise need
        several GB).
        """
        n2 = 2 * system.n
        damped = tuple(name for name, _ in terms)
        e = np.broadcast_to(np.asarray(e, dtype=float), speeds.shape)
        n_parts = 4 + len(damped)
        whole = n_parts * 3 * n_steps * n2 * n2 <= _CACHE_NUMBERS
        block = n_steps if whole else _power_of_two_below(_BATCH_NUMBERS / (n_parts * 3 * n2 * n2), n_steps)
        out = np.empty((speeds.size, n2, n2))
        chunks = self._chunks(speeds.size, block, system.n, floquet_threads())
        try:
            for start in range(0, n_steps, block):
                combos = self._step_parts(system, n_steps, damped, start, block, cache=whole)

                def advance(chunk, combos=combos, start=start):
                    weights = [coef[chunk] for _, coef in terms]
                    product = self._block_product(combos, speeds[chunk], e[chunk], weights)
                    out[chunk] = product if start == 0 else product @ out[chunk]

                parallel_map(advance, chunks)
        finally:  # the Gauss-point values (up to _GRID_NUMBERS): only while integrating, also on Ctrl-C
            system.solver_cache.get("step nodes", {}).pop(threading.get_ident(), None)
        return out

    @staticmethod
    def _chunks(n_speeds, n_steps, n, threads=1):
        # Batches of about 2e6 numbers (16 MB) per step array stay cache- and memory-friendly,
        # and at least one per thread.
        per = max(1, int(_BATCH_NUMBERS // (n_steps * (2 * n) ** 2)))
        per = min(per, -(-n_speeds // max(1, threads)))
        return [slice(i, min(i + per, n_speeds)) for i in range(0, n_speeds, per)]

    def _step_parts(self, system, n_steps, damped=(), start=0, count=None, cache=True):
        """Speed- and e-independent parts of the Magnus quantities a1, a2, a3 of the steps
        ``start`` .. ``start + count - 1`` of a revolution of ``n_steps``.

        A = A0 + e A1 + e^2 A2 + (1/w^2) A3 + (beta/w) A4 + (zeta/w) A5 (canonical form:
        A0 = [[0, I], [0, 0]], A1 = [[-S, 0], [-sym(p), -S]] with S = c/2, A2 = [[0, 0], [S^2, 0]],
        A3 = [[0, 0], [-lam, 0]]; otherwise A1 = [[0, 0], [-p, -c]], A2 = 0; with damping, always
        the latter, and A4 = [[0, 0], [-damping_p, -damping_c]], A5 = [[0, 0], [0, -2 lam^(1/2)]]).
        ``damped`` names the damping parts present, in order ("beta", "ratio"). a1, a2, a3 are
        linear in A, so each is the same combination of 4 + len(damped) fixed arrays:
        (4 + len(damped), 3, count, 2n, 2n), cached (``cache``) for the last step count.
        """
        canonical = system.is_lagrangian if self.canonical is None else (self.canonical and system.is_lagrangian)
        canonical = canonical and not damped
        count = n_steps if count is None else min(count, n_steps - start)
        key = ("parts", n_steps, canonical, tuple(damped), start, count)
        store = system.solver_cache.setdefault("floquet steps", {})
        if cache and key in store:
            return store[key]
        n = system.n
        h = 2.0 * np.pi / n_steps

        def values(*names):
            return system.at_step_nodes(n_steps, GAUSS3, start, count, names, _GRID_NUMBERS)

        lam, c, p = values("lam", "c", "p")
        parts = np.zeros((4 + len(damped), 3 * count, 2 * n, 2 * n))
        for k, name in enumerate(damped, start=4):
            if name == "beta":
                dc, dp = values("damping_c", "damping_p")
                parts[k, :, n:, :n] = -dp
                parts[k, :, n:, n:] = -dc
            else:
                parts[k, :, n:, n:] = -values("modal_damping")[0]
        parts[0, :, :n, n:] = np.eye(n)
        parts[3, :, n:, :n] = -lam
        if canonical:
            half = 0.5 * c
            parts[1, :, :n, :n] = -half
            parts[1, :, n:, n:] = -half
            parts[1, :, n:, :n] = -0.5 * (p + np.swapaxes(p, 1, 2))
            parts[2, :, n:, :n] = half @ half
        else:
            parts[1, :, n:, :n] = -p
            parts[1, :, n:, n:] = -c
        g1, g2, g3 = parts[:, :count], parts[:, count : 2 * count], parts[:, 2 * count :]
        combos = np.stack(magnus_alphas(g1, g2, g3, h), axis=1)  # (4 + len(damped), 3, count, 2n, 2n)
        if cache:
            store.clear()  # one step count at a time keeps memory bounded
            store[key] = combos
        return combos

    @staticmethod
    def _block_product(combos, speeds, e, damping_weights=()):
        """Product E_(k-1) ... E_1 E_0 of the (3,3) Pade / sixth-order Magnus steps of a block;
        ``damping_weights``: beta or zeta per speed of each damping part, in order."""
        s = speeds.size
        columns = [np.ones(s), e, e**2, 1.0 / speeds**2] + [np.asarray(w) / speeds for w in damping_weights]
        coef = np.column_stack(columns)  # (S, n_parts)
        return combined_products(combos, coef)

    def multipliers(
        self,
        system: PeriodicSystem,
        speeds,
        e: float = 1.0,
        n_steps=None,
        rtol=None,
        damping: float = 0.0,
        damping_ratio=0.0,
    ) -> np.ndarray:
        """Floquet multipliers (S, 2n), complex (arguments as :meth:`monodromy`)."""
        return np.linalg.eigvals(self.monodromy(system, speeds, e, n_steps, rtol, damping, damping_ratio))

    def stability(
        self,
        system: PeriodicSystem,
        speeds,
        e: float = 1.0,
        rtol=None,
        n_steps=None,
        damping: float = 0.0,
        damping_ratio=0.0,
    ) -> StabilityResult:
        """Multipliers at ``speeds`` with their verdict (arguments as :meth:`monodromy`)."""
        speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
        mult = self.multipliers(
            system, speeds, e, n_steps=n_steps, rtol=rtol, damping=damping, damping_ratio=damping_ratio
        )
        return self.result(system, speeds, mult, e, damping, damping_ratio)

    def result(self, system: PeriodicSystem, speeds, multipliers, e=1.0, damping=0.0, damping_ratio=0.0):
        """The :class:`StabilityResult` of ``multipliers`` at ``speeds``, with the verdict's
        tolerance of the form they were integrated in (exact symplectic: tight; damped or the
        (f, f') form: the general one)."""
        canonical = self.canonical is not False and not damping and not np.any(np.asarray(damping_ratio) > 0.0)
        tolerance = stability_tolerance(system) if canonical else GENERAL_STABILITY_TOLERANCE
        return StabilityResult(speeds=speeds, multipliers=multipliers, e=e, method=self.name, tolerance=tolerance)

    # ------------------------------------------------------------------ boundaries by scanning
    def critical_speeds(
        self, system: PeriodicSystem, e: float = 1.0, speed_range=(1.0, 100.0), resolution: int = 400
    ) -> CriticalSpeeds:
        """Critical speeds in ``speed_range`` as sign changes of det(M - I) (2 pi) and
        det(M + I) (4 pi) on a geometric grid of ``resolution`` speeds, refined by bisection.

        Weak spot: tongues narrower than the grid spacing are missed (both boundaries fall in
        one cell); harmonic balance finds those. Used as an independent check.
        """
        lo, hi = speed_range
        grid = np.geomspace(lo, hi, resolution)
        found = {}
        for label, sign in (("2pi", -1.0), ("4pi", 1.0)):

            def g(w, sign=sign):
                mono = self.monodromy(system, w, e)
                return np.linalg.det(mono + sign * np.eye(mono.shape[-1]))

            values = g(grid)
            idx = np.nonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)[0]
            a, b = grid[idx], grid[idx + 1]
            fa = values[idx]
            for _ in range(50):
                mid = 0.5 * (a + b)
                fm = g(mid)
                left = np.sign(fm) == np.sign(fa)
                a, fa = np.where(left, mid, a), np.where(left, fm, fa)
                b = np.where(left, b, mid)
                if np.all(b - a <= 1e-12 * b):
                    break
            found[label] = np.sort(0.5 * (a + b))
        return CriticalSpeeds(period_2pi=found["2pi"], period_4pi=found["4pi"], e=e, method=self.name)
