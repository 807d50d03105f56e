"""Critical speeds by harmonic balance (Bolotin; docs/formulation.md section 8), and Hill's method.

On a stability boundary of eq. (32) the solution is periodic with period 2 pi or 4 pi:

    2 pi:  f = sum_{j = -N2..N2} F_j exp(i j phi)
    4 pi:  f = sum_{j = +-1/2, +-3/2, .., +-(N2 - 1/2)} F_j exp(i j phi)

(the paper's eq. 34 and 36 with N2 = 33). Balancing harmonics with the coefficient series
truncated after N1 harmonics (the paper's 16) gives [D + e B + lam L] F = 0 with lam = 1 / w^2:

    D_jj = -j^2 I,   L_jj' = Lambda_(j-j'),   B_jj' = P_(j-j') + i j' C_(j-j'),

a generalised eigenvalue problem whose real positive eigenvalues are the critical speeds
w = lam^(-1/2). It is solved in the real cosine/sine basis (the complex exponential basis is
used only to build it).

Truncation creates spurious eigenvalues. The convergence rule: a critical speed found with N2
harmonics is kept only if (a) the problem with N2 - ``convergence_drop`` harmonics has one of
the same period within a relative ``convergence_rtol`` (default 1e-4) of it, and (b) its
periodic solution is resolved: its dominant half-harmonic index k (the order) is at most N2,
i.e. the dominant harmonic k/2 lies in the lower half of the basis. Spurious values, carried by
the highest harmonics, fail (b) and move by 1e-3 to 1e-1 when N2 changes; resolved ones move by
1e-14 (case 2) to 1e-5 (cases 1 and 3, whose coefficients are rich in harmonics).

Weak spots: boundaries of combination resonances (w near (w_i + w_j) / k with i != j) are not
periodic, so harmonic balance does not see them; a range between two critical speeds can
therefore hide an instability, which is why every range is checked by Floquet. The lowest
speeds need the most harmonics (order k needs N2 well above k / 2).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..threads import single_threaded_blas
from .periodic import PeriodicSystem
from .results import CriticalSpeeds, StabilityResult, stability_tolerance


def _harmonic_indices(period: str, n2: int) -> np.ndarray:
    if period == "2pi":
        return np.arange(-n2, n2 + 1, dtype=float)
    if period == "4pi":
        half = np.arange(0, n2) + 0.5
        return np.concatenate([-half[::-1], half])
    raise ValueError(f"period = {period!r}: '2pi' or '4pi'")


def toeplitz_blocks(coef: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Block matrix [A_(j - j')] for coefficients A_m, m = -H..H (index m + H), zero beyond H."""
    h = (coef.shape[0] - 1) // 2
    n = coef.shape[1]
    diff = np.rint(j[:, None] - j[None, :]).astype(int)
    inside = np.abs(diff) <= h
    blocks = np.zeros((j.size, j.size, n, n), dtype=complex)
    blocks[inside] = coef[diff[inside] + h]
    return blocks.transpose(0, 2, 1, 3).reshape(j.size * n, j.size * n)


def real_basis(j: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Q with F = Q x for real coefficients x = (a_0, a_|j|, b_|j|, ...) of
    f = a_0 + sum a cos(|j| phi) + b sin(|j| phi); and Q^-1."""
    order = np.argsort(np.abs(j) + 0.25 * (j < 0), kind="stable")  # 0, +j1, -j1, +j2, ...
    size = j.size
    q = np.zeros((size, size), dtype=complex)
    col = 0
    positions = {float(v): i for i, v in enumerate(j)}
    done = set()
    for idx in order:
        v = float(j[idx])
        if abs(v) in done:
            continue
        done.add(abs(v))
        if v == 0.0:
            q[positions[0.0], col] = 1.0
            col += 1
            continue
        p_pos, p_neg = positions[abs(v)], positions[-abs(v)]
        q[p_pos, col], q[p_neg, col] = 0.5, 0.5  # cos
        q[p_pos, col + 1], q[p_neg, col + 1] = -0.5j, 0.5j  # sin
        col += 2
    q_full = np.kron(q, np.eye(n))
    return q_full, np.linalg.inv(q_full)


def _cholesky_if_symmetric_definite(b: np.ndarray, ell: np.ndarray):
    """The Cholesky factor of L if B and L are symmetric (to 1e-12) and L positive definite."""
    for m in (b, ell):
        if np.max(np.abs(m - m.T)) > 1e-12 * max(float(np.max(np.abs(m))), 1e-300):
            return None
    try:
        return scipy.linalg.cholesky(0.5 * (ell + ell.T), lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        return None


def _congruence(factor: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """G^-1 A G^-T, symmetrised."""
    half = scipy.linalg.solve_triangular(factor, matrix, lower=True, check_finite=False)
    out = scipy.linalg.solve_triangular(factor, half.T, lower=True, check_finite=False)
    return 0.5 * (out + out.T)


class HarmonicBalance:
    """Critical speeds of eq. (32) by harmonic balance; growth rates by Hill's method.

    Parameters
    ----------
    n_harmonics : N2, harmonics in the periodic solutions (the paper: 33)
    n_coef_harmonics : N1, harmonics kept in Lambda, C, P (the paper: 16)
    convergence_drop, convergence_rtol : the spurious-value filter (see the module docstring);
        ``convergence_drop = 0`` switches it off
    """

    name = "harmonic-balance"

    def __init__(
        self,
        n_harmonics: int = 33,
        n_coef_harmonics: int = 16,
        convergence_drop: int = 4,
        convergence_rtol: float = 1e-4,
    ):
        self.n_harmonics = int(n_harmonics)
        self.n_coef_harmonics = int(n_coef_harmonics)
        self.convergence_drop = int(convergence_drop)
        self.convergence_rtol = float(convergence_rtol)

    def matrices(self, system: PeriodicSystem, period: str, n2: int):
        """The real matrices of eq. (33) for ``period`` ("2pi" or "4pi") with ``n2`` harmonics:
        (D, B, L, j), D the diagonal of -j^2, B the motion terms, L the stiffness series (the
        eigenproblem (D + B) x = -(1 / w^2) L x), j the harmonic indices; used by the critical
        speeds and by their sensitivities."""
        j = _harmonic_indices(period, n2)
        n = system.n
        h = self.n_coef_harmonics
        lam_c, c_c, p_c = (system.coefficients(k, h) for k in ("lam", "c", "p"))
        q, q_inv = real_basis(j, n)
        d = np.kron(np.diag(-(j**2)), np.eye(n))
        ell = toeplitz_blocks(lam_c, j)
        jj = np.kron(j, np.ones(n))
        b = toeplitz_blocks(p_c, j) + toeplitz_blocks(c_c, j) * (1j * jj)[None, :]
        to_real = lambda m: (q_inv @ m @ q).real  # noqa: E731
        return to_real(d), to_real(b), to_real(ell), j

    def _reduced(self, system: PeriodicSystem, period: str, n2: int):
        """The problem's e-independent parts, kept with the system: (Cd, Cb, L, j, w).

        For a Lagrangian system -(D + e B) is symmetric and L positive definite (|B - B^T| /
        |B| = 1.4e-16 measured), so with L = G G^T (Cholesky, once) the critical speeds are the
        eigenvalues of the symmetric Cd + e Cb, Cd = -G^-1 D G^-T, Cb = -G^-1 B G^-T: real by
        construction, and for each e one symmetric eigenvalue problem (5-6 times faster than
        the general one, docs/formulation.md section 8). ``L`` is then the factor G; otherwise it is None and Cd, Cb are
        -L^-1 D, -L^-1 B for the general eigensolver."""
        key = ("harmonic balance", period, n2, self.n_coef_harmonics)
        cache = system.solver_cache
        if key not in cache:
            d, b, ell, j = self.matrices(system, period, n2)
            # The real basis' a_0 columns have norm 1, its cos / sin columns 1 / sqrt(2): the
            # diagonal similarity W^-1 X W with w = 1 / sqrt(2) on a_0 makes the basis unitary up
            # to a scale, so that Hermitian B and L become symmetric (eigenvectors: F = W F').
            w = np.ones(d.shape[0])
            if np.any(j == 0.0):  # the real basis lists a_0 first (see real_basis)
                w[: system.n] = 1.0 / np.sqrt(2.0)
            d, b, ell = (m * (1.0 / w)[:, None] * w[None, :] for m in (d, b, ell))
            factor = _cholesky_if_symmetric_definite(b, ell)
            if factor is not None:
                cache[key] = (_congruence(factor, -d), _congruence(factor, -b), factor, j, w)
            else:
                lu = np.linalg.solve(ell, -np.hstack([d, b]))
                size = d.shape[1]
                cache[key] = (lu[:, :size], lu[:, size:], None, j, w)
        return cache[key]

    def _eigen(self, system: PeriodicSystem, period: str, n2: int, e: float, vectors: bool):
        """Real lam = 1 / w^2 (and the eigenvectors F in the real basis) of -(D + e B) F = lam L F."""
        c_d, c_b, factor, j, w = self._reduced(system, period, n2)
        matrix = c_d + e * c_b
        if factor is not None:
            if not vectors:
                return scipy.linalg.eigvalsh(matrix, check_finite=False), None, j
            lam, y = scipy.linalg.eigh(matrix, check_finite=False)
            vec = scipy.linalg.solve_triangular(factor, y, lower=True, trans="T", check_finite=False)
            return lam, w[:, None] * vec, j
        lam, vec = np.linalg.eig(matrix) if vectors else (np.linalg.eigvals(matrix), None)
        real = np.abs(lam.imag) <= 1e-7 * np.abs(lam.real)
        if vec is not None:
            vec = vec[:, real].real if np.all(np.abs(vec[:, real].imag) < 1e-12) else vec[:, real]
            vec = w[:, None] * vec
        return lam.real[real], vec, j

    def _solve(self, system: PeriodicSystem, period: str, n2: int, e: float):
        """Positive real lam = 1 / w^2 with eigenvectors (real basis), sorted by w."""
        lam, vec, j = self._eigen(system, period, n2, e, vectors=True)
        keep = lam > 0.0
        w = lam[keep] ** -0.5
        vec = vec[:, keep]
        order = np.argsort(w)
        return w[order], vec[:, order], j

    @single_threaded_blas
    def critical_speeds_only(self, system: PeriodicSystem, e: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(2 pi, 4 pi) critical speeds without the convergence filter or eigenvectors: the cheap
        form for scanning many values of e (the stability chart)."""
        return tuple(self._speeds_only(system, period, self.n_harmonics, e) for period in ("2pi", "4pi"))

    def _speeds_only(self, system: PeriodicSystem, period: str, n2: int, e: float) -> np.ndarray:
        """The positive real lam = 1 / w^2 as speeds w, sorted, without eigenvectors."""
        lam, _, _ = self._eigen(system, period, n2, e, vectors=False)
        return np.sort(lam[lam > 0.0] ** -0.5)

    def _describe(self, vectors, j, n):
        """Dominant half-harmonic index k = 2|j| (the order), the runner-up's index and the
        ratio of its energy to the dominant one's (near 1: the order is ambiguous), and the
        modal weights of periodic solutions."""
        if vectors.shape[1] == 0:
            return np.zeros(0, dtype=int), np.zeros(0, dtype=int), np.zeros(0), np.zeros((0, n))
        amp = np.abs(vectors) ** 2  # real basis: a_0, (a, b) per |j|, each n long
        absj = np.unique(np.abs(j))
        per_harmonic = []
        row = 0
        for v in absj:
            width = n if v == 0.0 else 2 * n
            block = amp[row : row + width].reshape(-1, n, amp.shape[1]).sum(axis=0)  # (n, S)
            per_harmonic.append(block)
            row += width
        stack = np.array(per_harmonic)  # (harmonics, n, S)
        energy = stack.sum(axis=1)  # (harmonics, S)
        ranked = np.argsort(-energy, axis=0, kind="stable")
        columns = np.arange(energy.shape[1])
        orders = np.rint(2 * absj[ranked[0]]).astype(int)
        if absj.size > 1:
            # the runner-up among the oscillating harmonics: a static part (j = 0) is no order
            second = np.where(absj[ranked[1]] == 0.0, ranked[min(2, absj.size - 1)], ranked[1])
            runner_up = np.rint(2 * absj[second]).astype(int)
            ratio = energy[second, columns] / np.maximum(energy[ranked[0], columns], 1e-300)
        else:
            runner_up, ratio = orders.copy(), np.zeros(orders.size)
        weights = stack.sum(axis=0).T
        weights = weights / weights.sum(axis=1, keepdims=True)
        return orders, runner_up, ratio, weights

    @single_threaded_blas
    def critical_speeds(self, system: PeriodicSystem, e: float = 1.0) -> CriticalSpeeds:
        """Critical speeds (rad/s) of both periods that pass the convergence filter."""
        out = {}
        for period in ("2pi", "4pi"):
            w, vec, j = self._solve(system, period, self.n_harmonics, e)
            if self.convergence_drop > 0:
                # the filter needs the speeds of the smaller problem, not its eigenvectors
                w_ref = self._speeds_only(system, period, self.n_harmonics - self.convergence_drop, e)
                if w_ref.size:
                    pos = np.clip(np.searchsorted(w_ref, w), 1, w_ref.size - 1)
                    nearest = np.minimum(np.abs(w_ref[pos] - w), np.abs(w_ref[pos - 1] - w))
                    nearest = np.where(w_ref.size > 1, nearest, np.abs(w_ref[0] - w))
                    ok = nearest <= self.convergence_rtol * w
                else:
                    ok = np.zeros(w.size, dtype=bool)
            else:
                ok = np.ones(w.size, dtype=bool)
            orders, runner_up, ratio, weights = self._describe(vec, j, system.n)
            if self.convergence_drop > 0:
                ok &= orders <= self.n_harmonics
            out[period] = (w[ok], orders[ok], weights[ok], w[~ok], runner_up[ok], ratio[ok])
        return CriticalSpeeds(
            period_2pi=out["2pi"][0],
            period_4pi=out["4pi"][0],
            e=e,
            method=self.name,
            orders_2pi=out["2pi"][1],
            orders_4pi=out["4pi"][1],
            mode_weights_2pi=out["2pi"][2],
            mode_weights_4pi=out["4pi"][2],
            rejected_2pi=out["2pi"][3],
            rejected_4pi=out["4pi"][3],
            runner_up_orders_2pi=out["2pi"][4],
            runner_up_orders_4pi=out["4pi"][4],
            order_energy_ratios_2pi=out["2pi"][5],
            order_energy_ratios_4pi=out["4pi"][5],
        )

    def _hill_exponents(self, q0, q1, jj, n):
        """The 2n Floquet multipliers exp(2 pi s) at one speed from the companion form of
        (s^2 + q1 s + q0) F = 0 (see :meth:`stability`); NaN where unresolved."""
        size = jj.size
        companion = np.block([[np.zeros((size, size)), np.eye(size)], [-q0, -q1]])
        s, vec = np.linalg.eig(companion)
        weight = np.abs(vec[:size]) ** 2
        weight /= weight.sum(axis=0)
        edge = (np.abs(jj) > 0.75 * self.n_harmonics)[:, None]
        resolved = np.nonzero((weight * edge).sum(axis=0) < 1e-6)[0]
        centre = np.abs((jj[:, None] * weight[:, resolved]).sum(axis=0))
        folded = s[resolved] - 1j * np.round(s[resolved].imag)
        chosen = []

        def same(a, b):  # equal exponents modulo i (the strip's two edges are one exponent)
            d = a - b
            return abs(d.real) <= 1e-7 * (1.0 + abs(a)) and abs(d.imag - np.round(d.imag)) <= 1e-7

        for k in np.argsort(centre, kind="stable"):
            if not any(same(folded[k], folded[c]) for c in chosen):
                chosen.append(k)
            if len(chosen) == 2 * n:
                break
        row = np.full(2 * n, np.nan, dtype=complex)
        row[: len(chosen)] = np.exp(2.0 * np.pi * folded[chosen])
        return row

    # ------------------------------------------------------------------ Hill's method
    @single_threaded_blas
    def stability(self, system: PeriodicSystem, speeds, e: float = 1.0) -> StabilityResult:
        """Floquet multipliers by Hill's method: f = exp(s phi) sum_j F_j exp(i j phi),
        j = -N2..N2, a quadratic eigenvalue problem in the characteristic exponent s.

        Its 2n (2 N2 + 1) eigenvalues are copies s + i m of the 2n Floquet exponents, spoilt
        near the truncation edge. Kept: eigenvalues whose eigenvectors carry less than 1e-6 of
        their energy in the outer quarter of the harmonics; their exponents folded into the strip
        -1/2 < Im s <= 1/2 and deduplicated; the 2n with eigenvectors best centred on j = 0
        represent the exponents; mu = exp(2 pi s). Weak spot: the truncation must resolve the
        solution's harmonic content, so low speeds need many harmonics; where fewer than 2n
        exponents are resolved the missing multipliers are NaN.
        """
        speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
        n = system.n
        j = _harmonic_indices("2pi", self.n_harmonics)
        h = self.n_coef_harmonics
        lam_c, c_c, p_c = (system.coefficients(k, h) for k in ("lam", "c", "p"))
        ell = toeplitz_blocks(lam_c, j)
        cc = toeplitz_blocks(c_c, j)
        pp = toeplitz_blocks(p_c, j)
        jj = np.kron(j, np.ones(n))
        q1 = np.diag(2j * jj) + e * cc
        base = np.diag(-(jj**2)) + e * pp + e * cc * (1j * jj)[None, :]
        mult = np.empty((speeds.size, 2 * n), dtype=complex)
        for i, w in enumerate(speeds):
            mult[i] = self._hill_exponents(base + ell / w**2, q1, jj, n)
        return StabilityResult(
            speeds=speeds, multipliers=mult, e=e, method="hill", tolerance=stability_tolerance(system)
        )
