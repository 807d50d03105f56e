"""Growth rates of small disturbances at constant crank speed, from Exudyn time integration.

Benettin's method: a nominal and a perturbed copy of the mechanism share one Exudyn system and
every time step. After each crank revolution their separation is measured in an energy-like
norm and the perturbed copy is pulled back to the initial distance, so the estimate stays in the
linear range however unstable the motion. The growth per revolution is the least-squares slope
of the cumulative log growth after a transient; the growth rate per second is that times
w2 / (2 pi). It estimates ln max|mu| of the Floquet multipliers mu of the linearised motion.

Two models (see :func:`~exudyn_models.builder.build_fourbar`):

* linear-stability mode (``linear_stability=True``): the loads that cancel the rigid-body
  lateral forcing are applied and the run starts on the exact rigid-body motion at speed w2 (so
  no ramp is needed), the nominal copy stays straight and the disturbances follow the
  homogeneous parametric problem that the linear theory solves, with Exudyn's geometric
  nonlinearity kept. The nominal copy is put back on the exact solution every revolution;
* full model (``linear_stability=False``): no cancellation; the crank is ramped up from rest
  (C2-smooth, ``ramp_revolutions``), the motion settles, then the same measurement runs while
  the forced deflection and the axial force of the nominal copy are recorded.

Integration: fixed steps (both copies share them). The default is Exudyn's generalized-alpha
method (index 3) with spectral radius 0.95: second-order accurate, its numerical damping of a
mode resolved by 64 steps per period is 5e-8 per period (far below any growth rate we resolve),
while it removes the element-level modes (axial modes of the ANCF cables at w h ~ 10^2) that the
undamped trapezoidal rule (``spectral_radius=1``: Newmark 1/4, 1/2, index-2 constraints) lets
grow through the geometric nonlinearity: with the clamped flexible crank of case 1 the
trapezoidal rule's Newton iteration diverges within a few revolutions from a 1e-7 m disturbance
at any crank speed, whereas with a rigid crank (case 4) both give the same growth (2.0908 and
2.0912 per revolution at 120 rad/s).

A solver failure (typically Newton diverging as the deflection runs away) is caught and reported
with the growth seen before it; it never propagates.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import asdict, dataclass, field, replace

import exudyn
import exudyn.itemInterface as ii
import numpy as np

from fem_core.mechanism import LINK_NAMES, Mechanism

from .builder import FourBarModel, Motion, build_fourbar, exact_state
from .frequencies import exudyn_frequencies
from .rigid import axial_force, rigid_state

#: Growth per revolution below which the motion counts as bounded (|mu| < 1.01): stable,
#: quasi-periodic motion makes the measured separation fluctuate from revolution to revolution,
#: so smaller growth is not resolved in a run of tens of revolutions.
STABLE_GROWTH = 0.01

#: Largest drift of the nominal copy from the straight solution (over link length) tolerated in
#: linear-stability mode before the renormalisations per revolution are doubled.
NOMINAL_DRIFT = 1e-4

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
MODES_RESOLVED = 3
MIN_STEPS = 128

#: A link at least this many times stiffer (E) than the softest flexible link is integrated as a
#: rigid body: with the paper's E = 68900 GPa links (1000x) as ANCF cables, Newton stalls at its
#: round-off floor as soon as the perturbed copy moves (measured on case 4), while their
#: compliance changes the low frequencies by 1e-5 to 1e-4 (fem_core: rigid vs 68900 GPa).
STIFF_RATIO = 100.0


@dataclass
class GrowthRun:
    """One Benettin integration: per-revolution log growth of the separation, and what the
    nominal copy did (peak lateral deflection, axial force against the rigid-body analysis)."""

    speed: float
    steps_per_revolution: int
    perturbation: float
    linear_stability: bool
    transient: int
    log_growth: list = field(default_factory=list)
    peak_deflection: float = 0.0  # m, nominal copy, lateral, largest over links and samples
    peak_deflection_ratio: float = 0.0  # the same over its link's length
    peak_compression_ratio: float = 0.0  # largest axial compression over the link's Euler load
    axial_force_deviation: float = 0.0  # max |N_exudyn - N_rigid| / max |N_rigid|
    deflection_per_revolution: list = field(default_factory=list)
    status: str = "ok"
    wall_time: float = 0.0

    @property
    def revolutions(self) -> int:
        return len(self.log_growth)

    @property
    def growth_per_revolution(self) -> float:
        """Least-squares slope of the cumulative log separation over the revolutions after the
        transient: the mean log growth per revolution, robust to the revolution-to-revolution
        fluctuation of the separation of stable (quasi-periodic) motion."""
        return self._fit()[0]

    @property
    def growth_uncertainty(self) -> float:
        """Standard error of that slope (NaN with fewer than three revolutions)."""
        return self._fit()[1]

    def _fit(self):
        values = np.asarray(self.log_growth[self.transient :] or self.log_growth, dtype=float)
        if values.size == 0:
            return float("nan"), float("nan")
        if values.size < 3:
            return float(np.mean(values)), float("nan")
        y = np.cumsum(values)
        k = np.arange(1, y.size + 1, dtype=float)
        slope, intercept = np.polyfit(k, y, 1)
        resid = y - (slope * k + intercept)
        se = math.sqrt(float(resid @ resid) / (y.size - 2) / float(((k - k.mean()) ** 2).sum()))
        return float(slope), se

    @property
    def failed(self) -> bool:
        return self.status != "ok"

    def as_dict(self) -> dict:
        out = asdict(self)
        out.update(growth_per_revolution=self.growth_per_revolution, growth_uncertainty=self.growth_uncertainty)
        return out


@dataclass
class GrowthResult:
    """A growth rate with its convergence study (see :func:`growth_rate`); the estimate is the
    finest run's, ``spread`` the larger of what the last step halving and the 100 times larger
    perturbation moved it by (per revolution)."""

    speed: float
    growth_per_revolution: float
    growth_uncertainty: float
    growth_rate_per_s: float
    multiplier_per_revolution: float
    verdict: str  # "stable" | "unstable" | "failed"
    converged: bool
    spread: float  # largest deviation of the other runs from the estimate, per revolution
    runs: dict
    peak_deflection: float
    peak_deflection_ratio: float
    peak_compression_ratio: float
    axial_force_deviation: float
    wall_time: float
    status: str

    def as_dict(self) -> dict:
        out = asdict(self)
        out["runs"] = {k: v.as_dict() for k, v in self.runs.items()}
        return out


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
def modal_scales(mech: Mechanism, elements_per_link: int = 8, phi2: float = 0.0) -> np.ndarray:
    """The lowest MODES_RESOLVED constrained natural frequencies (rad/s) of the model that is
    integrated, at crank angle phi2 (cached: one eigenanalysis per mechanism and mesh)."""
    hz = exudyn_frequencies(simulation_mechanism(mech), [phi2], MODES_RESOLVED, elements_per_link)[0]
    return 2.0 * math.pi * hz


def default_steps(mech: Mechanism, speed: float, elements_per_link: int = 8, phi2: float = 0.0) -> int:
    """Steps per revolution: STEPS_PER_PERIOD per period of the highest of the first
    MODES_RESOLVED constrained modes (the integrator's relative frequency error (w h)^2 / 12 is
    then 8e-4 for that mode and less for the lower ones), at least MIN_STEPS."""
    omega = float(modal_scales(mech, elements_per_link, phi2)[-1])
    return int(max(MIN_STEPS, math.ceil(STEPS_PER_PERIOD * omega / speed)))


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


class _Recorder:
    """Sensors on the nominal copy: positions of the flexible links' nodes and the axial force
    at their element midpoints, sampled ``samples`` times per revolution."""

    def __init__(self, model: FourBarModel):
        mbs = model.mbs
        self.model = model
        self.nodes, self.forces = {}, {}
        for name in LINK_NAMES:
            h = model.links[0][name]
            if h.rigid:
                continue
            self.nodes[name] = [
                mbs.AddSensor(
                    ii.SensorNode(
                        nodeNumber=n,
                        outputVariableType=exudyn.OutputVariableType.Position,
                        storeInternal=True,
                        writeToFile=False,
                    )
                )
                for n in h.nodes
            ]
            le = h.length / len(h.elements)
            self.forces[name] = [
                mbs.AddSensor(
                    ii.SensorBody(
                        bodyNumber=e,
                        localPosition=[0.5 * le, 0.0, 0.0],
                        outputVariableType=exudyn.OutputVariableType.ForceLocal,
                        storeInternal=True,
                        writeToFile=False,
                    )
                )
                for e in h.elements
            ]
        mbs.Assemble()

    def measure(self, linear_stability: bool) -> _Peaks:
        """Peaks over the samples of the last solve (after a solver failure, the samples up to
        the failure)."""
        model, mbs = self.model, self.model.mbs
        mech, motion = model.mechanism, model.motion
        positions = {
            name: np.array([mbs.GetSensorStoredData(s) for s in sensors]) for name, sensors in self.nodes.items()
        }  # (nodes, samples, 4): t, x, y, z
        forces = {
            name: np.array([mbs.GetSensorStoredData(s)[:, 1] for s in sensors]) for name, sensors in self.forces.items()
        }  # (elements, samples)
        times = next(iter(positions.values()))[0, :, 0] if positions else []
        peaks = _Peaks()
        for j, t in enumerate(times):
            state = rigid_state(mech, model.phi2 + motion.angle(float(t)))
            rate2 = motion.rate(float(t)) ** 2
            for name, pos in positions.items():
                link = getattr(mech, name)
                # bending deflection: distance of the nodes from the chord through the link's ends
                xy = pos[:, j, 1:3]
                chord = xy[-1] - xy[0]
                normal = np.array([-chord[1], chord[0]]) / math.hypot(chord[0], chord[1])
                lateral = float(np.max(np.abs((xy - xy[0]) @ normal)))
                peaks.deflection = max(peaks.deflection, lateral)
                peaks.deflection_ratio = max(peaks.deflection_ratio, lateral / link.length)
                f = forces[name][:, j]
                peaks.compression_ratio = max(
                    peaks.compression_ratio, max(0.0, -float(np.min(f))) / euler_load(link, name)
                )
                if linear_stability:  # the straight solution carries the rigid-body axial force
                    x = (np.arange(f.size) + 0.5) * link.length / f.size
                    rigid = rate2 * axial_force(mech, state, name, x)
                    scale = max(float(np.max(np.abs(rigid))), 1e-300)
                    peaks.axial_force_deviation = max(
                        peaks.axial_force_deviation, float(np.max(np.abs(f - rigid))) / scale
                    )
        return peaks


@dataclass
class _Peaks:
    deflection: float = 0.0
    deflection_ratio: float = 0.0
    compression_ratio: float = 0.0
    axial_force_deviation: float = 0.0

    def fold_into(self, run: GrowthRun) -> None:
        run.peak_deflection = max(run.peak_deflection, self.deflection)
        run.peak_deflection_ratio = max(run.peak_deflection_ratio, self.deflection_ratio)
        run.peak_compression_ratio = max(run.peak_compression_ratio, self.compression_ratio)
        run.axial_force_deviation = max(run.axial_force_deviation, self.axial_force_deviation)


def euler_load(link, name: str) -> float:
    """Buckling load of a link with its end conditions in the mechanism: pinned-pinned
    (pi^2 EI / L^2) for coupler and rocker; clamped at the shaft and pinned at O23 for the crank
    (20.19 EI / L^2, the first root of tan(kL) = kL)."""
    factor = 20.190729 if name == "crank" else math.pi**2
    return factor * link.bending_stiffness / link.length**2


@dataclass(frozen=True)
class RunSettings:
    """How one Benettin integration runs (SI units).

    Attributes
    ----------
    elements_per_link : ANCF elements per flexible link
    linear_stability : True: cancellation loads, start on the exact straight motion; False: the
        full model, ramped up from rest
    damping : beta (s) of bendingDamping = beta E I, axialDamping = beta E A
    revolutions, max_revolutions : measured revolutions at least / at most: the run goes on until
        the fitted growth per revolution has a standard error below ``resolution`` or below 5 %
        of itself (stable, quasi-periodic motion needs the longer runs: its separation
        fluctuates from revolution to revolution and only the trend over many is zero)
    transient : first revolutions left out of the fit (the separation aligns with the most
        unstable direction)
    perturbation : size of the initial separation, m (a lateral velocity field of the flexible
        links, of this displacement amplitude times the lowest natural frequency)
    steps_per_revolution : None: :func:`default_steps`
    spectral_radius : generalized-alpha's spectral radius (1: the trapezoidal rule)
    ramp_revolutions, settle_revolutions : full model only
    phi2 : crank angle at t = 0 (rad)
    samples : samples per revolution of the nominal copy's deflection and axial force
    renormalisations : renormalisations per revolution at the start (raised automatically when
        the growth per revolution exceeds ln 10 per renormalisation)
    """

    elements_per_link: int = 8
    linear_stability: bool = True
    damping: float = 0.0
    revolutions: int = 12
    max_revolutions: int = 40
    transient: int = 3
    resolution: float = 0.003
    perturbation: float = 1e-7
    steps_per_revolution: int | None = None
    spectral_radius: float = SPECTRAL_RADIUS
    ramp_revolutions: float = 3.0
    settle_revolutions: float = 2.0
    phi2: float = 0.0
    samples: int = 16
    renormalisations: int = 4

    def __post_init__(self):
        if self.elements_per_link < 1:
            raise ValueError(f"elements_per_link = {self.elements_per_link}: must be at least 1")
        if self.revolutions < 1 or self.max_revolutions < self.revolutions:
            raise ValueError(
                f"revolutions = {self.revolutions}, max_revolutions = {self.max_revolutions}: "
                "need 1 <= revolutions <= max_revolutions"
            )
        if not (math.isfinite(self.damping) and self.damping >= 0.0):
            raise ValueError(f"damping = {self.damping!r}: must be zero or positive (s)")


def run_growth(mech: Mechanism, speed: float, settings: RunSettings | None = None, **changes) -> GrowthRun:
    """One Benettin integration at crank speed ``speed`` (rad/s), with ``settings`` (default
    :class:`RunSettings`) and any of its fields changed by keyword."""
    if not (math.isfinite(speed) and speed > 0.0):
        raise ValueError(f"speed = {speed!r}: must be positive (rad/s)")
    cfg = replace(settings or RunSettings(), **changes)
    t_start = time.perf_counter()
    sim = simulation_mechanism(mech)
    period = 2.0 * math.pi / speed
    steps = cfg.steps_per_revolution or default_steps(mech, speed, cfg.elements_per_link, cfg.phi2)
    h = period / steps
    run = GrowthRun(
        speed=speed,
        steps_per_revolution=steps,
        perturbation=cfg.perturbation,
        linear_stability=cfg.linear_stability,
        transient=cfg.transient,
    )
    ramp = 0.0 if cfg.linear_stability else cfg.ramp_revolutions * period
    model = build_fourbar(
        sim,
        cfg.phi2,
        cfg.elements_per_link,
        motion=Motion(speed=speed, ramp_time=ramp),
        cancel_forcing=cfg.linear_stability,
        damping=cfg.damping,
        copies=2,
    )
    model.set_step_size(h)
    recorder = _Recorder(model)
    mbs = model.mbs
    omega_ref = float(modal_scales(mech, cfg.elements_per_link, cfg.phi2)[0])
    norm = _SeparationNorm(model, omega_ref)
    solve = functools.partial(
        simulation_settings,
        h,
        spectral_radius=cfg.spectral_radius,
        sample_period=period / cfg.samples,
        absolute_tolerance=newton_tolerance(model),
    )
    t = 0.0
    if cfg.linear_stability:
        q, v = exact_state(model, 0.0)
    else:  # ramp up from rest and settle, both copies equal
        zero = np.zeros(mbs.systemData.ODE2Size())
        _set_state(mbs, zero, zero)
        t = ramp + cfg.settle_revolutions * period
        try:
            _solve(mbs, solve(0.0, t))
        except Exception as exc:  # noqa: BLE001 - any solver failure is a result, not a crash
            run.status = f"solver failure during ramp-up: {_message(exc)}"
            _measure_quietly(recorder, run)
            run.wall_time = time.perf_counter() - t_start
            return run
        recorder.measure(cfg.linear_stability).fold_into(run)
        q = mbs.systemData.GetODE2Coordinates()
        v = mbs.systemData.GetODE2Coordinates_t()
    # A velocity perturbation: a displacement perturbation of these shapes is not in
    # equilibrium with the joints' moment conditions and throws energy into element-level modes.
    v = v + omega_ref * _perturbation(model, cfg.perturbation)
    d0 = norm(q, v)
    t_begin, step = t, 0  # time = t_begin + step * h, exact in steps
    # renormalisations per revolution, raised for strongly unstable motion: between two of them
    # the separation, and in linear-stability mode the nominal's own drift, grow by e^g / pieces
    pieces = cfg.renormalisations
    for k in range(cfg.max_revolutions):
        if k >= cfg.revolutions:
            g, se = run.growth_per_revolution, run.growth_uncertainty
            if np.isfinite(se) and (se <= cfg.resolution or se <= 0.05 * abs(g)):
                break
        log_growth, peak = 0.0, 0.0
        bounds = [round(i * steps / pieces) for i in range(pieces + 1)]
        for n0, n1 in zip(bounds[:-1], bounds[1:], strict=True):
            _set_state(mbs, q, v)
            t0, t1 = t_begin + (step + n0) * h, t_begin + (step + n1) * h
            try:
                _solve(mbs, solve(t0, t1))
            except Exception as exc:  # noqa: BLE001
                run.status = f"solver failure in revolution {k + 1}: {_message(exc)}"
                _measure_quietly(recorder, run)
                break
            q = mbs.systemData.GetODE2Coordinates()
            v = mbs.systemData.GetODE2Coordinates_t()
            d = norm(q, v)
            if not np.isfinite(d) or d <= 0.0:
                run.status = f"non-finite state in revolution {k + 1}"
                break
            log_growth += math.log(d / d0)
            peaks = recorder.measure(cfg.linear_stability)
            peak = max(peak, peaks.deflection_ratio)
            if k >= cfg.transient or not cfg.linear_stability:  # the peaks of the measured revolutions
                peaks.fold_into(run)
            # Renormalise the perturbed copy back to the initial distance; in linear-stability
            # mode also put the nominal copy back on the exact straight solution, so that a
            # nominal drifting by round-off cannot carry the linearisation point away.
            q, v = _renormalise(model, norm, q, v, d0 / d, t1 if cfg.linear_stability else None)
        if run.failed:
            break
        step += steps
        run.log_growth.append(log_growth)
        run.deflection_per_revolution.append(peak)
        # Keep the separation within a factor of e between renormalisations and, in
        # linear-stability mode, the nominal copy within NOMINAL_DRIFT of its link's length of the
        # straight solution: its own small forced drift (the cancellation is exact to the order of
        # the axial strain) grows at the unstable rate too, and a nominal bent by millimetres moves
        # the growth by several per cent (case 1, 331.7 rad/s: 5.01 with 2 mm, 4.75 with 0.1 mm).
        wanted = math.ceil(log_growth)
        if cfg.linear_stability and peak > NOMINAL_DRIFT:
            wanted = max(wanted, 2 * pieces)
        pieces = max(pieces, min(steps // 8, wanted))
    run.wall_time = time.perf_counter() - t_start
    return run


def growth_rate(
    mech: Mechanism,
    speed: float,
    settings: RunSettings | None = None,
    check_convergence: bool = True,
    max_refinements: int = 2,
    **changes,
) -> GrowthResult:
    """Growth rate with a convergence study.

    The base run is repeated with the step halved (and, while the two disagree, halved again, up
    to ``max_refinements`` times) and with the perturbation multiplied by 100. The estimate is the
    finest run. Converged when the last halving and the larger perturbation each move the growth
    per revolution by less than 5 % (or by less than 0.01 where it is near zero).
    """
    t0 = time.perf_counter()
    cfg = replace(settings or RunSettings(), **changes)
    steps = cfg.steps_per_revolution or default_steps(mech, speed, cfg.elements_per_link, cfg.phi2)
    runs = {"base": run_growth(mech, speed, cfg, steps_per_revolution=steps)}
    best, step_moved = runs["base"], float("nan")
    if check_convergence and not best.failed:
        for level in range(1, max_refinements + 1):
            name = "half_step" if level == 1 else f"step_over_{2**level}"
            finer = run_growth(mech, speed, cfg, steps_per_revolution=steps * 2**level)
            runs[name] = finer
            if finer.failed:
                break
            step_moved = abs(finer.growth_per_revolution - best.growth_per_revolution)
            best = finer
            if step_moved <= _tolerance(best.growth_per_revolution):
                break
        runs["perturbation_x100"] = run_growth(
            mech, speed, cfg, steps_per_revolution=steps, perturbation=100.0 * cfg.perturbation
        )
    g, se = best.growth_per_revolution, best.growth_uncertainty
    base = runs["base"]
    perturbation_moved = (
        abs(runs["perturbation_x100"].growth_per_revolution - base.growth_per_revolution)
        if "perturbation_x100" in runs
        else float("nan")
    )
    spread = float(np.max([step_moved, perturbation_moved])) if check_convergence else float("nan")  # NaN stays
    converged = (
        check_convergence
        and all(not r.failed for r in runs.values())
        and bool(np.isfinite(spread))
        and spread <= _tolerance(g)
    )
    if not best.log_growth:
        verdict = "failed"
    else:
        verdict = "unstable" if g > max(STABLE_GROWTH, 3.0 * (se if np.isfinite(se) else 0.0)) else "stable"
    status = (
        "ok"
        if all(not r.failed for r in runs.values())
        else "; ".join(f"{k}: {r.status}" for k, r in runs.items() if r.failed)
    )
    return GrowthResult(
        speed=speed,
        growth_per_revolution=g,
        growth_uncertainty=se,
        growth_rate_per_s=g * speed / (2.0 * math.pi),
        multiplier_per_revolution=math.exp(g) if np.isfinite(g) else float("nan"),
        verdict=verdict,
        converged=bool(converged),
        spread=float(spread),
        runs=runs,
        peak_deflection=base.peak_deflection,
        peak_deflection_ratio=base.peak_deflection_ratio,
        peak_compression_ratio=base.peak_compression_ratio,
        axial_force_deviation=base.axial_force_deviation,
        wall_time=time.perf_counter() - t0,
        status=status,
    )


def _tolerance(growth: float) -> float:
    """The convergence tolerance of a growth per revolution: 5 %, or 0.01 near zero."""
    return max(0.05 * abs(growth), 0.01) if np.isfinite(growth) else float("nan")


class _SeparationNorm:
    """Energy-like distance between the copies: sqrt(w_ref^2 dq' M dq + dv' M dv) over the
    flexible links' ANCF coordinates, M their (constant) consistent mass matrix, w_ref the
    lowest natural frequency; it weights positions and slopes as the kinetic energy does."""

    def __init__(self, model: FourBarModel, omega_ref: float):
        mbs = model.mbs
        idx0, idx1 = [], []
        for name in LINK_NAMES:
            if not model.links[0][name].rigid:
                idx0.append(model.links[0][name].coordinates)
                idx1.append(model.links[1][name].coordinates)
        self.nominal, self.perturbed = model.copy_coordinates(0), model.copy_coordinates(1)
        self.idx0, self.idx1 = np.concatenate(idx0), np.concatenate(idx1)
        mass = mbs.ComputeLinearizedSystem()[0]
        self.mass = np.asarray(mass)[np.ix_(self.idx1, self.idx1)]
        self.omega_ref = omega_ref

    def __call__(self, q, v) -> float:
        dq = q[self.idx1] - q[self.idx0]
        dv = v[self.idx1] - v[self.idx0]
        return float(math.sqrt(self.omega_ref**2 * (dq @ self.mass @ dq) + dv @ self.mass @ dv))


def _perturbation(model: FourBarModel, amplitude: float) -> np.ndarray:
    """A smooth lateral displacement field of every flexible link of the second copy, amplitude
    ``amplitude`` metres, slopes consistent, zero at the joints: (27/4) s^2 (1 - s) (zero slope
    at the clamped root) for the crank, a half-sine for the pinned coupler and rocker."""
    mbs = model.mbs
    dq = np.zeros(mbs.systemData.ODE2Size())
    for name in LINK_NAMES:
        h = model.links[1][name]
        if h.rigid:
            continue
        n = np.array([-math.sin(h.angle), math.cos(h.angle)])
        for x, node in zip(h.node_x(), h.nodes, strict=True):
            idx = mbs.GetNodeODE2Index(node)
            s = x / h.length
            if name == "crank":
                shape, slope = 6.75 * s * s * (1.0 - s), 6.75 * (2.0 * s - 3.0 * s * s) / h.length
            else:
                shape, slope = math.sin(math.pi * s), math.pi / h.length * math.cos(math.pi * s)
            dq[idx : idx + 2] = amplitude * shape * n
            dq[idx + 2 : idx + 4] = amplitude * slope * n
    return dq


def _renormalise(model: FourBarModel, norm: _SeparationNorm, q, v, scale: float, t_exact: float | None):
    """Scale the separation of the perturbed copy from the nominal by ``scale``; with
    ``t_exact``, first put the nominal copy on the exact straight solution at that time."""
    nominal, perturbed = norm.nominal, norm.perturbed
    sep_q = (q[perturbed] - q[nominal]) * scale
    sep_v = (v[perturbed] - v[nominal]) * scale
    if t_exact is not None:
        q, v = exact_state(model, t_exact)
    else:
        q, v = q.copy(), v.copy()
    q[perturbed] = q[nominal] + sep_q
    v[perturbed] = v[nominal] + sep_v
    return q, v


def _measure_quietly(recorder: _Recorder, run: GrowthRun) -> None:
    """The peaks up to a solver failure, if the sensors recorded any."""
    try:
        recorder.measure(run.linear_stability).fold_into(run)
    except Exception:  # noqa: BLE001 - a failed solve may leave no samples; the failure is reported anyway
        pass


class SolverFailure(RuntimeError):
    """Exudyn's time integration stopped; the message says where and why (Newton's state)."""


def _solve(mbs, settings) -> None:
    """SolveDynamic without Exudyn's console banner on failure (the failure is reported by the
    caller; a sweep's JSON output must stay clean). A failure raises :class:`SolverFailure`
    with the time, the step size and the Newton residual against its tolerance (Exudyn's own
    exception says only "SolveDynamic terminated")."""
    previous = exudyn.config.printToConsole
    exudyn.config.printToConsole = False
    try:
        exudyn.SolveDynamic(
            mbs, settings, updateInitialValues=True, storeSolver=True, showHints=False, showCausingItems=False
        )
    except Exception as exc:
        raise SolverFailure(_failure_text(mbs, settings, exc)) from exc
    finally:
        exudyn.config.printToConsole = previous


def _failure_text(mbs, settings, exc: Exception) -> str:
    solver = mbs.sys.get("dynamicSolver")
    if solver is None:
        return _message(exc)
    it, conv = solver.it, solver.conv
    newton = settings.timeIntegration.newton
    if conv.linearSolverFailed:
        why = f"linear solver failed (equation {conv.linearSolverCausingRow})"
    elif conv.newtonSolutionDiverged:
        why = f"Newton diverged (residual {conv.residual:.3g} N)"
    else:
        why = (
            f"Newton did not converge: residual {conv.residual:.3g} N after {it.newtonSteps} iterations, "
            f"tolerance {newton.absoluteTolerance:.3g} N"
        )
    return f"{why} at t = {it.currentTime:.6g} s (step size {it.currentStepSize:.3g} s)"


def _set_state(mbs, q, v) -> None:
    mbs.systemData.SetODE2Coordinates(coordinates=list(q), configuration=exudyn.ConfigurationType.Initial)
    mbs.systemData.SetODE2Coordinates_t(coordinates=list(v), configuration=exudyn.ConfigurationType.Initial)


def _message(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__
