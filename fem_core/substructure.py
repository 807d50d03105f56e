"""Exact eigenanalysis over many configurations by substructuring (dynamic stiffness).

Why: the reduced matrices K_r(phi2), M_r(phi2) change with the crank angle only through the
2 x 2 rotations C1, C2 that join the links at O23 and O34 (docs/formulation.md section 4). Each link
is constant in its own frame. So each link is condensed once, exactly, onto the DOFs that the
joints touch (its boundary), by its fixed-interface modes (Craig-Bampton with *all* interior
modes kept, so nothing is truncated):

    D_i(lam) = Khat_bb - lam Mhat_bb - lam^2 sum_k m_k m_k^T / (theta_k - lam)

and the whole mechanism's dynamic stiffness on its few independent pin DOFs z is
D(lam, phi2) = T_B^T blockdiag(D_i) T_B (4 x 4 for flexible links). The natural frequencies are
the roots of det D(lam, phi2) = 0, counted exactly by the Wittrick-Williams theorem:

    #(eigenvalues < lam) = sum_i #(theta_ik < lam) + #(negative eigenvalues of D(lam, phi2)),

which is Sylvester's law of inertia applied to the block LDL^T factorisation of K_r - lam M_r.
Roots are found for all configurations and modes at once (vectorised) by Newton's method on
det D, safeguarded by count-based brackets; starting values come from dense solves at a few
anchor configurations. Mode shapes follow from the null vector of D and the interior modal
amplitudes eta_k = lam m_k^T x_b / (theta_k - lam). Each eigenvalue reported is the Rayleigh
quotient of its mode in square-root form (:mod:`fem_core.energy`): det D, built from the stiff
pin directions, resolves the root only to eps times the stiffness ratio; the quotient of the mode
found there gives it to about 1e-14, the same as the dense solver (docs/formulation.md 6.2).

Weak spots, handled by falling back to the dense solver for the configuration concerned: a
natural frequency that coincides with a fixed-interface link frequency whose mode does not move
the pins (the root is a pole of D, not a zero of det D), and Newton iterations that fail to
converge within the iteration limit. For all configurations: fixed-interface eigenvalues that
spread over more than :data:`SPREAD_LIMIT`, where eigh(K_ii, M_ii) loses the low modes' digits
(a link's spread 4.5e10: frequencies off by 5e-13; 4.4e12: 2.5e-8; 4.6e14: 1.5e-3).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg

from .assembly import ReducedSystem
from .dense import dense_solve, ldlt_trace
from .energy import modal_energies

_SERIES_TERMS = 16
SPREAD_LIMIT = 1e11  # highest / lowest fixed-interface eigenvalue; above it: dense (docstring)


@dataclass
class _Configurations:
    """Per-configuration data of the condensed problem (leading axis: configurations)."""

    tb: np.ndarray  # T_B: boundary DOFs from the independent pin DOFs z, (N, n_B, n_z)
    a0: np.ndarray  # T_B^T Khat T_B, (N, n_z, n_z)
    b0: np.ndarray  # T_B^T Mhat T_B
    g: np.ndarray  # T_B^T m_k for every link mode k, (N, n_z, K)
    theta_near: np.ndarray  # near poles (K_near,)
    kernel: np.ndarray  # [g_k g_k^T of near poles | series coefficients], (N, K_near + P, n_z^2)
    theta_ref: float
    inv_series: np.ndarray  # series coefficients of sum_far 1 / (theta - lam), (P,)
    scale: np.ndarray  # congruence scaling s_i s_j, (N, n_z^2)

    def take(self, rows) -> _Configurations:
        """The configurations ``rows`` (the per-configuration arrays sliced, the rest shared)."""
        return replace(self, **{f: getattr(self, f)[rows] for f in ("tb", "a0", "b0", "g", "kernel", "scale")})


class SubstructureSolver:
    """Exact natural frequencies and modes of a :class:`ReducedSystem` at many angles."""

    max_iterations = 16  # then the configuration is solved densely

    def __init__(self, system: ReducedSystem):
        self.system = system
        parts = system.constraint_parts
        in_constraint = np.any(np.abs(parts) > 0.0, axis=(0, 1))
        boundary, interior_blocks = [], []
        k_hat, m_hat, m_beta, thetas = [], [], [], []
        self._links = []
        for lm in system.links:
            sl = system.link_slices[lm.name]
            local = np.arange(lm.n_dof)
            is_b = in_constraint[sl]
            b, i = local[is_b], local[~is_b]
            mats = lm.matrices
            kk, mm = mats.stiffness, mats.mass
            if i.size:
                k_ii, m_ii = kk[np.ix_(i, i)], mm[np.ix_(i, i)]
                theta, phi = scipy.linalg.eigh(k_ii, m_ii)
                psi = -scipy.linalg.solve(k_ii, kk[np.ix_(i, b)], assume_a="pos")
                kh = kk[np.ix_(b, b)] + kk[np.ix_(b, i)] @ psi
                mh = mm[np.ix_(b, b)] + mm[np.ix_(b, i)] @ psi + psi.T @ mm[np.ix_(i, b)] + psi.T @ m_ii @ psi
                mb = (mm[np.ix_(b, i)] + psi.T @ m_ii) @ phi
            else:
                theta, phi, psi = np.zeros(0), np.zeros((0, 0)), np.zeros((0, b.size))
                kh, mh, mb = kk[np.ix_(b, b)], mm[np.ix_(b, b)], np.zeros((b.size, 0))
            self._links.append(
                dict(
                    start=sl.start,
                    b=b,
                    i=i,
                    psi=psi,
                    phi=phi,
                    b_offset=len(boundary),
                    k_offset=sum(t.size for t in thetas),
                )
            )
            boundary.extend(sl.start + b)
            interior_blocks.append(i)
            k_hat.append(kh)
            m_hat.append(mh)
            m_beta.append(mb)
            thetas.append(theta)
        self.boundary = np.array(boundary)
        self.theta = np.concatenate(thetas)
        self.k_hat = scipy.linalg.block_diag(*k_hat)
        self.m_hat = scipy.linalg.block_diag(*m_hat)
        self.m_beta = scipy.linalg.block_diag(*m_beta) if self.theta.size else np.zeros((len(boundary), 0))
        independent_pos = {int(g): k for k, g in enumerate(system.independent)}
        dependent_pos = {int(g): k for k, g in enumerate(system.dependent)}
        self._z_cols = np.array([independent_pos[int(g)] for g in self.boundary if int(g) in independent_pos])
        self._b_rows_ind = np.array([k for k, g in enumerate(self.boundary) if int(g) in independent_pos])
        self._b_rows_dep = np.array([k for k, g in enumerate(self.boundary) if int(g) in dependent_pos])
        self._dep_index = np.array([dependent_pos[int(g)] for g in self.boundary if int(g) in dependent_pos])
        self.n_z = self._z_cols.size
        if set(self.boundary.tolist()) & set(np.concatenate([lk["start"] + lk["i"] for lk in self._links]).tolist()):
            raise RuntimeError("boundary and interior DOFs overlap")
        # Recovery of the link DOFs from the boundary DOFs and the interior modal amplitudes,
        # q_full = [x_b | eta] R^T: the identity on the boundary, psi and phi inside each link.
        n_b = self.boundary.size
        recovery = np.zeros((system.n_full, n_b + self.theta.size))
        recovery[self.boundary, np.arange(n_b)] = 1.0
        for lk in self._links:
            rows = lk["start"] + lk["i"]
            recovery[np.ix_(rows, lk["b_offset"] + np.arange(lk["b"].size))] = lk["psi"]
            recovery[np.ix_(rows, n_b + lk["k_offset"] + np.arange(lk["phi"].shape[1]))] = lk["phi"]
        self._recovery_t = np.ascontiguousarray(recovery.T)
        # the largest spread within one link: eigh(K_ii, M_ii) is solved link by link
        self.spread = max((float(t.max() / t.min()) for t in thetas if t.size and t.min() > 0.0), default=1.0)

    # ------------------------------------------------------------------ per-configuration data
    def _boundary_map(self, phi2) -> np.ndarray:
        """T_B(phi2): boundary DOFs of all links from the independent pin DOFs z, (N, n_B, n_z)."""
        (s,) = self.system.dependent_map(phi2, 0)
        tb = np.zeros((phi2.size, self.boundary.size, self.n_z))
        tb[:, self._b_rows_ind, np.arange(self.n_z)] = 1.0
        tb[:, self._b_rows_dep, :] = s[:, self._dep_index][:, :, self._z_cols]
        return tb

    def _configuration_data(self, phi2, lam_top: float) -> _Configurations:
        """Per-configuration data for eigenvalues up to about ``lam_top``.

        Link modes with theta_k >= 20 lam_top ("far" poles) enter D only through
        sum_far m_k m_k^T lam^2 / (theta_k - lam) = lam^2 sum_p x^p Hhat_p with x = lam / theta_ref,
        theta_ref the lowest far theta: a power series truncated after ``_SERIES_TERMS`` terms,
        exact to round-off while x < 1/8 (the evaluation flags larger x as unreliable).
        """
        tb = self._boundary_map(phi2)
        tbt = np.swapaxes(tb, 1, 2)
        a0 = tbt @ self.k_hat @ tb
        b0 = tbt @ self.m_hat @ tb
        g = tbt @ self.m_beta  # (N, n_z, K): g_k = T_B^T m_k
        far = self.theta >= 20.0 * lam_top
        near = ~far
        n, p = phi2.size, self.n_z

        def outer(gk):  # g_k g_k^T flattened: (N, n_z^2, K)
            return (gk[:, :, None, :] * gk[:, None, :, :]).reshape(n, p * p, -1)

        near_kernel = np.swapaxes(outer(g[:, :, near]), 1, 2)
        if np.any(far):
            theta_ref = float(np.min(self.theta[far]))
            ratio = theta_ref / self.theta[far]
            powers = ratio[:, None] ** (np.arange(_SERIES_TERMS) + 1.0)[None, :]  # (K_far, P)
            series = np.swapaxes(np.matmul(outer(g[:, :, far]), powers / theta_ref), 1, 2)
            inv_series = powers.sum(axis=0) / theta_ref
        else:
            theta_ref, series, inv_series = np.inf, np.zeros((n, 0, p * p)), np.zeros(0)
        scale = 1.0 / np.sqrt(np.abs(np.diagonal(a0, axis1=-2, axis2=-1)))
        return _Configurations(
            tb=tb,
            a0=a0,
            b0=b0,
            g=g,
            theta_near=self.theta[near],
            kernel=np.concatenate([near_kernel, series], axis=1),
            theta_ref=theta_ref,
            inv_series=inv_series,
            scale=(scale[:, :, None] * scale[:, None, :]).reshape(phi2.size, -1),
        )

    def _dynamic_stiffness(self, lam, cfg: _Configurations, derivative: bool = True):
        """D(lam) and dD/dlam for lam of shape (N, m): arrays (N, m, n_z^2) (row-major).

        Near poles exactly: with t = lam / (theta - lam), lam^2 / (theta - lam) = lam t, whose
        derivative is t (2 + t); far poles by their power series. Also returns
        sum_k 1 / (theta_k - lam), shape (N, m), and a flag that the series is converged.
        """
        n, m = lam.shape
        lam3 = lam[:, :, None]
        k_near = cfg.theta_near.size
        n_terms = cfg.inv_series.size
        inv = np.subtract(cfg.theta_near, lam3)  # (N, m, K_near)
        np.reciprocal(inv, out=inv)
        inv_sum = inv.sum(axis=-1)
        weights = np.empty((n, 2 * m if derivative else m, k_near + n_terms))
        t = np.multiply(inv, lam3, out=inv)
        np.multiply(t, lam3, out=weights[:, :m, :k_near])
        if derivative:
            np.add(t, 2.0, out=weights[:, m:, :k_near])
            weights[:, m:, :k_near] *= t
        x = lam / cfg.theta_ref
        series_ok = x < 0.125
        if n_terms:
            powers = np.empty((n, m, n_terms))  # x^p, p = 0..P-1
            powers[..., 0] = 1.0
            for q in range(1, n_terms):
                np.multiply(powers[..., q - 1], x, out=powers[..., q])
            inv_sum += powers @ cfg.inv_series
            np.multiply(powers, lam3**2, out=weights[:, :m, k_near:])
            if derivative:
                np.multiply(powers, lam3 * (np.arange(n_terms) + 2.0), out=weights[:, m:, k_near:])
        sums = np.matmul(weights, cfg.kernel)  # (N, 2m, p^2)
        d = cfg.a0.reshape(n, 1, -1) - lam3 * cfg.b0.reshape(n, 1, -1) - sums[:, :m]
        dd = -cfg.b0.reshape(n, 1, -1) - sums[:, m:] if derivative else None
        return d, dd, inv_sum, series_ok

    def _counts(self, lam, cfg: _Configurations, newton: bool = True):
        """Wittrick-Williams count #(eigenvalues < lam) and the Newton step for the
        characteristic polynomial p(lam) = det(K_r - lam M_r) at lam (N, m); with ``newton``
        False only the count (the step is NaN), which saves dD/dlam and the trace.

        p(lam) = c det D(lam) prod_k (theta_k - lam) with c > 0 (block LDL^T), so
        p'/p = tr(D^-1 D') - sum_k 1 / (theta_k - lam): pole-free, unlike det D itself.
        D is scaled by a diagonal congruence per configuration (inertia and p'/p unchanged) that
        tames the stiff pin directions.
        """
        d, dd, inv_sum, series_ok = self._dynamic_stiffness(lam, cfg, derivative=newton)
        d *= cfg.scale[:, None, :]
        p = self.n_z
        shape = lam.shape
        stack = np.moveaxis(d, -1, 0).reshape(p, p, -1)
        if newton:
            dd *= cfg.scale[:, None, :]
            pivots, trace = ldlt_trace(stack, np.moveaxis(dd, -1, 0).reshape(p, p, -1))
            trace = trace.reshape(shape)
        else:
            pivots, trace = ldlt_trace(stack, None), np.full(shape, np.nan)
        pivots = pivots.reshape((p,) + shape)
        reliable = series_ok & np.all(np.isfinite(pivots) & (np.abs(pivots) > 1e-13), axis=0)
        count = self._below(lam) + np.count_nonzero(pivots < 0.0, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = -1.0 / (trace - inv_sum)
        return count, step, reliable

    def _below(self, lam) -> np.ndarray:
        """#(theta < lam) for lam of any shape."""
        return np.searchsorted(np.sort(self.theta), lam, side="left")

    # ------------------------------------------------------------------ solver
    def solve(self, phi2, n_modes: int, anchors: int = 16, link_vectors: bool = False, polished: int | None = None):
        """Natural circular frequencies (N, n_modes) and mass-normalised modes (N, n, n_modes)
        at crank angles ``phi2``.

        Configurations are solved in refinement levels: dense solves at ``anchors`` angles,
        then, level by level, the midpoints of the gaps between solved angles (taken in
        increasing order around the cycle), each started from the linear interpolation of
        its two solved neighbours. Close neighbours give starting values within about 1e-5,
        so most roots converge in two Newton steps.

        With ``link_vectors`` the modes in link coordinates psi = T(phi2) X, (N, n_full,
        n_modes), are returned as a third array (the solver builds them anyway). ``polished``:
        how many of the lowest modes get their Rayleigh quotient (default all; the rest keep
        Newton's root, good to eps times the stiffness ratio).
        """
        phi2 = np.atleast_1d(np.asarray(phi2, dtype=float))
        n = phi2.size
        if self.n_z == 0 or n <= 2 * anchors or self.spread > SPREAD_LIMIT:
            omega, modes = dense_solve(self.system, phi2, n_modes)
            if link_vectors:
                return omega, modes, self.system.full_vectors(modes, phi2)
            return omega, modes
        n_est = min(n_modes + 1, self.system.n)  # one spare mode brackets the highest
        order = np.argsort(np.mod(phi2, 2 * np.pi), kind="stable")
        angle = np.mod(phi2, 2 * np.pi)[order]  # solve in increasing angle, cyclically
        lam = np.full((n, n_est), np.nan)
        modes = np.zeros((n, self.system.n, n_modes))
        anchor_pos = np.unique(np.linspace(0, n, anchors, endpoint=False).astype(int))
        omega_a, modes_a = dense_solve(self.system, phi2[order][anchor_pos], n_est)
        cfg = self._configuration_data(phi2[order], lam_top=1.5 * float(np.max(omega_a[:, -1])) ** 2)
        lam[anchor_pos] = omega_a**2
        modes[anchor_pos] = modes_a[:, :, :n_modes]
        fallback = self._solve_levels(lam, angle, anchor_pos, cfg, n_modes)
        omega, psi = self._polished(lam[:, :n_modes].copy(), modes, fallback, anchor_pos, cfg, polished, link_vectors)
        if np.any(fallback):
            omega_b, modes_b = dense_solve(self.system, phi2[order][fallback], n_modes)
            omega[fallback], modes[fallback] = omega_b, modes_b
        self.fallbacks = int(np.count_nonzero(fallback))
        if link_vectors:
            redo = fallback.copy()
            redo[anchor_pos] = True
            psi[redo] = self.system.full_vectors(modes[redo], phi2[order][redo])
        out = (omega, modes, psi) if link_vectors else (omega, modes)
        if np.array_equal(order, np.arange(n)):  # angles given in increasing order (a sweep)
            return out
        inverse = np.empty_like(order)
        inverse[order] = np.arange(n)
        return tuple(a[inverse] for a in out)

    def _solve_levels(self, lam, angle, anchor_pos, cfg: _Configurations, n_modes: int) -> np.ndarray:
        """Fill ``lam`` (N, n_est; the anchors' rows solved) level by level: the midpoints of the
        gaps between solved angles, each from its neighbours' interpolation by Newton
        (:meth:`_find_roots`). Returns the rows whose roots failed (for the dense fallback)."""
        n = angle.size
        known = np.zeros(n, dtype=bool)
        known[anchor_pos] = True
        fallback = np.zeros(n, dtype=bool)
        steps = np.diff(np.concatenate([angle, [angle[0] + 2 * np.pi]]))
        uniform = np.allclose(steps, 2 * np.pi / n, rtol=1e-9, atol=0.0)
        while not known.all():
            solved = np.nonzero(known)[0]
            nxt = np.roll(solved, -1)
            gap = np.mod(nxt - solved, n)
            gap[gap == 0] = n
            wide = gap > 1
            left, right = solved[wide], nxt[wide]
            mid = np.mod(left + gap[wide] // 2, n)
            if uniform and np.all(gap == gap[0]) and gap[0] % 2 == 0 and solved.size >= 4:
                # equal gaps: cubic through the solved neighbours at -3h, -h, +h, +3h
                h = gap[0] // 2
                lam0 = (
                    9.0 * (lam[left] + lam[right]) - lam[np.mod(left - 2 * h, n)] - lam[np.mod(right + 2 * h, n)]
                ) / 16.0
            else:
                span = np.mod(angle[right] - angle[left], 2 * np.pi)
                frac = np.mod(angle[mid] - angle[left], 2 * np.pi) / np.where(span > 0, span, 1.0)
                lam0 = lam[left] + frac[:, None] * (lam[right] - lam[left])
            roots, ok = self._find_roots(lam0, cfg.take(mid), n_modes)
            good = ok[:, :n_modes].all(axis=1)
            lam[mid] = np.where(good[:, None], roots, lam0)
            fallback[mid[~good]] = True
            known[mid] = True
        return fallback

    def _polished(self, lam_m, modes, fallback, anchor_pos, cfg: _Configurations, polished, link_vectors):
        """The mode shapes of the rows Newton solved (written into ``modes``; a row whose shape
        fails joins ``fallback``), each root replaced by its Rayleigh quotient for the first
        ``polished`` modes. Returns omega (N, n_modes) and psi (N, n_full, n_modes) or None."""
        n, n_modes = lam_m.shape
        solve_vec = ~fallback
        solve_vec[anchor_pos] = False
        rows = np.nonzero(solve_vec)[0]
        vecs, vec_ok, q_full = self._mode_shapes(lam_m[rows], cfg.take(rows))
        # Each root to the precision of its mode: the Rayleigh quotient in square-root form
        # (docs/formulation.md section 6.2); Newton on det D leaves eps x the stiffness ratio.
        # Only the first ``polished`` modes (the sweep's spare modes only carry the tracking).
        top = n_modes if polished is None else min(int(polished), n_modes)
        strain, kinetic = modal_energies(self.system, np.swapaxes(q_full[:, :top], 1, 2))
        usable = vec_ok[:, :top] & (kinetic > 0.0)
        kinetic = np.where(usable, kinetic, 1.0)
        lam_m[rows, :top] = np.where(usable, strain / kinetic, lam_m[rows, :top])
        q_full[:, :top] /= np.sqrt(kinetic)[..., None]
        vecs[:, :, :top] /= np.sqrt(kinetic)[:, None, :]
        modes[rows] = vecs
        # psi (N, n_full, m) as a view of mode-major rows (N, m, n_full): the layout the solver
        # builds, and the one in which psi^T M is one matrix product for the caller
        psi = np.swapaxes(np.empty((n, n_modes, self.system.n_full)), 1, 2) if link_vectors else None
        if link_vectors:
            psi[rows] = np.swapaxes(q_full, 1, 2)
        fallback[rows[~vec_ok.all(axis=1)]] = True
        return np.sqrt(lam_m), psi

    def _find_roots(self, lam0, cfg: _Configurations, n_wanted):
        """Eigenvalue j of every configuration: Newton's method on the characteristic
        polynomial, safeguarded by brackets [lo, hi] with count(lo) <= j < count(hi).

        The first brackets are the geometric midpoints between neighbouring starting values
        (one count evaluation for all modes); a root is accepted only inside a certified
        bracket, count(lo) = j and count(hi) = j + 1, so Newton cannot settle on a neighbouring
        mode. Only the first ``n_wanted`` modes must converge; a further starting value only
        supplies a bracket.
        """
        n, m = lam0.shape
        j = np.broadcast_to(np.arange(m)[None, :], (n, m))
        ends = np.empty((n, m + 1))
        ends[:, 1:-1] = np.sqrt(lam0[:, 1:] * lam0[:, :-1])
        ends[:, 0] = 0.5 * lam0[:, 0]
        ends[:, -1] = lam0[:, -1] * (lam0[:, -1] / lam0[:, -2]) ** 0.5 if m > 1 else 2.0 * lam0[:, -1]
        count_ends, _, ok_ends = self._counts(ends, cfg, newton=False)
        lo = np.where(ok_ends[:, :-1] & (count_ends[:, :-1] <= j), ends[:, :-1], 0.0)
        count_lo = np.where(lo > 0.0, count_ends[:, :-1], 0)
        hi = np.where(ok_ends[:, 1:] & (count_ends[:, 1:] > j), ends[:, 1:], np.inf)
        count_hi = np.where(np.isfinite(hi), count_ends[:, 1:], np.iinfo(np.int64).max)
        lam = lam0.copy()
        result = lam0.copy()
        converged = np.zeros((n, m), dtype=bool)
        converged[:, n_wanted:] = True  # bracket suppliers only
        for _ in range(self.max_iterations):
            rows = np.nonzero(~converged.all(axis=1))[0]
            if rows.size == 0:
                break
            sub = np.ix_(rows, np.arange(m))
            lam_s, jj = lam[sub], j[sub]
            count, step, reliable = self._counts(lam_s, cfg if rows.size == n else cfg.take(rows))
            act = ~converged[sub]
            upd = act & reliable
            lo_s, hi_s, clo_s, chi_s = lo[sub], hi[sub], count_lo[sub], count_hi[sub]
            lower = upd & (count <= jj) & (lam_s >= lo_s)
            upper = upd & (count > jj) & (lam_s <= hi_s)
            lo_s, clo_s = np.where(lower, lam_s, lo_s), np.where(lower, count, clo_s)
            hi_s, chi_s = np.where(upper, lam_s, hi_s), np.where(upper, count, chi_s)
            certified = (clo_s == jj) & (chi_s == jj + 1)
            target = lam_s + step
            newton_ok = reliable & np.isfinite(target) & (target > lo_s) & (target < hi_s)
            # Accept the Newton target of a step below 1e-6: the error left is of order
            # step^2 / (distance to the next root), 1e-12 lambda^2 / gap, and round-off in
            # det D leaves eps x the stiffness ratio (1e-9 and more) anyway; the root is only
            # the shift of the null vector, whose Rayleigh quotient (solve) then gives lambda
            # to about 1e-14. (1e-7 cost an evaluation per root, about 5 % of a sweep; 1e-6
            # sends 1-3 of 1024 configurations to the dense solver, which agrees to 3e-15.)
            # (the step is tested before the bracket: when it is below one ulp of lambda,
            # lam + step == lam is not strictly inside a bracket that ends at lam)
            small_step = reliable & np.isfinite(step) & (np.abs(step) <= 1e-6 * lam_s)
            done = certified & (small_step | (hi_s - lo_s <= 3e-9 * hi_s))
            bisect = np.where(np.isfinite(hi_s), 0.5 * (lo_s + hi_s), 2.0 * np.maximum(lam_s, lo_s))
            new = np.where(newton_ok, target, np.where(reliable, bisect, lam_s * (1.0 + 1e-9)))
            # Newton has settled but the bracket does not yet certify the root (a close
            # neighbour inside): probe just below and just above it instead of bisecting.
            settled = small_step & ~certified
            probe = np.where(clo_s != jj, target * (1.0 - 1e-8), target * (1.0 + 1e-8))
            new = np.where(settled & (probe > lo_s) & (probe < hi_s), probe, new)
            result[sub] = np.where(
                act & done, np.where(small_step, np.clip(target, lo_s, hi_s), 0.5 * (lo_s + hi_s)), result[sub]
            )
            lo[sub], hi[sub], count_lo[sub], count_hi[sub] = lo_s, hi_s, clo_s, chi_s
            converged[sub] |= act & done
            lam[sub] = np.where(act & ~done, new, lam_s)
        return result, converged

    def _mode_shapes(self, lam, cfg: _Configurations):
        """Mass-normalised modes at converged eigenvalues ``lam`` (N, m).

        Returns the modes in reduced coordinates (N, n, m), a flag per mode that the null
        vector was found (residual below 1e-8 of |D|, no pole at the root), and the modes in link
        coordinates (N, m, n_full).
        """
        system = self.system
        n, m = lam.shape
        p = self.n_z
        tb, b0, g = cfg.tb, cfg.b0, cfg.g
        d = self._dynamic_stiffness(lam, cfg, derivative=False)[0].reshape(n, m, p, p)
        finite = np.all(np.isfinite(d), axis=(-1, -2))
        d = np.where(finite[..., None, None], d, np.eye(p))
        # Magnitude reference: the static part T_B^T Khat T_B (D itself vanishes at a root).
        scale = np.broadcast_to(np.linalg.norm(cfg.a0.reshape(n, -1), axis=-1)[:, None], (n, m))
        # Null vector of D by inverse iteration. D is singular to ~1e-9 relative at the root, so
        # one step from a generic start leaves the null vector ~1e9 times stronger than the
        # rest (the residual check confirms); the tiny shift keeps an exactly singular D solvable.
        shifted = d + (1e-13 * scale)[..., None, None] * np.eye(p)
        start = np.broadcast_to(np.linspace(1.0, 2.0, p)[:, None], (n, m, p, 1))
        try:
            z = np.linalg.solve(shifted, start)[..., 0]
        except np.linalg.LinAlgError:
            # D exactly singular in floating point even after the shift (met on a rigid-crank
            # linkage with 14 modes): take every null vector from the SVD instead (slower, the
            # same vectors where both work; the residual check below still applies).
            z = np.linalg.svd(d)[2][..., -1, :]
        z /= np.linalg.norm(z, axis=-1, keepdims=True)
        resid = np.linalg.norm(np.matmul(d, z[..., None])[..., 0], axis=-1)
        ok = finite & np.isfinite(resid) & (resid <= 1e-8 * scale)
        sorted_theta = np.sort(self.theta)
        pos = np.clip(np.searchsorted(sorted_theta, lam), 1, max(sorted_theta.size - 1, 1))
        if sorted_theta.size:
            nearest = np.minimum(np.abs(sorted_theta[pos] - lam), np.abs(sorted_theta[pos - 1] - lam))
            ok &= nearest > 1e-9 * lam
        gz = np.matmul(z, g)  # (N, m, K): m_k^T x_b
        n_b = self.boundary.size
        amplitudes = np.empty((n, m, n_b + self.theta.size))  # [x_b | eta]
        x_b, eta = amplitudes[..., :n_b], amplitudes[..., n_b:]
        np.matmul(z, np.swapaxes(tb, 1, 2), out=x_b)  # (N, m, n_B)
        with np.errstate(divide="ignore", invalid="ignore"):
            np.subtract(self.theta, lam[..., None], out=eta)
            np.divide(lam[..., None], eta, out=eta)
            eta *= gz
        # |q|_M^2 = z^T (T_B^T Mhat T_B) z + 2 sum_k eta_k m_k^T x_b + sum_k eta_k^2
        norm2 = np.einsum("nmi,nmi->nm", z @ b0, z) + np.einsum("nmk,nmk->nm", eta, 2.0 * gz + eta)
        ok &= np.isfinite(norm2) & (norm2 > 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            amplitudes /= np.sqrt(np.where(ok, norm2, 1.0))[..., None]
        if not ok.all():
            amplitudes[~ok] = 0.0
        q_full = amplitudes @ self._recovery_t  # (N, m, n_full)
        modes = np.swapaxes(q_full[..., system.independent], 1, 2)
        return modes, ok, q_full
