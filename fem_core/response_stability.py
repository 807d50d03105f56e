"""Two independent looks at the forced response's periodic solution (docs/formulation.md
section 23): the same solution by the monodromy of the augmented system
(:func:`monodromy_state`, against harmonic balance's :func:`harmonic_state`), and its stability
(:func:`response_stability`: the Floquet multipliers of the homogeneous part, the same
truncated series and damping)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .response import ForcedResponse, ResponseModel, ViscousDamping, series_coefficients
from .stability.floquet import Floquet
from .stability.floquet_inputs import checked_speeds
from .stability.magnus import GAUSS3, magnus_alphas, magnus_steps
from .stability.periodic import PeriodicSystem
from .stability.results import GENERAL_STABILITY_TOLERANCE, stability_tolerance
from .threads import single_threaded_blas


# ------------------------------------------------------------------------------ the monodromy route
def evaluate_series(samples: np.ndarray, h: int, phi: np.ndarray) -> np.ndarray:
    """The trigonometric interpolant of ``samples`` (N, ...) truncated after h harmonics, at phi."""
    coef = series_coefficients(samples, h)
    basis = np.exp(1j * np.outer(phi, np.arange(-h, h + 1)))
    return np.tensordot(basis, coef, axes=(1, 0)).real


@single_threaded_blas
def monodromy_state(model: ResponseModel, speed: float, n_steps: int = 2048, damping: ViscousDamping | None = None):
    """The periodic solution's modal state (f, f') at phi2 = 0 (2m,) by the monodromy of the
    augmented system (module docstring), ``n_steps`` sixth-order Magnus steps per revolution,
    with the same truncated series as :func:`forced_response`; and the Floquet multipliers of
    the homogeneous part (2m,)."""
    (speed,) = checked_speeds([speed])
    n, h = model.n_modes, model.harmonics
    step = 2.0 * np.pi / n_steps
    starts = np.arange(n_steps) * step
    phi = np.concatenate([starts + c * step for c in GAUSS3])
    lam, c, p = model.periodic.evaluate(phi)
    stiffness, velocity = lam / speed**2 + p, c
    if damping is not None:
        velocity = velocity + evaluate_series(damping.velocity, 2 * h, phi) / speed
        stiffness = stiffness + evaluate_series(damping.displacement, 2 * h, phi) / speed
    g = evaluate_series(model.forcing, h, phi)
    size = 2 * n + 1
    gen = np.zeros((phi.size, size, size))
    gen[:, :n, n : 2 * n] = np.eye(n)
    gen[:, n : 2 * n, :n] = -stiffness
    gen[:, n : 2 * n, n : 2 * n] = -velocity
    gen[:, n : 2 * n, 2 * n] = g
    g1, g2, g3 = gen[:n_steps], gen[n_steps : 2 * n_steps], gen[2 * n_steps :]
    steps = magnus_steps(*magnus_alphas(g1, g2, g3, step))
    total = np.eye(size)
    for e in steps:
        total = e @ total
    phi_t, y_p = total[: 2 * n, : 2 * n], total[: 2 * n, 2 * n]
    state = np.linalg.solve(np.eye(2 * n) - phi_t, y_p)
    return state, np.linalg.eigvals(phi_t)


def harmonic_state(response: ForcedResponse, index: int = 0) -> np.ndarray:
    """(f, f') at phi2 = 0 of the harmonic-balance solution at speed ``index``: (2m,)."""
    x = response.coefficients[index]
    j = np.arange(1, (x.shape[0] - 1) // 2 + 1)
    f0 = x[0] + np.sum(x[1::2], axis=0)
    df0 = np.sum(j[:, None] * x[2::2], axis=0)
    return np.concatenate([f0, df0])


# ------------------------------------------------------------------------------ stability of the solution
@dataclass
class ResponseStability:
    """Floquet verdict on the periodic solution at each speed: ``max_multiplier`` (S,) (NaN where
    not judged), ``verdicts`` ("stable", "unstable" or "not judged"), and ``reason`` for speeds
    not judged (below the lowest speed Floquet resolves for this system)."""

    speeds: np.ndarray
    max_multiplier: np.ndarray
    verdicts: tuple
    tolerance: float
    reason: str = ""

    @property
    def unstable(self) -> np.ndarray:
        return np.array([v == "unstable" for v in self.verdicts])


def response_stability(model: ResponseModel, speeds, damping: ViscousDamping | None = None) -> ResponseStability:
    """The Floquet multipliers of the homogeneous part of (R1) (the same truncated series and
    damping) at each speed, one integration per speed with the first-guess step count of
    :meth:`Floquet.steps` as in the Floquet scan (docs/formulation.md section 12: the symplectic
    step keeps stable multipliers on the unit circle, so away from a boundary the verdict does
    not depend on the step). Speeds outside [:meth:`Floquet.min_speed`, :meth:`Floquet.max_speed`]
    are not judged, as everywhere in the project."""
    from .stability.scan import fixed_step_multipliers

    speeds = checked_speeds(speeds)
    periodic = model.periodic
    beta = 0.0
    if damping is not None:
        periodic = PeriodicSystem(
            periodic.lam, periodic.c, periodic.p, periodic.n_harmonics, damping.velocity, damping.displacement
        )
        beta = 1.0  # the damping matrices carry their own scale
    floquet = Floquet()
    floor, top = floquet.min_speed(periodic), floquet.max_speed(periodic)
    judged = (speeds >= floor) & (speeds <= top)
    mult = np.full(speeds.size, np.nan)
    tolerance = stability_tolerance(periodic) if beta == 0.0 else GENERAL_STABILITY_TOLERANCE
    if np.any(judged):
        mu = fixed_step_multipliers(floquet, periodic, speeds[judged], 1.0, 1, damping=beta)
        mult[judged] = np.max(np.abs(mu), axis=-1)
    verdicts = tuple(
        "not judged" if not ok else ("unstable" if m > 1.0 + tolerance else "stable")
        for ok, m in zip(judged, mult, strict=True)
    )
    reason = ""
    if not np.all(judged):
        reason = (
            f"Floquet resolves this system with {model.n_modes} modes from {floor:.4g} to {top:.4g} rad/s; "
            "outside, the periodic solution's stability is not judged"
        )
    return ResponseStability(speeds, mult, verdicts, float(tolerance), reason)
