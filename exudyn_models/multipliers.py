"""Floquet multipliers of the Exudyn model itself at a constant crank speed (docs/formulation.md
section 24).

The Benettin growth rate (:mod:`exudyn_models.benettin`) measures one number, ln max|mu|. This
module estimates the dominant multipliers themselves, so that the referee checks their moduli
and the type of the instability: a real positive multiplier beyond 1 (period 2 pi), a real
negative one (4 pi) or a complex pair (a combination resonance).

In linear-stability mode the straight, rigidly moving mechanism is an exact solution and the
disturbances about it follow a 2 pi-periodic linear system; its monodromy matrix maps a
disturbance at the start angle to the one a revolution later, where the configuration is the
same again. It is estimated on a Krylov subspace:

* the basis: the constrained modes of the model straight at the start angle
  (:func:`~exudyn_models.frequencies.constrained_modes`, mass-orthonormal), in which a
  disturbance (dq, dv) has the coordinates z = (w_j phi_j' M dq, phi_j' M dv); |z| is the
  energy norm of the disturbance (the kinetic and the unstressed strain energy);
* revolution 1: 2k perturbed copies of the mechanism next to the nominal one in one Exudyn
  system, copy j displaced along mode j, copy k + j moving along it (j = 1..k), integrated
  together for one revolution; the separations from the nominal copy at its end, in the modal
  coordinates, are the monodromy matrix applied to the 2k start vectors. Their projection on
  the start vectors alone is the 2k x 2k modal monodromy estimate;
* each further revolution starts the copies along an orthonormal basis of the previous
  revolution's images (one block of a block Krylov sequence), and the Rayleigh-Ritz
  eigenvalues of the monodromy on the span of all start vectors are the estimates: the dominant
  multipliers converge like a subspace iteration's, and what a fixed modal basis cuts off
  (the revolution carries every disturbance a little into higher modes) is taken in.

Each estimate comes with its relative Ritz residual |M y - mu y| / |mu| (y its unit vector);
those beyond RESIDUAL_LIMIT are artefacts of the subspace and are not reported. As in the
Benettin loop, the separations are scaled back to a common size several times per revolution
(the map is linear, so the scales are only bookkept; the size is the mass-weighted distance,
which does not change as the links turn) and the nominal copy is put back on the exact straight
solution each time; a piece after which the nominal drifted by more than NOMINAL_DRIFT of a
link's length, or a separation grew beyond the linear range, is repeated at half the length.
The estimate is repeated with the step halved; what that moves ln max|mu| by is the growth
this referee resolves at the speed. A solver failure is reported with its reason, never as a
result.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from fem_core.mechanism import Mechanism

from .beams import DEFAULT_BEAM
from .benettin import NOMINAL_DRIFT, IntegratedModel
from .builder import build_fourbar
from .cancellation import update_load_variables
from .exact import exact_state
from .frequencies import constrained_modes
from .integrator import SPECTRAL_RADIUS, simulation_mechanism
from .multiplier_records import ExudynMultipliers
from .settings import RunSettings
from .solver import message, set_state, solve

#: Constrained modes whose displacement and velocity start the copies (2 k perturbed copies).
MODES = 4
#: Revolutions integrated (Krylov blocks) at least and at most: 1 is the plain 2k x 2k modal
#: projection; beyond the minimum the run goes on while the leading estimate is not converged
#: (a weakly unstable mode dominates the others slowly: tests/data/steel.toml at 333.9 rad/s,
#: max|mu| = 1.90, still has a residual of 0.06 after two revolutions).
REVOLUTIONS = 2
MAX_REVOLUTIONS = 5
#: Directions of the Krylov basis whose singular value is below this fraction of the largest
#: are dropped (the images of a revolution repeat directions already in the basis at stable
#: speeds, where the monodromy nearly maps the low modes onto themselves).
BASIS_CUTOFF = 1e-5
#: Ritz values whose relative residual exceeds this are not reported: they are artefacts of
#: the subspace, not multipliers of the monodromy (a pinned-pinned beam under a periodic axial
#: load, tests/test_exudyn_multipliers.py: the Mathieu multipliers come out with residuals of
#: 1e-5, the one or two left over with 0.8; the four-bar's between 1e-6 and 4e-2).
RESIDUAL_LIMIT = 0.05
#: Largest coordinate of a copy's separation between two renormalisations, in units of the
#: initial perturbation: a hundredfold perturbation moves the Benettin runs' growth by 2e-3 per
#: revolution at most (case 1 at 331.7 rad/s; 5e-4 at 181.2), so the motion is linear there.
SEPARATION_LIMIT = 100.0
#: Shortest piece between renormalisations, in steps.
MIN_PIECE_STEPS = 8


@dataclass(frozen=True)
class MultiplierSettings:
    """How one multiplier estimate runs (SI units).

    Attributes
    ----------
    modes : k, constrained modes at the start angle whose displacement and velocity start the
        2k perturbed copies
    revolutions, max_revolutions : Krylov blocks, one revolution each, at least and at most
        (1: the 2k x 2k modal projection); between the two the run goes on while the leading
        candidate (the largest Ritz value whose residual is within 10 RESIDUAL_LIMIT) has a
        residual above RESIDUAL_LIMIT
    check_convergence : also run with the step halved; the estimate is the finer run, its
        ``spread`` what the halving moved ln max|mu| by
    elements_per_link, damping, perturbation, steps_per_revolution, spectral_radius, phi2,
    renormalisations, samples, beam : as in :class:`~exudyn_models.settings.RunSettings`
    """

    modes: int = MODES
    revolutions: int = REVOLUTIONS
    max_revolutions: int = MAX_REVOLUTIONS
    check_convergence: bool = True
    elements_per_link: int = 8
    damping: float = 0.0
    perturbation: float = 1e-7
    steps_per_revolution: int | None = None
    spectral_radius: float = SPECTRAL_RADIUS
    phi2: float = 0.0
    renormalisations: int = 4
    samples: int = 16
    beam: str = DEFAULT_BEAM

    def __post_init__(self):
        if self.modes < 1:
            raise ValueError(f"modes = {self.modes}: must be at least 1")
        if not 1 <= self.revolutions <= self.max_revolutions:
            raise ValueError(
                f"revolutions = {self.revolutions}, max_revolutions = {self.max_revolutions}: "
                "need 1 <= revolutions <= max_revolutions"
            )
        self.run_settings()  # its own checks (elements, damping)

    def run_settings(self) -> RunSettings:
        """The integration's settings in the form the shared model builder takes."""
        return RunSettings(
            elements_per_link=self.elements_per_link,
            linear_stability=True,
            damping=self.damping,
            perturbation=self.perturbation,
            steps_per_revolution=self.steps_per_revolution,
            spectral_radius=self.spectral_radius,
            phi2=self.phi2,
            samples=self.samples,
            renormalisations=self.renormalisations,
            beam=self.beam,
        )


# ---------------------------------------------------------------------------- the estimator
@dataclass
class ModalBasis:
    """Mass-orthonormal constrained modes of one copy: frequencies ``omega`` (rad/s, K),
    ``shapes`` (n x K, in the copy's coordinates) and the copy's mass matrix (n x n)."""

    omega: np.ndarray
    shapes: np.ndarray
    mass: np.ndarray

    def __post_init__(self):
        self._projection = self.shapes.T @ self.mass  # phi' M

    @classmethod
    def of(cls, mbs, coordinates: np.ndarray) -> ModalBasis:
        """All constrained modes of the assembled one-copy system ``mbs`` at its initial state,
        restricted to ``coordinates`` (the copy's ODE2 indices; the others are held by joints)."""
        omega, vectors = constrained_modes(mbs)
        mass = np.asarray(mbs.ComputeLinearizedSystem()[0])[np.ix_(coordinates, coordinates)]
        return cls(omega, vectors[coordinates], mass)

    @property
    def size(self) -> int:
        return self.omega.size

    def coordinates(self, dq: np.ndarray, dv: np.ndarray) -> np.ndarray:
        """z = (w_j phi_j' M dq, phi_j' M dv): |z|^2 / 2 is the disturbance's energy."""
        return np.concatenate([self.omega * (self._projection @ dq), self._projection @ dv])

    def distance(self, dq: np.ndarray, dv: np.ndarray) -> float:
        """sqrt(w_1^2 dq' M dq + dv' M dv): a size of a disturbance that does not depend on the
        configuration (the mass matrix of ANCF cables and rigid bodies is constant), which the
        modal coordinates of the start configuration are not once the links have turned."""
        return float(np.sqrt(self.omega[0] ** 2 * (dq @ self.mass @ dq) + dv @ self.mass @ dv))

    def state(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The disturbance (dq, dv) with modal coordinates z."""
        n = self.size
        return self.shapes @ (z[:n] / self.omega), self.shapes @ z[n:]


@dataclass
class CopySystem:
    """An Exudyn system of one nominal copy (0) and perturbed copies of the same model,
    integrated period by period.

    Attributes
    ----------
    copies : each copy's ODE2 indices, in the same order for every copy
    period, steps : the period of the excitation (s) and the fixed steps in it
    solve : (start, end) -> Exudyn SimulationSettings of one fixed-step integration
    reference : the exact nominal solution, t -> (q, v) of the whole system (every copy on it):
        the start, and with ``reset_nominal`` where the nominal copy is put back at every
        renormalisation (its own forced drift grows at the unstable rate too)
    drift : the nominal copy's largest drift from the exact solution over the last solve, over
        its link's length (the renormalisations are doubled beyond NOMINAL_DRIFT); None: the
        nominal cannot drift
    restart : called with the start time before each solve (None: nothing to do); the
        four-bar's cancellation loads are set by a pre-step hook to each step's end time, so a
        piece repeated from an earlier time has to set them back first
    """

    mbs: object
    copies: list
    period: float
    steps: int
    solve: Callable
    reference: Callable
    reset_nominal: bool = True
    drift: Callable | None = None
    restart: Callable | None = None


@dataclass
class MonodromyEstimate:
    """The multipliers (complex, largest modulus first; at most 2 k, those whose relative Ritz
    residual is within RESIDUAL_LIMIT) with their residuals, the renormalisations per revolution
    used, the nominal copy's largest drift and the revolutions integrated."""

    multipliers: np.ndarray
    residuals: np.ndarray
    pieces: int
    peak_drift: float
    revolutions: int


def estimate_multipliers(
    system: CopySystem,
    basis: ModalBasis,
    modes: int,
    revolutions: int = REVOLUTIONS,
    perturbation: float = 1e-7,
    pieces: int = 4,
    max_revolutions: int | None = None,
) -> MonodromyEstimate:
    """The dominant Floquet multipliers per period from 2 ``modes`` perturbed copies (see the
    module docstring) over ``revolutions`` periods, and on up to ``max_revolutions`` (default:
    the same) while the leading candidate is not converged. ``perturbation``: the largest
    coordinate (m) of a copy's initial displacement along the first mode; every start vector
    has that energy. Raises
    :class:`~exudyn_models.solver.SolverFailure` if an integration fails."""
    count = 2 * modes
    if len(system.copies) != count + 1:
        raise ValueError(f"{len(system.copies)} copies: need the nominal and 2 x {modes} perturbed ones")
    if basis.size < modes:
        raise ValueError(f"modes = {modes}: the model has only {basis.size} constrained modes")
    n = basis.size
    start = np.zeros((2 * n, count))
    start[np.arange(modes), np.arange(modes)] = 1.0  # displacement along mode j
    start[n + np.arange(modes), modes + np.arange(modes)] = 1.0  # velocity along mode j
    norm = basis.omega[0] * perturbation / float(np.max(np.abs(basis.shapes[:, 0])))
    blocks, images = [], []
    peak_drift, piece_steps, pieces = 0.0, max(MIN_PIECE_STEPS, system.steps // pieces), 0
    for revolution in range(max(revolutions, max_revolutions or revolutions)):
        image, piece_steps, drift, pieces = _revolution(
            system, basis, start, revolution, piece_steps, norm, SEPARATION_LIMIT * perturbation
        )
        peak_drift = max(peak_drift, drift)
        blocks.append(start)
        images.append(image)
        start = np.linalg.qr(image)[0]
        if revolution + 1 < revolutions:
            continue
        mu, residuals = _ritz(np.hstack(blocks), np.hstack(images))
        order = np.argsort(-np.abs(mu))
        candidates = order[residuals[order] <= 10.0 * RESIDUAL_LIMIT]
        if candidates.size and residuals[candidates[0]] <= RESIDUAL_LIMIT:
            break
    keep = order[residuals[order] <= RESIDUAL_LIMIT][:count]
    return MonodromyEstimate(mu[keep], residuals[keep], pieces, peak_drift, len(blocks))


def _revolution(
    system: CopySystem, basis: ModalBasis, start: np.ndarray, revolution: int, piece_steps: int, norm, limit
):
    """One period from the start vectors ``start`` (modal coordinates, one unit column per
    copy, scaled by ``norm``), in pieces of ``piece_steps`` steps between renormalisations (each
    separation back to the distance ``norm``, :meth:`ModalBasis.distance`). A piece after which
    a coordinate of a separation exceeds ``limit`` or the nominal copy drifted by more than
    NOMINAL_DRIFT is repeated at half the length (down to MIN_PIECE_STEPS), and the pieces stay
    that short. Returns (the images of the start vectors under the monodromy, the piece length
    reached, the nominal's largest drift, the number of pieces)."""
    mbs, h = system.mbs, system.period / system.steps
    nominal, copies = system.copies[0], system.copies[1:]
    separations = [tuple(norm * x for x in basis.state(z)) for z in start.T]
    log_scale = np.zeros(len(copies))
    drift, step, pieces = 0.0, 0, 0
    offset = revolution * system.steps
    carried = None if revolution == 0 else _current(mbs)  # the nominal's state, if it is not reset
    while step < system.steps:
        n = min(piece_steps, system.steps - step)
        t0, t1 = (offset + step) * h, (offset + step + n) * h
        q, v = (
            system.reference(t0) if system.reset_nominal or carried is None else (carried[0].copy(), carried[1].copy())
        )
        for idx, (dq, dv) in zip(copies, separations, strict=True):
            q[idx] = q[nominal] + dq
            v[idx] = v[nominal] + dv
        set_state(mbs, q, v)
        if system.restart is not None:
            system.restart(t0)
        solve(mbs, system.solve(t0, t1))
        q, v = _current(mbs)
        piece_drift = system.drift() if system.drift is not None else 0.0
        moved = [(q[idx] - q[nominal], v[idx] - v[nominal]) for idx in copies]
        sizes = np.array([basis.distance(dq, dv) for dq, dv in moved])
        if not np.all(np.isfinite(sizes) & (sizes > 0.0)):
            raise FloatingPointError(f"non-finite separation at t = {t1:.6g} s")
        largest = max(float(np.max(np.abs(dq))) for dq, _ in moved)
        if (largest > limit or piece_drift > NOMINAL_DRIFT) and n > MIN_PIECE_STEPS:
            piece_steps = max(MIN_PIECE_STEPS, n // 2)
            continue
        log_scale += np.log(sizes / norm)
        separations = [(dq * norm / d, dv * norm / d) for (dq, dv), d in zip(moved, sizes, strict=True)]
        drift = max(drift, piece_drift)
        carried = (q[:], v[:])
        step += n
        pieces += 1
    image = np.column_stack(
        [basis.coordinates(dq, dv) / norm * math.exp(g) for (dq, dv), g in zip(separations, log_scale, strict=True)]
    )
    return image, piece_steps, drift, pieces


def _current(mbs):
    return np.array(mbs.systemData.GetODE2Coordinates()), np.array(mbs.systemData.GetODE2Coordinates_t())


def _ritz(starts: np.ndarray, images: np.ndarray):
    """Rayleigh-Ritz eigenvalues of the map that takes the columns of ``starts`` to those of
    ``images`` on the span of ``starts`` (an orthonormal basis U of it from the SVD, directions
    below BASIS_CUTOFF dropped), and each one's relative residual |M y - mu y| / |mu|."""
    u, s, vt = np.linalg.svd(starts, full_matrices=False)
    keep = s > BASIS_CUTOFF * s[0]
    u = u[:, keep]
    mapped = images @ vt[keep].T / s[keep]  # M U
    mu, vectors = np.linalg.eig(u.T @ mapped)
    ritz = u @ vectors
    residual = np.linalg.norm(mapped @ vectors - ritz * mu, axis=0) / np.maximum(np.abs(mu), 1e-300)
    return mu, residual


# ---------------------------------------------------------------------------- the four-bar
def exudyn_multipliers(
    mech: Mechanism, speed: float, settings: MultiplierSettings | None = None, **changes
) -> ExudynMultipliers:
    """The dominant Floquet multipliers of the Exudyn model (linear-stability mode) at crank
    speed ``speed`` (rad/s), with ``settings`` (default :class:`MultiplierSettings`) and any
    of its fields changed by keyword; with ``check_convergence`` the run is repeated with the
    step halved and the finer run is the estimate."""
    if not (math.isfinite(speed) and speed > 0.0):
        raise ValueError(f"speed = {speed!r}: must be positive (rad/s)")
    cfg = replace(settings or MultiplierSettings(), **changes)
    t0 = time.perf_counter()
    basis = _fourbar_basis(mech, cfg)
    base = _fourbar_run(mech, speed, cfg, basis, cfg.steps_per_revolution)
    runs = {"base": base}
    best = base
    if cfg.check_convergence and not base.failed:
        finer = _fourbar_run(mech, speed, cfg, basis, 2 * base.steps_per_revolution)
        runs["half_step"] = finer
        if not finer.failed:
            best = replace(finer, spread=abs(finer.growth_per_revolution - base.growth_per_revolution))
    status = (
        "ok"
        if all(not r.failed for r in runs.values())
        else "; ".join(f"{name}: {r.status}" for name, r in runs.items() if r.failed)
    )
    return replace(
        best,
        runs={name: _run_summary(r) for name, r in runs.items()},
        status=status,
        wall_time=time.perf_counter() - t0,
    )


def _run_summary(run: ExudynMultipliers) -> dict:
    return {
        "steps_per_revolution": run.steps_per_revolution,
        "revolutions": run.revolutions,
        "max_multiplier": run.max_multiplier,
        "leading_kind": run.leading_kind,
        "renormalisations": run.renormalisations,
        "status": run.status,
        "wall_time_s": run.wall_time,
    }


def _fourbar_basis(mech: Mechanism, cfg: MultiplierSettings) -> ModalBasis:
    """The constrained modes of one copy of the integrated model, straight at the start angle."""
    single = build_fourbar(simulation_mechanism(mech), cfg.phi2, cfg.elements_per_link, beam=cfg.beam)
    return ModalBasis.of(single.mbs, single.copy_coordinates(0))


def _fourbar_run(mech, speed, cfg: MultiplierSettings, basis: ModalBasis, steps: int | None) -> ExudynMultipliers:
    """One estimate with ``steps`` per revolution (None: the default)."""
    t0 = time.perf_counter()
    integrated = IntegratedModel.build(
        mech, speed, replace(cfg.run_settings(), steps_per_revolution=steps), 2 * cfg.modes + 1
    )
    model = integrated.model
    system = CopySystem(
        mbs=model.mbs,
        copies=[model.copy_coordinates(c) for c in range(model.copies)],
        period=integrated.period,
        steps=integrated.steps,
        solve=integrated.solve,
        reference=lambda t: exact_state(model, t),
        drift=lambda: integrated.recorder.measure(True).deflection_ratio,
        restart=lambda t: update_load_variables(model, t),
    )
    run = ExudynMultipliers(
        speed=speed, modes=cfg.modes, revolutions=cfg.revolutions, steps_per_revolution=integrated.steps
    )
    try:
        estimate = estimate_multipliers(
            system, basis, cfg.modes, cfg.revolutions, cfg.perturbation, cfg.renormalisations, cfg.max_revolutions
        )
    except Exception as exc:  # noqa: BLE001 - a solver failure is a result, not a crash
        run.status = f"solver failure: {message(exc)}"
    else:
        run.multipliers, run.residuals = estimate.multipliers, estimate.residuals
        run.renormalisations, run.peak_drift_ratio = estimate.pieces, estimate.peak_drift
        run.revolutions = estimate.revolutions
    run.wall_time = time.perf_counter() - t0
    return run
