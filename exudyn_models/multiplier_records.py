"""What an Exudyn multiplier run gives (:class:`ExudynMultipliers`) and how it reads: the
leading multiplier's type, the numerical damping, the growth the run resolves, its verdict
(docs/formulation.md section 24). The type is classified here, not by fem_core, so that the
referee shares no code with what it referees."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

#: The smallest growth per revolution a verdict resolves (added to what the step halving moves
#: ln max|mu| by): at the stable cross-check speeds of the default report the multipliers of the
#: undamped model come out within 2e-5 of the unit circle (1 - max|mu| from -7.8e-6 to +1.6e-5
#: where the step halving agrees), and the Benettin loop's own threshold (STABLE_GROWTH) is ten
#: times this.
RESOLUTION_FLOOR = 1e-3


def multiplier_kind(mu: complex, tolerance: float = 1e-6) -> str:
    """'2pi' (real positive), '4pi' (real negative) or 'combination' (a complex pair): the type
    of instability a leading multiplier outside the unit circle stands for (real within
    ``tolerance`` of its modulus, at least 1)."""
    if abs(mu.imag) <= tolerance * max(abs(mu), 1.0):
        return "2pi" if mu.real > 0 else "4pi"
    return "combination"


@dataclass
class ExudynMultipliers:
    """The Floquet multipliers of the Exudyn model at one crank speed (rad/s).

    ``multipliers``: complex, largest modulus first (at most 2 ``modes``, those whose Ritz
    residual is within RESIDUAL_LIMIT), per revolution; ``residuals``: each one's relative Ritz
    residual; ``revolutions``: the Krylov revolutions integrated; ``spread``: how much halving
    the step moved ln max|mu| (per revolution; NaN without the study); ``runs``: each run of
    the study by name. A failed run (``status`` not "ok") has no verdict."""

    speed: float
    modes: int
    revolutions: int
    steps_per_revolution: int
    multipliers: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))
    residuals: np.ndarray = field(default_factory=lambda: np.zeros(0))
    spread: float = float("nan")
    renormalisations: int = 0
    peak_drift_ratio: float = 0.0
    runs: dict = field(default_factory=dict)
    status: str = "ok"
    wall_time: float = 0.0

    @property
    def failed(self) -> bool:
        return self.status != "ok"

    @property
    def max_multiplier(self) -> float:
        return float(np.abs(self.multipliers[0])) if self.multipliers.size else float("nan")

    @property
    def growth_per_revolution(self) -> float:
        """ln max|mu|, the quantity the Benettin loop measures."""
        return math.log(self.max_multiplier) if self.multipliers.size else float("nan")

    @property
    def leading_kind(self) -> str | None:
        """'2pi', '4pi' or 'combination' (:func:`multiplier_kind`) of the largest multiplier;
        None for a failed run."""
        return multiplier_kind(complex(self.multipliers[0])) if self.multipliers.size else None

    @property
    def numerical_damping(self) -> float:
        """1 - max|mu|: at a stable speed, where every multiplier of the undamped linear system
        lies on the unit circle, how far inside it the integration (generalized-alpha's
        numerical damping, and what the estimate leaves out) puts the largest one; negative:
        outside. At an unstable speed it is no damping, just 1 - max|mu|."""
        return 1.0 - self.max_multiplier

    @property
    def resolution(self) -> float:
        """The growth per revolution this estimate resolves, measured at this speed: what
        halving the step moved ln max|mu| by, plus RESOLUTION_FLOOR (NaN without the study). A
        multiplier that only the finer step brings out of the unit circle (a high mode that
        generalized-alpha damps at the coarser one) moves it by its own growth, so its verdict
        stays within the resolution."""
        return self.spread + RESOLUTION_FLOOR if math.isfinite(self.spread) else float("nan")

    @property
    def verdict(self) -> str:
        """'unstable' where ln max|mu| exceeds the resolution (without the study: the floor),
        'stable' otherwise; no verdict: 'failed' for a failed run, 'no estimate' where no Ritz
        value converged."""
        if self.failed:
            return "failed"
        if not self.multipliers.size:
            return "no estimate"
        limit = self.resolution if math.isfinite(self.resolution) else RESOLUTION_FLOOR
        return "unstable" if self.growth_per_revolution > limit else "stable"

    def as_dict(self) -> dict:
        out = asdict(self)
        out["multipliers"] = pairs(self.multipliers)
        out["residuals"] = [float(r) for r in self.residuals]
        out.update(
            max_multiplier=self.max_multiplier,
            growth_per_revolution=self.growth_per_revolution,
            leading_kind=self.leading_kind,
            numerical_damping=self.numerical_damping,
            resolution=self.resolution,
            verdict=self.verdict,
        )
        return out


def pairs(multipliers) -> list[list[float]]:
    """Complex multipliers as [re, im] pairs (JSON has no complex numbers)."""
    return [[float(m.real), float(m.imag)] for m in np.asarray(multipliers, dtype=complex)]
