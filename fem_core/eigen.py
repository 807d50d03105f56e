"""Eigenanalysis of the mechanism at frozen configurations and over the crank cycle.

Free vibration at a frozen configuration drops the motion terms: K_r(phi2) X = w_n^2 M_r(phi2) X
(the paper's eq. 24-26). Over the cycle the modes are solved at N_FFT configurations
phi2_k = 2 pi k / N_FFT, mass-normalised, made sign-continuous (X_k^T M_k X_(k-1) > 0) and
tracked through close approaches by their overlap rather than by frequency order
(FORMULATION.md section 6). The natural frequencies and modes are then 2 pi-periodic and their
FFT gives the harmonic compositions of the paper's Table 4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.optimize import linear_sum_assignment

from . import fourier
from .assembly import ReducedSystem


def natural_frequencies(system: ReducedSystem, phi2, n_modes: int = 10):
    """Natural circular frequencies (rad/s) and mass-normalised modes at crank angles ``phi2``.

    Returns
    -------
    omega : (N, n_modes) ascending at each angle
    modes : (N, n, n_modes) with X^T M_r X = I
    """
    phi2 = np.atleast_1d(np.asarray(phi2, dtype=float))
    n_modes = _check_modes(system, n_modes)
    omega = np.empty((phi2.size, n_modes))
    modes = np.empty((phi2.size, system.n, n_modes))
    for _ in _solve_chunks(system, phi2, n_modes, omega, modes):
        pass  # the generator fills omega and modes
    return omega, modes


def _solve_chunks(system: ReducedSystem, phi2, n_modes, omega, modes):
    """Solve the frozen eigenproblems chunk by chunk into ``omega`` and ``modes``; yields
    (slice, mass matrices, stiffness matrices) of each chunk so callers can reuse them."""
    chunk = _chunk(system)
    for start in range(0, phi2.size, chunk):
        sel = slice(start, min(start + chunk, phi2.size))
        mass, stiffness = system.mass(phi2[sel]), system.stiffness(phi2[sel])
        for i in range(mass.shape[0]):
            w2, x = scipy.linalg.eigh(
                stiffness[i], mass[i], subset_by_index=[0, n_modes - 1], check_finite=False, driver="gvx"
            )
            omega[start + i] = np.sqrt(np.maximum(w2, 0.0))
            modes[start + i] = x
        yield sel, mass, stiffness


def _check_modes(system: ReducedSystem, n_modes: int) -> int:
    from .errors import FourbarInputError

    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
        raise FourbarInputError(f"modes = {n_modes!r}: must be a whole number of at least 1")
    if n_modes > system.n:
        raise FourbarInputError(f"modes = {n_modes}: the model has only {system.n} DOF")
    return int(n_modes)


def _chunk(system: ReducedSystem) -> int:
    # Bound the batch of dense reduced matrices to about 64 MB.
    return max(1, int(4e6 // (system.n * system.n)))


@dataclass
class EigenSweep:
    """Tracked, sign-continuous modes over one crank cycle.

    Attributes
    ----------
    phi2 : (N,) crank angles 2 pi k / N
    omega : (N, m) natural circular frequencies (rad/s), column j is tracked mode j
    modes : (N, n, m) mass-normalised modal vectors in reduced coordinates
    min_overlap : smallest |X_k^T M_k X_(k-1)| accepted by the tracking (1 = no change)
    system : the ReducedSystem
    """

    phi2: np.ndarray
    omega: np.ndarray
    modes: np.ndarray
    min_overlap: float
    system: ReducedSystem

    @property
    def frequencies_hz(self) -> np.ndarray:
        return self.omega / (2.0 * np.pi)

    @property
    def n_fft(self) -> int:
        return self.phi2.size

    def harmonics_hz(self, n_orders: int = 33):
        """Cosine and sine harmonics (Hz) of each tracked frequency: arrays (n_orders, m)."""
        return fourier.harmonics(self.frequencies_hz, n_orders)


def eigen_sweep(system: ReducedSystem, n_fft: int = 1024, n_modes: int = 10, spare_modes: int = 4) -> EigenSweep:
    """Modes at the ``n_fft`` configurations phi2_k = 2 pi k / n_fft, tracked by overlap.

    ``spare_modes`` extra modes are solved so that a tracked mode can cross the highest
    requested one without being lost. Raises ``RuntimeError`` if the tracked set does not close
    on itself after a full turn (the modes would not be 2 pi-periodic).
    """
    from .errors import FourbarInputError

    if isinstance(n_fft, bool) or not isinstance(n_fft, (int, np.integer)) or n_fft < 8:
        raise FourbarInputError(f"nfft = {n_fft!r}: must be a whole number of at least 8")
    n_modes = _check_modes(system, n_modes)
    n_solve = min(system.n, n_modes + spare_modes)
    phi2 = fourier.sample_angles(n_fft)
    omega = np.empty((n_fft, n_solve))
    modes = np.empty((n_fft, system.n, n_solve))
    min_overlap = 1.0
    labels = np.arange(n_solve)
    for sel, mass, _ in _solve_chunks(system, phi2, n_solve, omega, modes):
        for k in range(max(sel.start, 1), sel.stop):
            overlap = modes[k].T @ mass[k - sel.start] @ modes[k - 1]  # rows new, cols previous
            order = _assignment(overlap)
            tracked = np.abs(overlap[order, labels])
            signs = np.where(overlap[order, labels] < 0.0, -1.0, 1.0)
            omega[k] = omega[k, order]
            modes[k] = modes[k][:, order] * signs
            min_overlap = min(min_overlap, float(np.min(tracked[:n_modes])))
    # Close the cycle: the last configuration must lead back to the first with no relabelling.
    m0 = system.mass(phi2[:1])[0]
    closing = modes[0].T @ m0 @ modes[-1]
    order = _assignment(closing)
    if np.any(order[:n_modes] != np.arange(n_modes)):
        raise RuntimeError(
            "mode tracking does not close after one crank turn: modes swap labels "
            "(increase n_fft or the number of modes)"
        )
    if np.any(np.diag(closing)[:n_modes] < 0.0):
        raise RuntimeError(
            "a tracked mode returns with its sign flipped after one crank turn "
            "(it is 4 pi-periodic); the 2 pi modal reduction does not apply"
        )
    min_overlap = min(min_overlap, float(np.min(np.abs(np.diag(closing))[:n_modes])))
    return EigenSweep(
        phi2=phi2, omega=omega[:, :n_modes], modes=modes[:, :, :n_modes], min_overlap=min_overlap, system=system
    )


def _assignment(overlap: np.ndarray) -> np.ndarray:
    """For each previous mode (column), the new mode (row) it continues as: the permutation
    that maximises the total |overlap|."""
    rows, cols = linear_sum_assignment(-np.abs(overlap))
    order = np.empty(overlap.shape[1], dtype=int)
    order[cols] = rows
    return order
