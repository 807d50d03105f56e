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

Integration: fixed steps that both copies share (:mod:`exudyn_models.integrator`). The full
model can also run its nominal copy alone (``RunSettings(disturbance=False)``), for its forced
motion only: no perturbation, no growth.

A solver failure (typically Newton diverging as the deflection runs away) is caught and reported
with the growth seen before it; it never propagates.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from fem_core.mechanism import LINK_NAMES, Mechanism

from .builder import build_fourbar
from .exact import exact_state
from .integrator import default_steps, modal_scales, newton_tolerance, simulation_mechanism, simulation_settings
from .model import FourBarModel, Motion
from .recorder import Recorder, measure_quietly
from .settings import RunSettings
from .solver import message, set_state, solve

#: Largest drift of the nominal copy from the straight solution (over link length) tolerated in
#: linear-stability mode before the renormalisations per revolution are doubled.
NOMINAL_DRIFT = 1e-4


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
    # m, each flexible link's own peak over the measured revolutions (the ramp-up left out), and per revolution
    peak_deflection_by_link: dict = field(default_factory=dict)
    deflection_by_link_per_revolution: list = field(default_factory=list)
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
        if values.size == 0 or not np.all(np.isfinite(values)):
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


def run_growth(mech: Mechanism, speed: float, settings: RunSettings | None = None, **changes) -> GrowthRun:
    """One Benettin integration at crank speed ``speed`` (rad/s), with ``settings`` (default
    :class:`RunSettings`) and any of its fields changed by keyword."""
    if not (math.isfinite(speed) and speed > 0.0):
        raise ValueError(f"speed = {speed!r}: must be positive (rad/s)")
    cfg = replace(settings or RunSettings(), **changes)
    t_start = time.perf_counter()
    setup = _set_up(mech, speed, cfg)
    start = _start(setup)
    if start is not None:
        _measure(setup, *start)
    setup.run.wall_time = time.perf_counter() - t_start
    return setup.run


@dataclass
class _Setup:
    """What one Benettin integration works with: its settings, the two-copy (or nominal-only)
    model with its sensors and separation norm, the time grid, and the result being filled in."""

    cfg: RunSettings
    run: GrowthRun
    model: FourBarModel
    recorder: Recorder
    norm: SeparationNorm | None  # None: the nominal copy alone (no disturbance)
    solve: Callable  # (start, end) -> exudyn.SimulationSettings
    period: float
    steps: int
    h: float
    ramp: float
    omega_ref: float


def _set_up(mech: Mechanism, speed: float, cfg: RunSettings) -> _Setup:
    """Steps, the two-copy model (the nominal copy alone without a disturbance: the simulation
    mechanism), sensors, norm and solver settings."""
    integrated = IntegratedModel.build(mech, speed, cfg, copies=2 if cfg.disturbance else 1)
    run = GrowthRun(
        speed=speed,
        steps_per_revolution=integrated.steps,
        perturbation=cfg.perturbation if cfg.disturbance else 0.0,
        linear_stability=cfg.linear_stability,
        transient=cfg.transient,
    )
    omega_ref = float(modal_scales(mech, cfg.elements_per_link, cfg.phi2, cfg.beam)[0])
    norm = SeparationNorm(integrated.model, omega_ref) if cfg.disturbance else None
    return _Setup(
        cfg,
        run,
        integrated.model,
        integrated.recorder,
        norm,
        integrated.solve,
        integrated.period,
        integrated.steps,
        integrated.h,
        integrated.ramp,
        omega_ref,
    )


@dataclass
class IntegratedModel:
    """The Exudyn system a run integrates at crank speed ``speed``: ``copies`` copies of the
    simulation mechanism (copy 0 the nominal, with the recorder's sensors), the fixed step h
    (``steps`` per revolution of length ``period``) and ``solve(start, end)``, the solver
    settings of one fixed-step integration."""

    model: FourBarModel
    recorder: Recorder
    solve: Callable  # (start, end) -> exudyn.SimulationSettings
    period: float
    steps: int
    h: float
    ramp: float

    @classmethod
    def build(cls, mech: Mechanism, speed: float, cfg: RunSettings, copies: int) -> IntegratedModel:
        period = 2.0 * math.pi / speed
        steps = cfg.steps_per_revolution or default_steps(mech, speed, cfg.elements_per_link, cfg.phi2, cfg.beam)
        h = period / steps
        ramp = 0.0 if cfg.linear_stability else cfg.ramp_revolutions * period
        model = build_fourbar(
            simulation_mechanism(mech),
            cfg.phi2,
            cfg.elements_per_link,
            motion=Motion(speed=speed, ramp_time=ramp),
            cancel_forcing=cfg.linear_stability,
            damping=cfg.damping,
            copies=copies,
            beam=cfg.beam,
        )
        model.set_step_size(h)
        recorder = Recorder(model)
        solve_settings = functools.partial(
            simulation_settings,
            h,
            spectral_radius=cfg.spectral_radius,
            sample_period=period / cfg.samples,
            absolute_tolerance=newton_tolerance(model),
        )
        return cls(model, recorder, solve_settings, period, steps, h, ramp)


def _start(setup: _Setup):
    """(q, v, t) where the measurement starts: the exact straight solution at t = 0 in
    linear-stability mode; for the full model, after the ramp-up from rest and the settling (both
    copies equal). None if the ramp-up failed (recorded in the run)."""
    cfg, run, mbs = setup.cfg, setup.run, setup.model.mbs
    if cfg.linear_stability:
        q, v = exact_state(setup.model, 0.0)
        return q, v, 0.0
    zero = np.zeros(mbs.systemData.ODE2Size())
    set_state(mbs, zero, zero)
    t = setup.ramp + cfg.settle_revolutions * setup.period
    try:
        solve(mbs, setup.solve(0.0, t))
    except Exception as exc:  # noqa: BLE001 - any solver failure is a result, not a crash
        run.status = f"solver failure during ramp-up: {message(exc)}"
        measure_quietly(setup.recorder, run)
        return None
    setup.recorder.measure(cfg.linear_stability).fold_into(run)
    return mbs.systemData.GetODE2Coordinates(), mbs.systemData.GetODE2Coordinates_t(), t


def _measure(setup: _Setup, q, v, t_begin: float) -> None:
    """The measured revolutions from state (q, v) at t_begin: perturb, then integrate revolution
    after revolution until the fit is resolved (after ``revolutions``), ``max_revolutions`` or
    a failure."""
    cfg, run = setup.cfg, setup.run
    d0 = float("nan")
    if setup.norm is not None:
        # A velocity perturbation: a displacement perturbation of these shapes is not in
        # equilibrium with the joints' moment conditions and throws energy into element-level modes.
        v = v + setup.omega_ref * perturbation(setup.model, cfg.perturbation)
        d0 = setup.norm(q, v)
    step = 0  # time = t_begin + step * h, exact in steps
    # renormalisations per revolution, raised for strongly unstable motion: between two of them
    # the separation, and in linear-stability mode the nominal's own drift, grow by e^g / pieces
    pieces = cfg.renormalisations
    for k in range(cfg.max_revolutions):
        if k >= cfg.revolutions:
            g, se = run.growth_per_revolution, run.growth_uncertainty
            if np.isfinite(se) and (se <= cfg.resolution or se <= 0.05 * abs(g)):
                break
        q, v, log_growth, peak, by_link = _revolution(setup, k, q, v, d0, t_begin, step, pieces)
        if run.failed:
            break
        step += setup.steps
        run.log_growth.append(log_growth)
        run.deflection_per_revolution.append(peak)
        run.deflection_by_link_per_revolution.append(by_link)
        for name, value in by_link.items():
            run.peak_deflection_by_link[name] = max(run.peak_deflection_by_link.get(name, 0.0), value)
        pieces = _next_pieces(cfg, pieces, log_growth, peak, setup.steps)


def _revolution(setup: _Setup, k: int, q, v, d0: float, t_begin: float, step: int, pieces: int):
    """Revolution k (from 0) in ``pieces`` renormalisation intervals, starting at time t_begin
    + step h: (q, v, log growth, peak deflection ratio of the nominal copy, each flexible link's
    peak deflection in m). A failure is recorded in the run's status."""
    cfg, run, mbs, h = setup.cfg, setup.run, setup.model.mbs, setup.h
    log_growth, peak, by_link = 0.0, 0.0, {}
    bounds = [round(i * setup.steps / pieces) for i in range(pieces + 1)]
    for n0, n1 in zip(bounds[:-1], bounds[1:], strict=True):
        set_state(mbs, q, v)
        t0, t1 = t_begin + (step + n0) * h, t_begin + (step + n1) * h
        try:
            solve(mbs, setup.solve(t0, t1))
        except Exception as exc:  # noqa: BLE001
            run.status = f"solver failure in revolution {k + 1}: {message(exc)}"
            measure_quietly(setup.recorder, run)
            break
        q = mbs.systemData.GetODE2Coordinates()
        v = mbs.systemData.GetODE2Coordinates_t()
        d = setup.norm(q, v) if setup.norm is not None else 1.0
        if not (np.isfinite(d) and d > 0.0 and np.all(np.isfinite(q))):
            run.status = f"non-finite state in revolution {k + 1}"
            break
        log_growth += math.log(d / d0)  # NaN without a disturbance
        peaks = setup.recorder.measure(cfg.linear_stability)
        peak = max(peak, peaks.deflection_ratio)
        for name, value in peaks.deflection_by_link.items():
            by_link[name] = max(by_link.get(name, 0.0), value)
        if k >= cfg.transient or not cfg.linear_stability:  # the peaks of the measured revolutions
            peaks.fold_into(run)
        if setup.norm is not None:
            # Renormalise the perturbed copy back to the initial distance; in linear-stability
            # mode also put the nominal copy back on the exact straight solution, so that a
            # nominal drifting by round-off cannot carry the linearisation point away.
            q, v = renormalise(setup.model, setup.norm, q, v, d0 / d, t1 if cfg.linear_stability else None)
    return q, v, log_growth, peak, by_link


def _next_pieces(cfg: RunSettings, pieces: int, log_growth: float, peak: float, steps: int) -> int:
    """Renormalisations for the next revolution. Keep the separation within a factor of e
    between renormalisations and, in linear-stability mode, the nominal copy within
    NOMINAL_DRIFT of its link's length of the straight solution: its own small forced drift (the
    cancellation is exact to the order of the axial strain) grows at the unstable rate too, and a
    nominal bent by millimetres moves the growth by several per cent (case 1, 331.7 rad/s: 5.01
    with 2 mm, 4.75 with 0.1 mm)."""
    if not math.isfinite(log_growth):  # no disturbance measured
        return pieces
    wanted = math.ceil(log_growth)
    if cfg.linear_stability and peak > NOMINAL_DRIFT:
        wanted = max(wanted, 2 * pieces)
    return max(pieces, min(steps // 8, wanted))


class SeparationNorm:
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


def perturbation(model: FourBarModel, amplitude: float) -> np.ndarray:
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
            if model.beam.name == "ancf":
                dq[idx + 2 : idx + 4] = amplitude * slope * n
            else:  # the section turns with the lateral field's slope (no shear)
                dq[idx + 2] = amplitude * slope
    return dq


def renormalise(model: FourBarModel, norm: SeparationNorm, q, v, scale: float, t_exact: float | None):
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
