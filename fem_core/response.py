"""Forced steady-state response of the linkage to its rigid-body inertia loading, and the bending
stress it causes (docs/formulation.md section 23; Cleghorn, Fenton & Tabarrok 1981, the paper's
reference [18]).

The stability analysis keeps the terms of the link Lagrangian that are quadratic in the
deformation (section 2). The terms linear in it, left out there, force the system: every material
point of a link moves rigidly with the acceleration w2^2 abar(x, phi2), and the d'Alembert load
-rhoA w2^2 abar acts on the elastic links. In each link's frame (section 2: reference point O,
unit vectors e along and n across the link)

    abar . e = abar_ox - w~^2 x,        abar . n = abar_on + g x

with w~, g and abar_ox of section 5 and abar_on the reference point's normal acceleration per
w2^2: 0 for crank and rocker (fixed pivots), -L2 sin(phi2 - phi3) for the coupler (O23 on a crank
at constant speed). The load on the link DOFs, per w2^2, is

    Fbar = -( abar_ox int rhoA N_u^T - w~^2 int rhoA x N_u^T + abar_on int rhoA N_v^T + g int rhoA x N_v^T )
           - sum over pin masses m ( n_u abar.e(x_m) + n_v abar.n(x_m) )

The joint reactions do no work on the admissible motions q_full = T q_r, so the reduced load is
T^T Fbar and the modal load psi^T Fbar (psi = T Phi, section 7). Written in the crank angle (the
time form divided by w2^2), eq. (32) at e = 1 gains a right side that does not depend on speed:

    f'' + (1/w2^2) Lambda f + C f' + P f + (1/w2) (D_v f' + D_d f) = g(phi2) = psi^T Fbar      (R1)

(1/w2) (D_v f' + D_d f) is any damping of that form (:class:`ViscousDamping`): beta K damping
(section 15: D_v = beta damping_c, D_d = beta damping_p) or a modal damping ratio zeta
(D_v = 2 zeta diag(w_n(phi2)), D_d = 0).

**Periodic solution by harmonic balance.** f = a_0 + sum_{j=1..H} a_j cos(j phi2) + b_j sin(j phi2)
in (R1), with the coefficient series truncated after 2H harmonics (all that H harmonics of f can
couple), gives one real linear system per speed:

    [ D + B + (1/w2^2) L + (1/w2) B_d ] x = G

with D, L, B as in section 8 (2 pi periodic) and B_d the damping's B. It is singular exactly at
the 2 pi critical speeds of section 8: forced resonance. Three speed-independent matrices are
built once and every speed is one solve (batched).

**The same by the monodromy** (:func:`fem_core.response_stability.monodromy_state`): the state y = (f, f') with the
constant 1 appended, z' = [[A(phi2), b(phi2)], [0, 0]] z, is homogeneous and is integrated over a
revolution by the sixth-order Magnus step of section 9; its transition matrix is
[[Phi(2 pi), y_p], [0, 1]] and the periodic solution starts at y0 = (I - Phi(2 pi))^-1 y_p. A
test checks the one against the other.

**Static correction of the modes left out** (mode acceleration). m modes represent a
quasi-static deflection under a distributed load well but its curvature poorly (one mode gives
the uniform load's peak moment 3 % off on a simply supported beam). The modes above m respond
quasi-statically at any speed where their frequencies are well above the loading harmonics, so
their part is added in closed form at every crank angle:

    q_r = Phi f + w2^2 (K_r^-1 - Phi Lambda^-1 Phi^T) T^T Fbar

(the modes are K_r-orthogonal, so the bracket is the static flexibility of the modes above m).
At low speed the response then tends to the exact quasi-static deflection of the discretised
linkage whatever m.

**Deflection and stress.** In each flexible link, the deflection is the distance from the chord
through the deformed ends, v(x) - (1 - x/L) v(0) - (x/L) v(L) to first order (what the full Exudyn
model measures, section 18), and the bending stress is E (h/2) |kappa|, kappa the element's
curvature (v_xx, or psi_x with shear deformation; axial stress, N/A, is not included). Both are
evaluated at every crank angle of the sweep and at ``POINTS_PER_ELEMENT`` points of every element
(its ends from both sides); the peak over the cycle and the link, where it occurs, and for a link
with a ``yield_strength`` the ratio of peak stress to it (no yield strength: no ratio, nothing is
assumed).

**Stability of that solution.** The periodic solution exists wherever the system matrix is
regular, also inside unstable ranges, where it is unstable:
:func:`fem_core.response_stability.response_stability` gives the Floquet verdict of the same
equations at each speed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse

from .assembly import ReducedSystem
from .errors import FourbarInputError
from .modal import ModalModel
from .response_terms import ViscousDamping, inertia_load
from .settings import ModelSettings, ResponseSettings
from .stability.floquet_inputs import checked_speeds
from .stability.harmonic_balance import real_basis, toeplitz_blocks
from .stability.periodic import PeriodicSystem
from .threads import single_threaded_blas

#: Harmonics H of the periodic response (the coefficients keep 2H), as the stability analysis'
#: N2 = 33: the steel linkage at 150 rad/s is within 2e-4 of the time-domain solution. Case 1,
#: rich in harmonics, needs 64 where forced resonances of high order carry its undamped response
#: (docs/formulation.md section 23); :attr:`ForcedResponse.truncation` says where.
DEFAULT_HARMONICS = 32
#: Evaluation points per element (ends included) for the peaks along a link.
POINTS_PER_ELEMENT = 9
#: Numbers (float64) per batch of the per-speed arrays: 8e6 (64 MB).
_BATCH_NUMBERS = 8e6


# ------------------------------------------------------------------------------ the model
@dataclass(frozen=True)
class LinkSampling:
    """Where a flexible link's peaks are looked for: link coordinates ``x`` (P,), and the rows
    over its DOFs giving the deflection from the chord and the curvature there, (P, n_link)."""

    name: str
    slice: slice
    length: float
    x: np.ndarray
    deflection_rows: np.ndarray
    curvature_rows: np.ndarray
    stress_factor: float  # E h / 2 (Pa m): stress = stress_factor |curvature|
    yield_strength: float | None


@dataclass
class ResponseModel:
    """Everything speed-independent of the forced response (:func:`response_model`).

    Attributes
    ----------
    modal : the ModalModel (eq. 32)
    periodic : its PeriodicSystem with the coefficient series kept to 2 ``harmonics``
    forcing : (N, m) the modal load g(phi2) = psi^T Fbar of (R1) (per w2^2, as (R1) is written
        in the crank angle)
    psi : (N, n_full, m) the modes over the link DOFs
    residual : (N, n_full) the static correction per w2^2 (zero without it)
    links : the flexible links' sampling
    harmonics : H
    """

    modal: ModalModel
    periodic: PeriodicSystem
    forcing: np.ndarray
    psi: np.ndarray
    residual: np.ndarray
    links: tuple[LinkSampling, ...]
    harmonics: int
    static_correction: bool
    points_per_element: int
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def n_modes(self) -> int:
        return self.modal.n_modes

    @property
    def phi2(self) -> np.ndarray:
        return self.modal.phi2


def _link_sampling(system: ReducedSystem, points_per_element: int, sample_points=None) -> tuple[LinkSampling, ...]:
    """The flexible links' evaluation points: ``points_per_element`` per element (ends from both
    sides), or for a link named in ``sample_points`` exactly those link coordinates (m)."""
    out = []
    for lm in system.links:
        if lm.link.rigid:
            continue
        if sample_points and lm.name in sample_points:
            x = np.asarray(sample_points[lm.name], dtype=float)
            if x.ndim != 1 or not x.size or np.any((x < 0.0) | (x > lm.length)):
                raise FourbarInputError(f"sample_points[{lm.name!r}]: link coordinates between 0 and {lm.length} m")
            sf = lm.rows(x)
            v, curvature = sf.v, sf.curvature
        else:
            x, sf = lm.element_samples(points_per_element)
            v, curvature = sf.v, sf.curvature
        v0, vl = lm.translation(0.0)[1], lm.translation(lm.length)[1]
        s = (x / lm.length)[:, None]
        link = lm.link
        out.append(
            LinkSampling(
                name=lm.name,
                slice=system.link_slices[lm.name],
                length=lm.length,
                x=x,
                deflection_rows=v - (1.0 - s) * v0[None, :] - s * vl[None, :],
                curvature_rows=curvature,
                stress_factor=0.5 * link.youngs_modulus * link.thickness,
                yield_strength=link.yield_strength,
            )
        )
    return tuple(out)


def _static_residual(system: ReducedSystem, modal: ModalModel, load: np.ndarray) -> np.ndarray:
    """T (K_r^-1 - X Lambda^-1 X^T) T^T Fbar at every angle (N, n_full), per w2^2."""
    phi2 = modal.phi2
    modes = modal.sweep.modes[:, :, : modal.n_modes]
    lam = np.diagonal(modal.lam, axis1=1, axis2=2)
    out = np.zeros((phi2.size, system.n_full))
    chunk = max(1, int(4e6 // max(system.n**2, 1)))
    for start in range(0, phi2.size, chunk):
        sel = slice(start, min(start + chunk, phi2.size))
        (s_map,) = system.dependent_map(phi2[sel], 0)
        f_r = load[sel][:, system.independent] + np.einsum("kdi,kd->ki", s_map, load[sel][:, system.dependent])
        static = np.linalg.solve(system.stiffness(phi2[sel]), f_r[..., None])[..., 0]
        x = modes[sel]
        retained = np.einsum("kim,km->ki", x, np.einsum("kim,ki->km", x, f_r) / lam[sel])
        q_r = static - retained
        out[sel, system.independent] = q_r
        out[sel, system.dependent] = np.einsum("kdi,ki->kd", s_map, q_r)
    return out


@single_threaded_blas
def check_harmonics(harmonics, n_samples: int) -> None:
    """Refuse H that is not a whole number >= 1 or whose 2H coefficient harmonics ``n_samples``
    crank angles do not resolve."""
    if isinstance(harmonics, bool) or not isinstance(harmonics, (int, np.integer)) or harmonics < 1:
        raise FourbarInputError(f"harmonics = {harmonics!r}: must be a whole number of at least 1")
    if 2 * harmonics > n_samples // 2:
        raise FourbarInputError(
            f"harmonics = {harmonics}: the coefficients need 2H = {2 * harmonics} harmonics, more than the "
            f"{n_samples // 2} that {n_samples} crank angles resolve (raise nfft or lower harmonics)"
        )


def response_model(
    system: ReducedSystem,
    model: ModelSettings | None = None,
    harmonics: int = DEFAULT_HARMONICS,
    static_correction: bool = True,
    modal: ModalModel | None = None,
    points_per_element: int = POINTS_PER_ELEMENT,
    sample_points: dict | None = None,
) -> ResponseModel:
    """The speed-independent parts of the forced response of ``system`` with the modal model of
    ``model`` (:class:`fem_core.settings.ModelSettings`, default 2 modes; the modal model of the
    stability analysis) or the one given as ``modal``, and ``harmonics`` harmonics H in the
    periodic response (module docstring).

    Parameters
    ----------
    static_correction : add the quasi-static part of the modes above the model's
    points_per_element : evaluation points per element for the peaks (ends included)
    sample_points : {link name: link coordinates (m)} to look for that link's peaks at exactly
        those points instead (to measure where another model measures, e.g. Exudyn's nodes)
    """
    model = model or ModelSettings()
    check_harmonics(harmonics, model.n_fft if modal is None else modal.phi2.size)
    modal = modal or model.build(system)
    check_harmonics(harmonics, modal.phi2.size)
    phi2 = modal.phi2
    load = inertia_load(system, phi2)
    psi = system.full_vectors(modal.sweep.modes[:, :, : modal.n_modes], phi2)
    forcing = np.einsum("kim,ki->km", psi, load)
    residual = _static_residual(system, modal, load) if static_correction else np.zeros_like(load)
    periodic = PeriodicSystem(modal.lam, modal.c, modal.p, 2 * int(harmonics), modal.damping_c, modal.damping_p)
    return ResponseModel(
        modal=modal,
        periodic=periodic,
        forcing=forcing,
        psi=psi,
        residual=residual,
        links=_link_sampling(system, points_per_element, sample_points),
        harmonics=int(harmonics),
        static_correction=bool(static_correction),
        points_per_element=int(points_per_element),
    )


# ------------------------------------------------------------------------------ harmonic balance
def series_coefficients(samples: np.ndarray, h: int) -> np.ndarray:
    """Complex Fourier coefficients m = -h..h (index m + h) of samples at 2 pi k / N along axis 0
    (h below the Nyquist order)."""
    spec = np.fft.fft(samples, axis=0) / samples.shape[0]
    return spec[np.mod(np.arange(-h, h + 1), samples.shape[0])]


def _balance_matrices(model: ResponseModel, damping: ViscousDamping | None):
    """Real-basis matrices of the 2 pi periodic harmonic balance of (R1): (A0, L, B_d or None,
    the forcing G, Q^-1 to go back to complex harmonics, j)."""
    key = ("balance", None if damping is None else id(damping))
    if key in model._cache:
        return model._cache[key]
    h = model.harmonics
    j = np.arange(-h, h + 1, dtype=float)
    n = model.n_modes
    q_small, q_small_inv = real_basis(j, 1)
    size = j.size
    # Q = Q_1 (x) I_n with two entries per column: the change of basis costs O(size^2 n^2) as
    # sparse products (a dense triple product would cost size^3 n^2)
    left, right = scipy.sparse.csr_matrix(q_small_inv), scipy.sparse.csr_matrix(q_small.T)

    def to_real(m):
        blocks = (left @ m.reshape(size, -1)).reshape(size, n, size, n)
        moved = (right @ blocks.transpose(2, 0, 1, 3).reshape(size, -1)).reshape(size, size, n, n)
        return moved.transpose(1, 2, 0, 3).real.reshape(size * n, size * n)

    jj = np.kron(j, np.ones(n))
    coef = {k: model.periodic.coefficients(k, 2 * h) for k in ("lam", "c", "p")}
    motion = toeplitz_blocks(coef["p"], j) + toeplitz_blocks(coef["c"], j) * (1j * jj)
    a0 = to_real(np.kron(np.diag(-(j**2)), np.eye(n)) + motion)
    ell = to_real(toeplitz_blocks(coef["lam"], j))
    b_d = None
    if damping is not None:
        velocity, displacement = (series_coefficients(a, 2 * h) for a in (damping.velocity, damping.displacement))
        b_d = to_real(toeplitz_blocks(displacement, j) + toeplitz_blocks(velocity, j) * (1j * jj))
    g = series_coefficients(model.forcing, h)  # (2h + 1, m)
    forcing = (q_small_inv @ g).real.reshape(-1)  # (a_0, a_1, b_1, ...) per mode, slot-major
    out = (a0, ell, b_d, forcing, q_small)
    if damping is None:
        model._cache[key] = out
    return out


def _real_to_samples(x: np.ndarray, n_samples: int) -> np.ndarray:
    """(S, 2H + 1, m) real coefficients (a_0, a_1, b_1, ...) to f at 2 pi k / n_samples: (S, N, m)."""
    h = (x.shape[1] - 1) // 2
    spec = np.zeros((x.shape[0], n_samples // 2 + 1, x.shape[2]), dtype=complex)
    spec[:, 0] = x[:, 0] * n_samples
    spec[:, 1 : h + 1] = 0.5 * n_samples * (x[:, 1::2] - 1j * x[:, 2::2])
    return np.fft.irfft(spec, n=n_samples, axis=1)


@dataclass(frozen=True)
class LinkPeaks:
    """Peaks of one flexible link over the cycle, per speed (each (S,)).

    deflection : m, largest distance from the chord through the deformed ends
    deflection_x, deflection_phi2 : where and when (m from the link's reference end; rad)
    stress : Pa, largest bending stress E (h/2) |v_xx|
    stress_x, stress_phi2 : where and when
    yield_strength : Pa, from the link's description; None: no ratio
    """

    link: str
    length: float
    deflection: np.ndarray
    deflection_x: np.ndarray
    deflection_phi2: np.ndarray
    stress: np.ndarray
    stress_x: np.ndarray
    stress_phi2: np.ndarray
    yield_strength: float | None

    @property
    def deflection_ratio(self) -> np.ndarray:
        """Peak deflection over the link's length."""
        return self.deflection / self.length

    @property
    def stress_ratio(self) -> np.ndarray | None:
        """Peak bending stress over the yield strength; None where the link has none."""
        return None if self.yield_strength is None else self.stress / self.yield_strength


@dataclass
class ForcedResponse:
    """The periodic forced response at ``speeds`` (rad/s): per flexible link its peaks
    (:class:`LinkPeaks`), the real harmonic coefficients of the modal coordinates
    ``coefficients`` (S, 2H + 1, m: a_0, a_1, b_1, ...), and ``truncation`` (S,): the share of the
    top quarter of the harmonics in the modal response (RMS), an estimate of the harmonic balance's
    truncation error."""

    speeds: np.ndarray
    links: dict
    coefficients: np.ndarray
    truncation: np.ndarray
    damping: str
    settings: ResponseSettings


@single_threaded_blas
def forced_response(model: ResponseModel, speeds, damping: ViscousDamping | None = None) -> ForcedResponse:
    """The periodic solution of (R1) at each speed (rad/s) by harmonic balance, and each flexible
    link's peak deflection and bending stress over the cycle (module docstring). At a 2 pi critical
    speed the system is singular (forced resonance) and the peaks are infinite."""
    speeds = checked_speeds(speeds)
    if damping is not None and damping.velocity.shape != model.modal.lam.shape:
        raise FourbarInputError(
            f"damping: matrices of shape {damping.velocity.shape}, the model's are {model.modal.lam.shape}"
        )
    a0, ell, b_d, forcing, _ = _balance_matrices(model, damping)
    size, n, h = a0.shape[0], model.n_modes, model.harmonics
    coefficients = np.empty((speeds.size, 2 * h + 1, n))
    per = max(1, int(_BATCH_NUMBERS // (size * size)))
    for start in range(0, speeds.size, per):
        w = speeds[start : start + per]
        system = np.multiply(ell[None], (1.0 / w**2)[:, None, None])  # one (S, size, size) array, in place
        system += a0[None]
        if b_d is not None:
            system += b_d[None] / w[:, None, None]
        with np.errstate(all="ignore"):
            try:
                x = np.linalg.solve(system, np.broadcast_to(forcing, (w.size, size))[..., None])[..., 0]
            except np.linalg.LinAlgError:  # exactly singular: a 2 pi critical speed hit exactly
                x = np.stack([_solve_or_inf(s, forcing) for s in system])
        coefficients[start : start + w.size] = x.reshape(w.size, 2 * h + 1, n)
    top = 2 * int(np.ceil(0.75 * h)) + 1
    total = np.sqrt(np.sum(coefficients**2, axis=(1, 2)))
    with np.errstate(invalid="ignore", divide="ignore"):
        truncation = np.sqrt(np.sum(coefficients[:, top:] ** 2, axis=(1, 2))) / total
    links = _link_peaks(model, speeds, coefficients)
    settings = ResponseSettings(ModelSettings.of(model.modal), h, model.static_correction, model.points_per_element)
    return ForcedResponse(
        speeds=speeds,
        links=links,
        coefficients=coefficients,
        truncation=truncation,
        damping="none" if damping is None else damping.label,
        settings=settings,
    )


def _solve_or_inf(matrix, rhs):
    try:
        return np.linalg.solve(matrix, rhs)
    except np.linalg.LinAlgError:
        return np.full(rhs.shape, np.inf)


#: The peaks are searched on every ``COARSE_STRIDE``-th crank angle of the sweep, then on every
#: angle within one stride of the best: a component of harmonic j loses at most
#: 1 - cos(pi j stride / N) of its amplitude on the coarse grid (0.75 % for j = 10 at 256 of 1024
#: angles), the refinement takes the peak from there to the sweep's own resolution.
COARSE_STRIDE = 4


def _link_peaks(model: ResponseModel, speeds, coefficients) -> dict:
    """Each flexible link's peaks (:class:`LinkPeaks`) over the sweep's angles and its sampling
    points, searched coarse to fine in the crank angle (:data:`COARSE_STRIDE`)."""
    phi2 = model.phi2
    n_samples = phi2.size
    stride = max(1, min(COARSE_STRIDE, n_samples // 64))
    coarse = np.arange(0, n_samples, stride)
    window = np.arange(-stride + 1, stride)
    # per link and quantity: the rows over the modal coordinates (N, m, P) and of the static
    # correction (N, P), so that a value is f(phi2_k) @ rows[k] + w2^2 residual[k]
    rows = {}
    for ls in model.links:
        psi, r = model.psi[:, ls.slice, :], model.residual[:, ls.slice]
        rows[ls.name] = [
            (np.einsum("pi,kim->kmp", mat, psi), r @ mat.T) for mat in (ls.deflection_rows, ls.curvature_rows)
        ]
    results = {ls.name: [[] for _ in range(6)] for ls in model.links}
    p_max = max((ls.x.size for ls in model.links), default=1)
    per = max(1, int(_BATCH_NUMBERS // (coarse.size * (p_max + model.n_modes))))
    for start in range(0, speeds.size, per):
        w = speeds[start : start + per]
        w2 = (w**2)[:, None, None]
        f = _real_to_samples(coefficients[start : start + w.size], n_samples)  # (S, N, m)
        for ls in model.links:
            for q, (modal_rows, residual_rows) in enumerate(rows[ls.name]):
                values = np.swapaxes(np.swapaxes(f[:, coarse], 0, 1) @ modal_rows[coarse], 0, 1)  # (S, Nc, P)
                values += w2 * residual_rows[coarse][None]
                best = np.argmax(np.abs(values).reshape(w.size, -1), axis=1)
                k_coarse = coarse[best // ls.x.size]
                k = np.mod(k_coarse[:, None] + window[None, :], n_samples)  # (S, W) angles around it
                f_w = np.take_along_axis(f, k[..., None], axis=1)  # (S, W, m)
                fine = np.einsum("swm,swmp->swp", f_w, modal_rows[k]) + w2 * residual_rows[k]
                flat = np.abs(fine).reshape(w.size, -1)
                idx = np.argmax(flat, axis=1)
                kk, pp = np.unravel_index(idx, fine.shape[1:])
                peak = flat[np.arange(w.size), idx] * (1.0 if q == 0 else ls.stress_factor)
                for i, a in enumerate((peak, ls.x[pp], phi2[k[np.arange(w.size), kk]])):
                    results[ls.name][3 * q + i].append(a)
    out = {}
    for ls in model.links:
        d, dx, dphi, s, sx, sphi = (np.concatenate(a) for a in results[ls.name])
        out[ls.name] = LinkPeaks(ls.name, ls.length, d, dx, dphi, s, sx, sphi, ls.yield_strength)
    return out
