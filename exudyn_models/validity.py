"""Where the linear stability prediction means something: the full Exudyn model at a crank speed.

The full model (no cancellation loads) is ramped up from rest and left to settle; then the
nominal copy's forced motion is recorded over a number of revolutions while a perturbed copy
measures the growth of small disturbances about that motion (Benettin, as in
:mod:`exudyn_models.growth`). Per speed:

* the peak bending deflection of any link over its length (the distance of its nodes from the
  chord through its ends),
* the peak axial compression of any link over its Euler load (with its end conditions),
* whether the motion stays bounded: the run finishes without a solver failure and the
  per-revolution peak deflection does not grow (last third of the revolutions at most
  ``BOUNDED_GROWTH`` times the first third),
* the growth per revolution of small disturbances about the forced motion.

The linear theory assumes small deflections about the rigid-body motion; where the forced
deflection reaches a percent of a link's length or the motion is unbounded, its prediction is
outside its range (the paper's mechanisms deflect by centimetres near the wide resonances).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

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
    speed: float
    peak_deflection: float  # m
    peak_deflection_ratio: float  # over the link's length
    peak_compression_ratio: float  # axial compression over the Euler load
    bounded: bool
    small: bool  # bounded and peak deflection ratio <= SMALL_DEFLECTION
    growth_per_revolution: float
    growth_uncertainty: float
    revolutions: int
    steps_per_revolution: int
    status: str
    wall_time: float

    def as_dict(self) -> dict:
        return asdict(self)


def validity_point(mech: Mechanism, speed: float, settings: RunSettings | None = None, **changes) -> ValidityPoint:
    """The full model at crank speed ``speed`` (rad/s); never raises on a solver failure.

    ``settings`` default to :class:`~exudyn_models.growth.RunSettings` with the full model, 8
    measured revolutions (exactly: no extension) and a 2-revolution transient.
    """
    base = settings or RunSettings(revolutions=8, max_revolutions=8, transient=2)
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
    bounded = (not run.failed) and peaks.size == revolutions and not growing
    return ValidityPoint(
        speed=speed,
        peak_deflection=run.peak_deflection,
        peak_deflection_ratio=run.peak_deflection_ratio,
        peak_compression_ratio=run.peak_compression_ratio,
        bounded=bool(bounded),
        small=bool(bounded and run.peak_deflection_ratio <= SMALL_DEFLECTION),
        growth_per_revolution=run.growth_per_revolution,
        growth_uncertainty=run.growth_uncertainty,
        revolutions=run.revolutions,
        steps_per_revolution=run.steps_per_revolution,
        status=run.status,
        wall_time=run.wall_time,
    )
