"""Where the linear stability prediction means something: the full Exudyn model at a crank speed.

The full model (no cancellation loads) is ramped up from rest and left to settle; then the
nominal copy's forced motion is recorded over a number of revolutions while a perturbed copy
measures the growth of small disturbances about that motion (Benettin, as in
:mod:`exudyn_models.growth`). Per speed:

* the peak bending deflection of any link over its length (the distance of its nodes from the
  chord through its ends),
* the peak axial compression of any link over its Euler load (with its end conditions),
* whether the motion stays bounded: the per-revolution peak deflection does not grow (last
  third of the revolutions at most ``BOUNDED_GROWTH`` times the first third). A run that ends in
  a solver failure has no such verdict: it is ``failed`` (``bounded`` and ``small`` are None,
  ``status`` says what failed, where and why), never "unbounded";
* the growth per revolution of small disturbances about the forced motion.

The linear theory assumes small deflections about the rigid-body motion; where the forced
deflection reaches a percent of a link's length or the motion is unbounded, its prediction is
outside its range (the paper's mechanisms deflect by centimetres near the wide resonances).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from fem_core.mechanism import Mechanism

from .growth import RunSettings, run_growth

#: A motion whose per-revolution peak deflection grows by more than this factor over the run is
#: not bounded.
BOUNDED_GROWTH = 2.0

#: Peak deflection over link length up to which the linear (small-deflection) theory applies.
SMALL_DEFLECTION = 0.01


@dataclass
class ValidityPoint:
    """The full model at one crank speed. ``status`` is "ok" or the reason of a failure
    ("solver failure during ramp-up: Newton did not converge ... at t = ..."); a failed run
    (:attr:`failed`) has ``bounded = small = None``: no physical verdict, and its peaks and
    growth are only what was seen before the failure."""

    speed: float
    peak_deflection: float  # m
    peak_deflection_ratio: float  # over the link's length
    peak_compression_ratio: float  # axial compression over the Euler load
    bounded: bool | None  # None: the run failed
    small: bool | None  # bounded and peak deflection ratio <= SMALL_DEFLECTION; None: failed
    growth_per_revolution: float
    growth_uncertainty: float
    revolutions: int
    steps_per_revolution: int
    status: str
    wall_time: float
    # m, each flexible link's own peak deflection from its chord over the measured revolutions
    peak_deflection_by_link: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.failed and (self.bounded is not None or self.small is not None):
            raise ValueError(f"a failed run ({self.status!r}) has no bounded / small verdict")
        if not self.failed and (self.bounded is None or self.small is None):
            raise ValueError("a run that did not fail needs its bounded and small verdicts")

    @property
    def failed(self) -> bool:
        """True when the run did not finish (solver failure, non-finite state): see ``status``."""
        return self.status != "ok"

    @property
    def verdict(self) -> str:
        """ "failed", "unbounded", "large" (bounded, deflection above SMALL_DEFLECTION) or "small"."""
        if self.failed:
            return "failed"
        if not self.bounded:
            return "unbounded"
        return "small" if self.small else "large"

    def as_dict(self) -> dict:
        out = asdict(self)
        out.update(failed=self.failed, verdict=self.verdict)
        return out


def validity_point(mech: Mechanism, speed: float, settings: RunSettings | None = None, **changes) -> ValidityPoint:
    """The full model at crank speed ``speed`` (rad/s); never raises on a solver failure.

    ``settings`` default to :class:`~exudyn_models.growth.RunSettings` with the full model, 8
    measured revolutions (exactly: no extension) and a 2-revolution transient.
    """
    base = settings or RunSettings.full_model()
    revolutions = changes.pop("revolutions", base.revolutions)
    transient = min(changes.pop("transient", base.transient), max(revolutions - 3, 0))
    cfg = replace(
        base,
        linear_stability=False,
        revolutions=revolutions,
        max_revolutions=revolutions,
        transient=transient,
        **changes,
    )
    run = run_growth(mech, speed, cfg)
    peaks = np.asarray(run.deflection_per_revolution, dtype=float)
    third = max(1, peaks.size // 3)
    growing = peaks.size >= 3 and float(peaks[-third:].max()) > BOUNDED_GROWTH * float(peaks[:third].max())
    status = run.status
    if not run.failed and peaks.size != revolutions:  # cannot happen: a run stops early only on a failure
        status = f"run ended after {peaks.size} of {revolutions} revolutions"
    failed = status != "ok"
    bounded = None if failed else not growing
    return ValidityPoint(
        speed=speed,
        peak_deflection=run.peak_deflection,
        peak_deflection_ratio=run.peak_deflection_ratio,
        peak_compression_ratio=run.peak_compression_ratio,
        bounded=bounded,
        small=None if failed else bool(bounded and run.peak_deflection_ratio <= SMALL_DEFLECTION),
        growth_per_revolution=run.growth_per_revolution,
        growth_uncertainty=run.growth_uncertainty,
        revolutions=run.revolutions,
        steps_per_revolution=run.steps_per_revolution,
        status=status,
        wall_time=run.wall_time,
        peak_deflection_by_link=dict(run.peak_deflection_by_link),
    )
