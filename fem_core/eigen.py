"""Eigenanalysis of the mechanism at frozen configurations and over the crank cycle.

Free vibration at a frozen configuration drops the motion terms: K_r(phi2) X = w_n^2 M_r(phi2) X
(the paper's eq. 24-26). Over the cycle the modes are solved at N_FFT configurations
phi2_k = 2 pi k / N_FFT, mass-normalised, made sign-continuous and tracked through close
approaches by their overlap rather than by frequency order (docs/formulation.md section 6). The
natural frequencies and modes are then 2 pi-periodic and their FFT gives the harmonic
compositions of the paper's Table 4.

Two solvers give the same answer: ``dense`` (:mod:`fem_core.dense`) solves each configuration
with LAPACK (simple, the reference); ``substructure`` (:mod:`fem_core.substructure`) condenses each link once onto its
pin DOFs and finds all configurations' roots at once, which is much faster for a sweep.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.optimize import linear_sum_assignment

from . import fourier
from .assembly import ReducedSystem, _mesh_text
from .dense import check_angles, dense_solve
from .energy import modal_energies
from .errors import FourbarInputError, ModeTrackingError
from .resources import check_memory, sweep_memory_bytes
from .substructure import SubstructureSolver
from .threads import single_threaded_blas

METHODS = ("substructure", "dense")

#: The fewest crank angles of an eigen sweep (the five-point derivative of eq. 27 needs its stencil
#: and the FFT of the frequencies a few harmonics).
MIN_NFFT = 8


@single_threaded_blas
def natural_frequencies(system: ReducedSystem, phi2, n_modes: int = 10, method: str = "dense"):
    """Natural circular frequencies (rad/s) and mass-normalised modes at crank angles ``phi2``.

    Returns
    -------
    omega : (N, n_modes), ascending at each angle
    modes : (N, n, n_modes) with X^T M_r X = I
    """
    n_modes = check_modes(system, n_modes)
    phi2 = check_angles(phi2)
    if method == "dense":
        return dense_solve(system, phi2, n_modes)
    if method == "substructure":
        return SubstructureSolver(system).solve(phi2, n_modes)
    raise FourbarInputError(f"method = {method!r}: one of {', '.join(METHODS)}")


def check_modes(system: ReducedSystem, n_modes: int) -> int:
    """``n_modes`` as an int, refused by name unless a whole number from 1 to the model's DOF."""
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
        raise FourbarInputError(f"modes = {n_modes!r}: must be a whole number of at least 1")
    if n_modes > system.n:
        raise FourbarInputError(f"modes = {n_modes}: the model has only {system.n} DOF")
    return int(n_modes)


@dataclass
class EigenSweep:
    """Tracked, sign-continuous modes over one crank cycle.

    Attributes
    ----------
    phi2 : (N,) crank angles 2 pi k / N
    omega : (N, m) natural circular frequencies (rad/s); column j is tracked mode j, labelled
        by frequency order at phi2 = 0
    modes : (N, n, m) mass-normalised modal vectors in reduced coordinates
    min_overlap : smallest |overlap| between neighbouring configurations accepted by the
        tracking (1 = no change; near 0.7 would mean two modes mixing half-way)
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


@single_threaded_blas
def eigen_sweep(
    system: ReducedSystem,
    n_fft: int = 1024,
    n_modes: int = 10,
    spare_modes: int = 4,
    method: str = "substructure",
    memory_limit: float | None = None,
) -> EigenSweep:
    """Modes at the ``n_fft`` configurations phi2_k = 2 pi k / n_fft, tracked by overlap.

    ``spare_modes`` extra modes are solved so that a tracked mode can cross the highest
    requested one without being lost. The overlap of neighbouring configurations is measured in
    link coordinates, psi_k^T M psi_(k-1) with psi = T(phi2) X (the mass-weighted overlap of the
    mechanism's deformed shapes; M is the constant block-diagonal link mass matrix).

    Raises ``ModeTrackingError`` if the tracked set does not close on itself after a full turn (the
    modes would not be 2 pi-periodic), and a ResourceLimitError before solving when the estimated
    memory (:func:`fem_core.resources.sweep_memory_bytes`) exceeds ``memory_limit`` (bytes,
    default :func:`fem_core.resources.memory_limit`).
    """
    if isinstance(n_fft, bool) or not isinstance(n_fft, (int, np.integer)) or n_fft < MIN_NFFT:
        raise FourbarInputError(f"nfft = {n_fft!r}: must be a whole number of at least {MIN_NFFT}")
    n_modes = check_modes(system, n_modes)
    check_sweep_memory(system, n_fft, n_modes, spare_modes, memory_limit)
    n_solve = min(system.n, n_modes + spare_modes)
    phi2 = fourier.sample_angles(n_fft)
    if method == "substructure":
        omega, modes, psi = SubstructureSolver(system).solve(phi2, n_solve, link_vectors=True, polished=n_modes)
    else:
        omega, modes = natural_frequencies(system, phi2, n_solve, method)
        psi = system.full_vectors(modes, phi2)  # (N, n_full, m)
    # overlap[k] = psi_k^T M psi_(k-1): rows new (k), columns previous (k-1); [0] closes the cycle
    overlap = np.matmul(_mass_weighted(system, psi), np.roll(psi, 1, axis=0))
    labels = np.arange(n_solve)
    raw, sign, step_order, min_overlap = _track(overlap, n_modes)
    rows = np.arange(n_fft)[:, None]
    closing_raw = step_order[0][raw[-1]]
    if np.any(closing_raw[:n_modes] != labels[:n_modes]):
        raise ModeTrackingError(
            f"modes = {n_modes}: mode tracking does not close after one crank turn, modes swap labels "
            "(increase nfft, or use fewer modes)"
        )
    closing = overlap[0][labels, raw[-1]] * sign[-1]
    flipped = np.nonzero(closing[:n_modes] < 0.0)[0]
    if flipped.size:
        raise ModeTrackingError(
            f"modes = {n_modes}: tracked mode {int(flipped[0]) + 1} returns with its sign flipped after one "
            "crank turn (it is 4 pi-periodic, veering with a neighbour); the 2 pi modal reduction needs "
            "fewer modes"
        )
    min_overlap = min(min_overlap, float(np.min(np.abs(closing[:n_modes]))))
    kept = raw[:, :n_modes]  # the spare modes were only there to be tracked through crossings
    if method == "substructure":
        _polish_spare(system, omega, psi, kept, n_modes)
    omega = omega[rows, kept]
    modes = np.take_along_axis(modes, kept[:, None, :], axis=2)
    modes *= sign[:, None, :n_modes]
    return EigenSweep(phi2=phi2, omega=omega, modes=modes, min_overlap=min_overlap, system=system)


def _mass_weighted(system: ReducedSystem, psi: np.ndarray) -> np.ndarray:
    """psi^T M at every configuration (N, m, n_full), as (M psi)^T (M symmetric) in one product
    of the sparse link mass matrix (block-diagonal: 3 % of its entries at mesh 3) with all
    configurations' vectors side by side. The batched dense product psi^T M took 33 ms of the
    mesh-3 sweep's 200 ms at 1024 configurations; this one 10 ms, equal to 4e-16 relative."""
    n, n_full, m = psi.shape
    mass = sparse.csr_array(system.full_matrix("mass"))
    side_by_side = np.ascontiguousarray(np.moveaxis(psi, 1, 0)).reshape(n_full, n * m)
    return np.ascontiguousarray(np.moveaxis((mass @ side_by_side).reshape(n_full, n, m), 0, 2))


def _track(overlap: np.ndarray, n_modes: int):
    """Labels through the cycle from the overlaps of neighbouring configurations: (raw index of
    each tracked mode at every configuration (N, m), its sign (N, m), the raw step order (N, m),
    the smallest overlap of a tracked mode with itself among the first ``n_modes``)."""
    n_fft, n_solve = overlap.shape[0], overlap.shape[1]
    labels = np.arange(n_solve)
    # Step k: for each raw (frequency-ordered) mode at k-1, the raw mode at k it continues as.
    # Almost everywhere that is the identity; the assignment problem is solved only elsewhere.
    magnitude = np.abs(overlap)
    trivial = np.all(np.argmax(magnitude, axis=1) == labels, axis=1) & np.all(
        magnitude[:, labels, labels] > 0.5, axis=1
    )
    step_order = np.broadcast_to(labels, (n_fft, n_solve)).copy()
    for k in np.nonzero(~trivial)[0]:
        step_order[k] = _assignment(overlap[k])
    # Compose the steps into labels: raw index of each tracked mode at every configuration.
    raw = np.empty((n_fft, n_solve), dtype=int)
    raw[0] = labels
    changes = np.nonzero(~trivial[1:])[0] + 1
    bounds = np.concatenate([[1], changes, [n_fft]])
    current = labels
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        if a in changes:
            current = step_order[a][current]
        raw[a:b] = current
    rows = np.arange(n_fft)[:, None]
    link = overlap[rows[1:], raw[1:], raw[:-1]]  # overlap of each tracked mode with itself
    sign = np.ones((n_fft, n_solve))
    sign[1:] = np.cumprod(np.where(link < 0.0, -1.0, 1.0), axis=0)
    min_overlap = float(np.min(np.abs(link[:, :n_modes]))) if n_fft > 1 else 1.0
    return raw, sign, step_order, min_overlap


def _polish_spare(system, omega, psi, kept, n_polished: int) -> None:
    """The Rayleigh quotient (docs/formulation.md 6.2) of every spare mode that tracking keeps
    (a mode that crosses the top requested one), in place: the solver polished the first
    ``n_polished`` of each configuration only."""
    rows, cols = np.nonzero(kept >= n_polished)
    if rows.size:
        raw = kept[rows, cols]
        strain, kinetic = modal_energies(system, psi[rows, :, raw][:, :, None])
        omega[rows, raw] = np.sqrt(np.maximum(strain[:, 0] / kinetic[:, 0], 0.0))


def check_sweep_memory(system: ReducedSystem, n_fft: int, n_modes: int, spare_modes: int = 4, limit=None) -> float:
    """The estimated memory (bytes) of a sweep, or a ResourceLimitError above ``limit``."""
    return check_memory(
        sweep_memory_bytes(system, n_fft, n_modes, spare_modes),
        f"{_mesh_text(system.mechanism)} elements ({system.n_full} DOF), nfft = {n_fft}, modes = {n_modes}: "
        "the eigen sweep",
        limit,
    )


def _assignment(overlap: np.ndarray) -> np.ndarray:
    """For each previous mode (column), the new mode (row) it continues as: the permutation
    that maximises the total |overlap|."""
    rows, cols = linear_sum_assignment(-np.abs(overlap))
    order = np.empty(overlap.shape[1], dtype=int)
    order[cols] = rows
    return order
