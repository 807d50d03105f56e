"""What Floquet's integration takes in, checked (docs/formulation.md section 9): the speeds,
the damping terms of the generator, and the system's scales the step count is estimated from.
Kept apart from :mod:`.floquet` so that the methods beside it (:mod:`.moduli`, :mod:`.nodal`,
the forced response) check their inputs the same way."""

from __future__ import annotations

import numpy as np

from ..errors import FourbarInputError
from .periodic import PeriodicSystem


def check_damping(system: PeriodicSystem, damping) -> float:
    damping = float(damping)
    if not np.isfinite(damping) or damping < 0.0:
        raise FourbarInputError(f"damping = {damping!r}: must be zero or positive (s)")
    if damping and not system.has_damping:
        raise FourbarInputError("damping: the periodic system has no damping matrices (damping_c, damping_p)")
    return damping


def check_damping_ratio(system: PeriodicSystem, damping_ratio, shape) -> np.ndarray:
    """zeta per speed (0 <= zeta < 1, finite), broadcast to ``shape``."""
    try:
        ratio = np.broadcast_to(np.asarray(damping_ratio, dtype=float), shape)
    except (TypeError, ValueError):
        raise FourbarInputError(f"damping_ratio = {damping_ratio!r}: one number or one per speed") from None
    flat = np.atleast_1d(ratio)
    bad = np.nonzero(~np.isfinite(flat) | (flat < 0.0) | (flat >= 1.0))[0]
    if bad.size:
        raise FourbarInputError(f"damping_ratio = {float(flat[bad[0]])!r}: must be at least 0 and below 1")
    if np.any(ratio > 0.0):
        system.modal_damping  # noqa: B018 (refuses a lam that is not positive definite)
    return ratio


def damping_terms(system: PeriodicSystem, speeds, damping, damping_ratio) -> list:
    """The 1/w terms of the generator that are present: [(name, coefficient per speed)], name
    "beta" (stiffness-proportional, beta in s) or "ratio" (modal, zeta)."""
    damping = check_damping(system, damping)
    ratio = check_damping_ratio(system, damping_ratio, np.shape(speeds))
    terms = [("beta", np.full(np.shape(speeds), damping))] if damping else []
    if np.any(ratio > 0.0):
        terms.append(("ratio", np.array(ratio, dtype=float)))
    return terms


def checked_speeds(speeds) -> np.ndarray:
    try:
        speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
    except (TypeError, ValueError):
        raise FourbarInputError(f"speed = {speeds!r}: must be numbers (rad/s)") from None
    bad = np.nonzero(~np.isfinite(speeds) | (speeds <= 0.0))[0]
    if bad.size:
        raise FourbarInputError(f"speed = {float(speeds[bad[0]])!r} rad/s: must be a finite positive number")
    return speeds


def system_scales(system: PeriodicSystem):
    """Largest eigenvalue of sym(lam) at each sample (N,), and max ||c||_2, max ||p||_2 (cached)."""
    cache = system.solver_cache
    if "floquet scales" not in cache:
        lam_top = np.linalg.eigvalsh(0.5 * (system.lam + np.swapaxes(system.lam, 1, 2)))[:, -1]
        c_max = float(np.max(np.linalg.norm(system.c, ord=2, axis=(1, 2))))
        p_max = float(np.max(np.linalg.norm(system.p, ord=2, axis=(1, 2))))
        cache["floquet scales"] = (lam_top, c_max, p_max)
    return cache["floquet scales"]


def select_terms(terms, sel) -> list:
    """The damping terms of the speeds ``sel``."""
    return [(name, coef[sel]) for name, coef in terms]
