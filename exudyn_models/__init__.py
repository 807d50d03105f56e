"""The four-bar in Exudyn with ANCF beam elements: the independent referee of ``fem_core``.
(docs/formulation.md section 18)

It shares no mechanics code with ``fem_core``: only the :class:`~fem_core.mechanism.Mechanism`
description and the rigid-body position analysis (the loop-closure angles).

* :func:`build_fourbar` turns a mechanism into a ready, headless Exudyn system;
* :func:`exudyn_frequencies`: constrained natural frequencies at any crank angle;
* :func:`growth_rate`: the growth rate of small disturbances at a constant crank speed from
  time integration (Benettin's method), in linear-stability mode or for the full model;
* :func:`exudyn_multipliers`: the model's leading Floquet multipliers at a constant crank speed
  (linear-stability mode; their moduli and the type of the instability);
* :func:`validity_point`: the full model's forced deflection, axial force and boundedness.
"""

from .builder import FourBarModel, Motion, build_fourbar
from .frequencies import exudyn_frequencies, mesh_convergence
from .growth import GrowthResult, GrowthRun, growth_rate, run_growth
from .multiplier_records import ExudynMultipliers
from .multipliers import MultiplierSettings, exudyn_multipliers
from .tasks import MultiplierTask, SpeedTask, run_task
from .validity import ValidityPoint, validity_point

__all__ = [
    "ExudynMultipliers",
    "FourBarModel",
    "GrowthResult",
    "GrowthRun",
    "Motion",
    "MultiplierSettings",
    "MultiplierTask",
    "SpeedTask",
    "ValidityPoint",
    "build_fourbar",
    "exudyn_frequencies",
    "exudyn_multipliers",
    "growth_rate",
    "mesh_convergence",
    "run_growth",
    "run_task",
    "validity_point",
]
