"""A linear periodic system in the form of the paper's eq. (32):

    f'' + (1/w^2) lam(phi) f + e c(phi) f' + e p(phi) f = 0,       ' = d/dphi,

with lam, c, p 2 pi-periodic (n x n), w the speed (rad/s) and e the fictitious parameter. Given
as samples at phi_k = 2 pi k / N; between samples it is the trigonometric interpolant, truncated
after ``n_harmonics`` harmonics if asked (the paper keeps 16).

Optionally, for stiffness-proportional material damping D = beta K (not in the paper), two more
sampled matrices: the equation gains (beta / w) (damping_c f' + damping_p f); beta (s) is given
to the Floquet method, not stored here. A modal damping ratio zeta (docs/formulation.md section
20) needs nothing more: in time it is 2 zeta lam^(1/2) on the modal velocities, in the crank
angle (zeta / w) modal_damping f' with modal_damping = 2 lam^(1/2), derived from lam; zeta too
is given to the Floquet method.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import FourbarInputError


@dataclass(frozen=True)
class PeriodicSystem:
    """Samples lam, c, p of shape (N, n, n) at phi_k = 2 pi k / N.

    ``n_harmonics`` (None: all up to the Nyquist order) truncates the Fourier series used
    between samples and by the methods.
    """

    lam: np.ndarray
    c: np.ndarray
    p: np.ndarray
    n_harmonics: int | None = None
    damping_c: np.ndarray | None = None
    damping_p: np.ndarray | None = None

    def __post_init__(self):
        arrays = []
        names = ("lam", "c", "p") + tuple(k for k in ("damping_c", "damping_p") if getattr(self, k) is not None)
        for name in names:
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim == 1:
                a = a[:, None, None]
            if a.ndim != 3 or a.shape[1] != a.shape[2]:
                raise FourbarInputError(f"{name}: expected shape (N, n, n), got {np.shape(getattr(self, name))}")
            arrays.append(a)
            object.__setattr__(self, name, a)
        shapes = {a.shape for a in arrays}
        if len(shapes) != 1:
            raise FourbarInputError(f"{', '.join(names)}: shapes differ ({', '.join(str(s) for s in shapes)})")
        if arrays[0].shape[0] < 4:
            raise FourbarInputError(f"lam: needs at least 4 samples over the period, got {arrays[0].shape[0]}")
        nyq = arrays[0].shape[0] // 2
        if self.n_harmonics is not None and not (0 <= self.n_harmonics <= nyq):
            raise FourbarInputError(f"n_coef_harmonics = {self.n_harmonics}: must be between 0 and {nyq}")

    @cached_property
    def is_lagrangian(self) -> bool:
        """True when lam is symmetric, c skew and skew(p) = c'/2 (to 1e-9 relative): the
        structure of an equation derived from a Lagrangian, which the Floquet integrator then
        preserves exactly."""
        from ..fourier import derivative

        def scale(a):
            return max(float(np.max(np.abs(a))), 1e-300)

        lam_ok = np.max(np.abs(self.lam - np.swapaxes(self.lam, 1, 2))) <= 1e-9 * scale(self.lam)
        c_ok = np.max(np.abs(self.c + np.swapaxes(self.c, 1, 2))) <= 1e-9 * scale(self.c)
        skew_p = 0.5 * (self.p - np.swapaxes(self.p, 1, 2))
        dc = derivative(self.c, 1, "spectral") if self.c.any() else np.zeros_like(self.c)
        p_ok = np.max(np.abs(skew_p - 0.5 * dc)) <= 1e-9 * max(scale(self.p), scale(dc))
        return bool(lam_ok and c_ok and p_ok)

    @cached_property
    def solver_cache(self) -> dict:
        """Derived data the solvers keep with the system they belong to (Floquet's step arrays
        of the last step count and its scale estimates, while a revolution is integrated its
        Gauss-point values (:meth:`at_step_nodes`), harmonic balance's reduced matrices),
        dropped with it: the system is immutable, so nothing here can go stale."""
        return {}

    @property
    def n(self) -> int:
        return self.lam.shape[1]

    @property
    def n_samples(self) -> int:
        return self.lam.shape[0]

    @property
    def max_harmonic(self) -> int:
        return self.n_samples // 2 if self.n_harmonics is None else self.n_harmonics

    @cached_property
    def bandwidth(self) -> int:
        """Highest harmonic carrying more than 1e-10 of the largest coefficient of lam, c or p
        (at most ``max_harmonic``): what the Floquet step count has to resolve."""
        h = self.max_harmonic
        mags = [np.abs(np.fft.rfft(getattr(self, k), axis=0))[: h + 1].max(axis=(1, 2)) for k in ("lam", "c", "p")]
        above = [np.nonzero(m[1:] > 1e-10 * m.max())[0] for m in mags if m.max() > 0]
        return int(max([a[-1] + 1 for a in above if a.size] or [0]))

    def coefficients(self, name: str, n_harmonics: int | None = None) -> np.ndarray:
        """Complex Fourier coefficients A_m, m = -H..H, of ``name``: (2H + 1, n, n), index m + H.

        A(phi) = sum_m A_m exp(i m phi). The Nyquist term (m = N/2 for even N) is split evenly
        between +N/2 and -N/2 so that the real interpolant is reproduced.
        """
        samples = getattr(self, name)
        n_s = self.n_samples
        h = self.max_harmonic if n_harmonics is None else min(n_harmonics, self.max_harmonic)
        spec = np.fft.fft(samples, axis=0) / n_s
        m = np.arange(-h, h + 1)
        coef = spec[np.mod(m, n_s)]
        if n_s % 2 == 0 and h == n_s // 2:
            coef[0] *= 0.5
            coef[-1] *= 0.5
        return coef

    @property
    def has_damping(self) -> bool:
        return self.damping_c is not None or self.damping_p is not None

    @cached_property
    def modal_damping(self) -> np.ndarray:
        """2 lam^(1/2) at the samples (N, n, n): a modal damping ratio zeta adds
        (zeta / w) modal_damping f' to the equation, 2 zeta w_n,j on each modal velocity in time
        (docs/formulation.md section 22). For the mechanism lam = diag(w_n,j^2(phi)), so the
        damping follows each mode's frequency around the cycle; in general the symmetric square
        root, which needs lam positive definite at every sample."""
        sym = 0.5 * (self.lam + np.swapaxes(self.lam, 1, 2))
        values, vectors = np.linalg.eigh(sym)
        if not np.all(values > 0.0):
            k = int(np.argmin(np.min(values, axis=1)))
            raise FourbarInputError(
                f"damping_ratio: lam has the eigenvalue {float(np.min(values[k])):.3g} at sample {k}; a modal damping "
                "ratio needs positive natural frequencies (lam positive definite)"
            )
        return 2.0 * (vectors * np.sqrt(values)[:, None, :]) @ np.swapaxes(vectors, 1, 2)

    def evaluate(self, phi, names=("lam", "c", "p")) -> tuple[np.ndarray, ...]:
        """``names`` (default lam, c, p) at arbitrary angles, (len(phi), n, n) each, from the
        (truncated) series; a damping matrix that is not given evaluates to zero."""
        phi = np.atleast_1d(np.asarray(phi, dtype=float))
        h = self.max_harmonic
        m = np.arange(-h, h + 1)
        basis = np.exp(1j * np.outer(phi, m))  # (P, 2H + 1)
        out = []
        for name in names:
            if getattr(self, name) is None:
                out.append(np.zeros((phi.size, self.n, self.n)))
                continue
            coef = self.coefficients(name)
            out.append(np.tensordot(basis, coef, axes=(1, 0)).real)
        return tuple(out)

    def on_grid(self, n_points: int, offset: float = 0.0, names=("lam", "c", "p")) -> tuple[np.ndarray, ...]:
        """``names`` at the uniform grid phi_k = (k + offset) 2 pi / n_points, k = 0 .. n_points - 1,
        (n_points, n, n) each: the values of :meth:`evaluate` there (to round-off, about 1e-16 of
        the largest coefficient times log2 n_points), by one inverse real FFT per matrix instead of
        a sum over 2H + 1 harmonics per point (with H = 64, 10 modes and 16384 points, 25 times
        less work). Harmonics above n_points / 2 fold onto the grid exactly: exp(i m phi_k) is
        periodic in m with period n_points there (docs/formulation.md section 9)."""
        h = self.max_harmonic
        m = np.arange(-h, h + 1)
        half = n_points // 2 + 1
        shift = np.exp(2j * np.pi * offset * m / n_points)
        out = []
        for name in names:
            if getattr(self, name) is None:
                out.append(np.zeros((n_points, self.n, self.n)))
                continue
            coef = self.coefficients(name) * shift[:, None, None]
            bins = np.zeros((n_points, self.n, self.n), dtype=complex)
            np.add.at(bins, np.mod(m, n_points), coef)
            # real values: the folded bins are Hermitian, the half spectrum determines them
            out.append(np.fft.irfft(bins[:half], n=n_points, axis=0) * n_points)
        return tuple(out)

    def at_step_nodes(self, n_steps: int, nodes, start: int, count: int, names, budget: float) -> tuple:
        """``names`` at the points (k + c) 2 pi / n_steps of the steps k = start .. start + count - 1
        of a revolution of ``n_steps`` and each node fraction c of ``nodes``, node-major:
        (len(nodes) count, n, n) each. Where the whole revolution's values (of these and the names
        already kept) take at most ``budget`` numbers they come from :meth:`on_grid`, kept in
        ``solver_cache["step nodes"]`` for one step count and the calling thread (the blocks of a
        revolution share them; the caller drops them when done; two threads integrating the same
        system keep their own, so neither clears the other's and whether a value comes from the
        FFT or the sum never depends on timing); beyond it from :meth:`evaluate` at the block's
        points."""
        if not (0 <= start and start + count <= n_steps):
            raise ValueError(f"steps {start} .. {start + count - 1}: outside the revolution's 0 .. {n_steps - 1}")
        store = self.solver_cache.setdefault("step nodes", {}).setdefault(threading.get_ident(), {})
        key = (n_steps, tuple(nodes))
        grids = store.get(key, {})
        if len(nodes) * len(set(grids) | set(names)) * n_steps * self.n**2 > budget:
            h = 2.0 * np.pi / n_steps
            starts = (start + np.arange(count)) * h
            return self.evaluate(np.concatenate([starts + c * h for c in nodes]), names)
        if key not in store:
            store.clear()  # one step count at a time keeps memory bounded
            store[key] = grids
        for name in names:
            if name not in grids:
                grids[name] = [self.on_grid(n_steps, c, (name,))[0] for c in nodes]
        return tuple(np.concatenate([g[start : start + count] for g in grids[name]]) for name in names)

    @classmethod
    def from_modal(cls, modal, n_harmonics: int | None = 16) -> PeriodicSystem:
        """The system of eq. (32) of a :class:`~fem_core.modal.ModalModel`, its series truncated
        after ``n_harmonics`` harmonics (the paper's N1 = 16), damping matrices included."""
        return cls(modal.lam, modal.c, modal.p, n_harmonics, modal.damping_c, modal.damping_p)

    def truncated(self, n_harmonics: int) -> PeriodicSystem:
        """The same system with its series truncated after ``n_harmonics`` harmonics."""
        return PeriodicSystem(self.lam, self.c, self.p, n_harmonics, self.damping_c, self.damping_p)
