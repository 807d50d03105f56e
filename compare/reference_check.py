"""Is the cross-check reference converged in modes? Its growth at the cross-check speeds against
models of one and two more modes, or one and two fewer where those cannot be tracked
(:func:`reference_mode_check`, the report's section 5)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fem_core.errors import FourbarInputError
from fem_core.mechanism import Mechanism
from fem_core.stability import Floquet
from fem_core.stability.moduli import growth_stability

from .crosscheck import REFERENCE_MODES, reference_growth, reference_system, reference_verdict

#: Models the reference is checked against at the cross-check speeds: one and two more modes,
#: and where neither can be built, one and two fewer (is the sequence still moving at 10?).
CHECK_MODES = (REFERENCE_MODES + 1, REFERENCE_MODES + 2)
FALLBACK_MODES = (REFERENCE_MODES - 1, REFERENCE_MODES - 2)
#: Their growth agrees with the reference's within this (relative or absolute per revolution, the
#: modal-convergence tolerance of docs/formulation.md section 12.2), with the same verdict.
CHECK_GROWTH_RTOL, CHECK_GROWTH_ATOL = 0.05, 0.01


@dataclass(frozen=True)
class ReferenceModeCheck:
    """The reference's growth at the cross-check speeds against that of models with more modes:
    ``growth`` by modes (None: the model cannot be built, ``reasons`` says why)."""

    speeds: tuple
    growth: dict  # modes -> tuple of growth per revolution, or None
    reasons: dict  # modes -> why the model is missing

    def compared(self) -> list[int]:
        return [m for m in sorted(self.growth) if m != REFERENCE_MODES and self.growth[m] is not None]

    def worst_change(self) -> float:
        """The largest |growth(more modes) - growth(reference)| per revolution (NaN: nothing compared)."""
        ref = np.asarray(self.growth[REFERENCE_MODES], dtype=float)
        changes = [np.max(np.abs(np.asarray(self.growth[m]) - ref)) for m in self.compared()]
        return float(max(changes)) if changes and ref.size else float("nan")

    def agrees(self) -> bool:
        """Every compared model has the reference's verdicts and its growth within tolerance."""
        ref = np.asarray(self.growth[REFERENCE_MODES], dtype=float)
        for m in self.compared():
            other = np.asarray(self.growth[m], dtype=float)
            allowed = np.maximum(CHECK_GROWTH_ATOL, CHECK_GROWTH_RTOL * np.maximum(np.abs(ref), np.abs(other)))
            same = [reference_verdict(a) == reference_verdict(b) for a, b in zip(ref, other, strict=True)]
            if not all(same) or np.any(np.abs(other - ref) > allowed):
                return False
        return True

    def describe(self) -> str:
        done = ", ".join(str(m) for m in self.compared()) or "no other model"
        head = f"{REFERENCE_MODES} modes against {done} at {len(self.speeds)} speeds"
        if self.compared():
            verdict = "agree" if self.agrees() else "DIFFER"
            head += f": {verdict}, growth changes by up to {self.worst_change():.2g}/rev"
        return head + "".join(f"; {m} modes cannot be used ({why})" for m, why in sorted(self.reasons.items()))

    def as_dict(self) -> dict:
        return {
            "speeds_rad_s": list(self.speeds),
            "growth_per_revolution": {str(m): None if g is None else list(g) for m, g in self.growth.items()},
            "reasons": {str(m): why for m, why in self.reasons.items()},
        }

    @classmethod
    def from_dict(cls, data: dict) -> ReferenceModeCheck:
        growth = {int(m): None if g is None else tuple(g) for m, g in data["growth_per_revolution"].items()}
        return cls(tuple(data["speeds_rad_s"]), growth, {int(m): why for m, why in data["reasons"].items()})


def reference_mode_check(mech: Mechanism, speeds) -> ReferenceModeCheck:
    """Does the reference's truncation hold at ``speeds``? Its growth there against models of
    :data:`CHECK_MODES` modes (same N1, moduli-converged Floquet). A model whose modes cannot be
    tracked 2 pi-periodically, or that does not resolve a speed, is left out with its reason
    (a veering pair flips sign at 11 or 12 modes on cases 3 and 4): the check then covers only
    the models that can be built."""
    speeds = tuple(float(w) for w in speeds)
    growth = {REFERENCE_MODES: tuple(reference_growth(mech, speeds).growth_per_revolution.tolist())}
    reasons = {}
    for modes in CHECK_MODES:
        growth[modes], reasons[modes] = _model_growth(mech, modes, speeds)
    if all(growth[m] is None for m in CHECK_MODES):
        for modes in FALLBACK_MODES:
            growth[modes], reasons[modes] = _model_growth(mech, modes, speeds)
    return ReferenceModeCheck(speeds, growth, {m: why for m, why in reasons.items() if why})


def _model_growth(mech, modes, speeds):
    """(growth per revolution at ``speeds``, None) of the reference with ``modes`` modes, or
    (None, why)."""
    try:
        result = growth_stability(Floquet(), reference_system(mech, modes), np.asarray(speeds))
        return tuple(result.growth_per_revolution.tolist()), None
    except FourbarInputError as exc:  # ModeTrackingError, a speed below the model's floor
        return None, str(exc).split(";")[0].removeprefix(f"modes = {modes}: ")
