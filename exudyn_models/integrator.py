"""The time integration as run_growth sets it up: what is integrated (stiff links as rigid
bodies), with how many fixed steps, and Exudyn's solver settings.

The default is Exudyn's generalized-alpha method (index 3) with spectral radius 0.95:
second-order accurate, its numerical damping of a mode resolved by 64 steps per period is 5e-8
per period (far below any growth rate we resolve), while it removes the element-level modes
(axial modes of the ANCF cables at w h ~ 10^2) that the undamped trapezoidal rule
(``spectral_radius=1``: Newmark 1/4, 1/2, index-2 constraints) lets grow through the geometric
nonlinearity: with the clamped flexible crank of case 1 the trapezoidal rule's Newton iteration
diverges within a few revolutions from a 1e-7 m disturbance at any crank speed, whereas with a
rigid crank (case 4) both give the same growth (2.0908 and 2.0912 per revolution at 120 rad/s).
"""

from __future__ import annotations

import functools
import math

import exudyn
import numpy as np

from fem_core.errors import FourbarInputError
from fem_core.mechanism import LINK_NAMES, Mechanism

from .beams import DEFAULT_BEAM
from .frequencies import exudyn_frequencies
from .model import FourBarModel

#: Numerical damping of the time integration (generalized-alpha spectral radius; 1 = none).
SPECTRAL_RADIUS = 0.95

#: Absolute Newton tolerance (N, L2 norm of the residual), unless the model's round-off floor
#: (:meth:`~exudyn_models.builder.FourBarModel.residual_roundoff`) times ROUNDOFF_MARGIN is
#: larger: with 8 elements per link the floor of tests/data/steel.toml's 8 x 20 mm steel crank
#: (EA = 32 MN) is 1 to 2.3e-7, so a fixed 1e-7 let Newton hunt at the floor until it gave up
#: at the twelfth step of every ramp-up; case 1's floor is 3 to 8e-8, case 4's 4e-9 to 2e-8.
#: ROUNDOFF_MARGIN = 2 is 2.4 times the largest floor measured on the steel crank-rocker, 2.9
#: times on case 1 (which keeps 1e-7 up to 4 elements per link); case 4 keeps 1e-7 up to 16.
NEWTON_TOLERANCE = 1e-7
ROUNDOFF_MARGIN = 2.0

#: Steps per period of the highest of the first MODES_RESOLVED constrained modes.
STEPS_PER_PERIOD = 64
#: Steps per revolution beyond which a run is refused rather than started: at about 0.6 ms per
#: step (two copies, 8 elements per link) 20000 steps are 12 s per revolution, minutes per run
#: (the steel linkage of the quick start at 5 rad/s needs 17565); below the speed this sets, a
#: run would not finish in useful time (1e-5 rad/s: 1e10 steps per revolution).
MAX_STEPS_PER_REVOLUTION = 20000
MODES_RESOLVED = 3
MIN_STEPS = 128

#: A link at least this many times stiffer (E) than the softest flexible link is integrated as a
#: rigid body: with the paper's E = 68900 GPa links (1000x) as ANCF cables, Newton stalls at its
#: round-off floor as soon as the perturbed copy moves (measured on case 4), while their
#: compliance changes the low frequencies by 1e-5 to 1e-4 (fem_core: rigid vs 68900 GPa).
STIFF_RATIO = 100.0


def simulation_mechanism(mech: Mechanism) -> Mechanism:
    """The mechanism as integrated in time: links STIFF_RATIO times stiffer than the softest
    flexible one become rigid bodies."""
    flexible = [link for link in mech.links if not link.rigid]
    if not flexible:
        raise ValueError("mechanism has no flexible link: nothing to integrate")
    softest = min(link.youngs_modulus for link in flexible)
    out = mech
    for name in LINK_NAMES:
        link = getattr(mech, name)
        if not link.rigid and link.youngs_modulus >= STIFF_RATIO * softest:
            out = out.replace_link(name, rigid=True)
    return out


@functools.lru_cache(maxsize=64)
def modal_scales(
    mech: Mechanism, elements_per_link: int = 8, phi2: float = 0.0, beam: str = DEFAULT_BEAM
) -> np.ndarray:
    """The lowest MODES_RESOLVED constrained natural frequencies (rad/s) of the model that is
    integrated, at crank angle phi2 (cached: one eigenanalysis per mechanism and mesh)."""
    hz = exudyn_frequencies(simulation_mechanism(mech), [phi2], MODES_RESOLVED, elements_per_link, beam)[0]
    return 2.0 * math.pi * hz


def default_steps(
    mech: Mechanism, speed: float, elements_per_link: int = 8, phi2: float = 0.0, beam: str = DEFAULT_BEAM
) -> int:
    """Steps per revolution: STEPS_PER_PERIOD per period of the highest of the first
    MODES_RESOLVED constrained modes (the integrator's relative frequency error (w h)^2 / 12 is
    then 8e-4 for that mode and less for the lower ones), at least MIN_STEPS."""
    omega = float(modal_scales(mech, elements_per_link, phi2, beam)[-1])
    return int(max(MIN_STEPS, math.ceil(STEPS_PER_PERIOD * omega / speed)))


def check_speeds(
    mech: Mechanism, speeds, elements_per_link: int = 8, phi2: float = 0.0, beam: str = DEFAULT_BEAM
) -> None:
    """Refuse speeds whose default step count exceeds MAX_STEPS_PER_REVOLUTION (the step count
    grows as 1 / speed), with the lowest speed that fits, before any run starts."""
    lowest = float(min(speeds))
    steps = default_steps(mech, lowest, elements_per_link, phi2, beam)
    if steps > MAX_STEPS_PER_REVOLUTION:
        omega = float(modal_scales(mech, elements_per_link, phi2, beam)[-1])
        floor = STEPS_PER_PERIOD * omega / MAX_STEPS_PER_REVOLUTION
        raise FourbarInputError(
            f"speed = {lowest:.6g} rad/s: an Exudyn run would need {steps:.3g} steps per revolution "
            f"({STEPS_PER_PERIOD} per period of mode {MODES_RESOLVED}, {omega / (2 * math.pi):.4g} Hz), above the "
            f"{MAX_STEPS_PER_REVOLUTION} it allows; the lowest speed within it is {floor:.4g} rad/s"
        )


def newton_tolerance(model: FourBarModel) -> float:
    """Absolute Newton tolerance for a model: NEWTON_TOLERANCE, or ROUNDOFF_MARGIN times the
    round-off floor of its residual where that is larger (stiff links, fine meshes)."""
    return max(NEWTON_TOLERANCE, ROUNDOFF_MARGIN * model.residual_roundoff())


def simulation_settings(
    h: float,
    start: float,
    end: float,
    spectral_radius: float = SPECTRAL_RADIUS,
    sample_period: float | None = None,
    absolute_tolerance: float = NEWTON_TOLERANCE,
) -> exudyn.SimulationSettings:
    """Fixed-step implicit integration from ``start`` to ``end`` with step ``h``;
    ``absolute_tolerance`` (N) for Newton, see :func:`newton_tolerance`."""
    ss = exudyn.SimulationSettings()
    ti = ss.timeIntegration
    ti.startTime, ti.endTime = start, end
    ti.numberOfSteps = max(1, int(round((end - start) / h)))
    ti.adaptiveStep = False
    ti.verboseMode = 0
    ga = ti.generalizedAlpha
    if spectral_radius >= 1.0:  # the trapezoidal rule
        ga.useNewmark = True
        ga.newmarkBeta, ga.newmarkGamma = 0.25, 0.5
        ga.useIndex2Constraints = True
    else:
        ga.useNewmark = False
        ga.spectralRadius = spectral_radius
        ga.useIndex2Constraints = False
    ga.computeInitialAccelerations = True
    newton = ti.newton
    # one Jacobian per step, reused by the iterations of that step: the steps are short against
    # the motion, so it stays accurate and saves a factorisation per iteration (0.43 against
    # 0.59 ms per step on case 1 with two copies)
    newton.useModifiedNewton = True
    newton.modifiedNewtonJacUpdatePerStep = True
    # The relative tolerance is out of reach (the residual's round-off floor is 1e-4 to 1e-3 of
    # a step's initial residual): Newton stops on the absolute one, which must lie above that
    # floor (newton_tolerance).
    newton.absoluteTolerance = absolute_tolerance
    newton.relativeTolerance = 1e-7
    newton.maxIterations = 25  # a step after a restart can sit near the round-off floor for a while
    ss.solution.file.write = False
    ss.solution.sensors.writePeriod = sample_period or (end - start)
    ss.linearSolver.solverType = exudyn.LinearSolverType.EigenSparse
    ss.linearSolver.reuseAnalyzedPattern = True
    return ss
