"""Do the forced response's peaks hold with more modes? (docs/formulation.md section 23.1)

The stability verdicts of ``fourbar response`` come from the model sequence of section 12.2
(pointwise: the verdict and the growth at every speed asked for). The peaks (deflection and
bending stress of every flexible link) are a second question: with the quasi-static correction of
the modes above the retained ones they converge fast, but near a forced resonance of a higher mode
they need that mode. So the models of the sequence (and more of them, 2 modes apart, where the
peaks have not settled) also give their peaks, and the answer uses the smallest model whose peaks
agree with the next two models' (each step within :data:`PEAK_TOLERANCE`, relative, for every
link's peak deflection and stress at every speed).

Weak spots: a forced resonance of a mode above the largest model tried is not seen; near a 2 pi
critical speed the undamped peaks are large and slow to converge (the result then says it did
not converge).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ModeTrackingError, ResourceLimitError
from .response import ViscousDamping, forced_response, response_model
from .stability.modal_convergence import ConvergenceSettings

#: Relative change of a peak (deflection or stress of any link, at any speed) below which two
#: models' peaks agree. Not 1 %: case 1's peaks at 60-150 rad/s change by 0.5-1.3 % per step of 2
#: modes from 12 to 20 modes without settling further (measured), so 1 % would never converge there.
PEAK_TOLERANCE = 0.02


@dataclass(frozen=True)
class PeakConvergence:
    """The peaks of a sequence of models: each step's largest relative change."""

    modes: tuple  # the models compared, ascending
    change: tuple  # per step modes[k] -> modes[k + 1]: the largest relative change of any peak
    chosen: int  # the smallest model whose peaks agree with the next two (else the finest)
    converged: bool
    tolerance: float = PEAK_TOLERANCE
    notes: tuple = ()

    def describe(self) -> str:
        if len(self.modes) < 2:
            return "response peaks: one model only, not compared"
        steps = ", ".join(
            f"{a} -> {b} {100 * c:.2g} %" for a, b, c in zip(self.modes, self.modes[1:], self.change, strict=False)
        )
        head = f"response peaks (largest change of any link's peak deflection or stress): {steps}"
        if self.converged:
            tail = f"; converged: {self.chosen} modes agree with the next two within {100 * self.tolerance:g} %"
        else:
            tail = f"; NOT converged within {self.modes[-1]} modes (used: {self.chosen})"
        return head + tail + "".join(f"; {n}" for n in self.notes)

    def as_dict(self) -> dict:
        return {
            "modes": list(self.modes),
            "largest_change": list(self.change),
            "chosen": self.chosen,
            "converged": self.converged,
            "tolerance": self.tolerance,
            "notes": list(self.notes),
        }


def _peaks(system, modal, harmonics: int, speeds, beta: float) -> np.ndarray:
    """(quantities, S): each flexible link's peak deflection and stress at ``speeds``."""
    model = response_model(system, modal=modal, harmonics=harmonics)
    damping = ViscousDamping.stiffness_proportional(model.modal, beta) if beta else None
    links = forced_response(model, speeds, damping).links.values()
    return np.array([q for pk in links for q in (pk.deflection, pk.stress)])


def _relative_change(peaks: np.ndarray, reference: np.ndarray) -> float:
    """The largest |peaks - reference| / reference where both are finite (a 2 pi critical speed
    hit exactly is infinite in both and agrees)."""
    if np.any(np.isfinite(peaks) != np.isfinite(reference)):
        return float("inf")
    both = np.isfinite(peaks) & np.isfinite(reference) & (reference > 0.0)
    if not np.any(both):
        return 0.0
    return float(np.max(np.abs(peaks[both] - reference[both]) / reference[both]))


def converge_peaks(family, built: dict, first: int, speeds, harmonics: int, beta=0.0, settings=None):
    """:class:`PeakConvergence` from ``first`` modes at ``speeds`` (rad/s) with the stiffness-
    proportional damping ``beta`` (s): the models in ``built`` ({modes: (ModalModel, ...)}, reused)
    and more from ``family`` (a :class:`~fem_core.stability.modal_convergence.ModelFamily`), 2
    modes apart up to ``settings.max_modes``, until one agrees with the next two. Every model built
    is added to ``built``."""
    settings = settings or ConvergenceSettings()
    top = min(settings.max_modes, family.system.n)
    modes, peaks, change, notes = [], [], [], []
    m = first
    while m <= top:
        if m not in built:
            try:
                built[m] = family.build(m)
            except (ModeTrackingError, ResourceLimitError) as exc:
                notes.append(f"{m} modes cannot be used ({exc})")
                break
        modes.append(m)
        peaks.append(_peaks(family.system, built[m][0], harmonics, speeds, beta))
        if len(peaks) > 1:
            change.append(_relative_change(peaks[-2], peaks[-1]))
        if len(change) >= 2 and max(change[-2:]) <= PEAK_TOLERANCE:
            return PeakConvergence(tuple(modes), tuple(change), modes[-3], True, PEAK_TOLERANCE, tuple(notes))
        m += settings.step
    return PeakConvergence(tuple(modes), tuple(change), modes[-1], False, PEAK_TOLERANCE, tuple(notes))


# ------------------------------------------------------------------ verdicts below the floor
@dataclass(frozen=True)
class JudgedStability:
    """The periodic solution's stability at every speed, with the modes each verdict came from
    (0: not judged by any model tried)."""

    stability: object  # fem_core.response.ResponseStability
    modes: tuple[int, ...]


def judge_with_fewer_modes_below(model, speeds, beta: float, build) -> JudgedStability:
    """:func:`~fem_core.response_stability.response_stability` of ``model``, and where that model cannot
    judge a speed (below the lowest speed its Floquet integration resolves: more modes raise it,
    58 rad/s with 10 modes on a steel crank-rocker whose useful range lies below), the verdict of
    the largest model with 2, 4, ... fewer modes (``build(m)``, at least 2) that resolves it.

    Weak spot: fewer modes can miss a band of a higher mode, so such a verdict is weaker than
    the chosen model's; the reason says which speeds and how many modes."""
    from .response_stability import ResponseStability, response_stability

    def judged(m):
        damping = ViscousDamping.stiffness_proportional(m.modal, beta) if beta else None
        return response_stability(m, speeds, damping)

    first = judged(model)
    verdicts, mult = list(first.verdicts), first.max_multiplier.copy()
    modes = [model.n_modes if v != "not judged" else 0 for v in verdicts]
    used = []
    for m in range(model.n_modes - 2, 1, -2):
        if all(v != "not judged" for v in verdicts):
            break
        fewer = judged(build(m))
        for i, v in enumerate(fewer.verdicts):
            if verdicts[i] == "not judged" and v != "not judged":
                verdicts[i], mult[i], modes[i] = v, fewer.max_multiplier[i], m
                used.append(m)
    if not used:
        return JudgedStability(first, tuple(modes))
    filled = [float(w) for w, k in zip(speeds, modes, strict=True) if 0 < k < model.n_modes]
    reason = (
        f"{first.reason}; at {len(filled)} speed(s) from {min(filled):.4g} to {max(filled):.4g} rad/s the verdict "
        f"comes from {min(used)}-{max(used)} modes instead (the largest model that resolves them; fewer modes can "
        "miss a band of a higher mode)"
    )
    merged = ResponseStability(first.speeds, mult, tuple(verdicts), first.tolerance, reason)
    return JudgedStability(merged, tuple(modes))
