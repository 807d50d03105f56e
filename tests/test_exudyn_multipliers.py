"""Floquet multipliers of the Exudyn model (exudyn_models/multipliers.py) against closed forms
and fem_core (issue 11, section 2)."""

import functools
import math

import exudyn
import exudyn.itemInterface as ii
import numpy as np
import pytest
from exudyn.beams import GenerateBeamElementsAlongLine
from scipy.integrate import solve_ivp

from exudyn_models import multipliers
from exudyn_models.integrator import simulation_settings
from exudyn_models.multipliers import CopySystem, ModalBasis, estimate_multipliers, exudyn_multipliers
from exudyn_models.records import SpeedRecord
from exudyn_models.solver import SolverFailure
from exudyn_models.tasks import MultiplierTask, run_task
from fem_core.mechanism import load_mechanism
from fem_core.stability.scan import multiplier_kind

# A slender pinned-pinned beam: L = 1 m, rho A = 1 kg/m, EI = 1 N m^2, EA = 4.8e5 N (h = L / 200),
# 8 ANCF elements. Its first axial mode (1088 rad/s) lies 55 times above the bending
# frequency, so the axial force follows the end load quasi-statically to (Omega / w_axial)^2
# ~ 3e-4.
LENGTH, MASS_PER_LENGTH, EI, EA, ELEMENTS = 1.0, 1.0, 1.0, 4.8e5, 8
EULER_LOAD = math.pi**2 * EI / LENGTH**2
OMEGA_1 = (math.pi / LENGTH) ** 2 * math.sqrt(EI / MASS_PER_LENGTH)


def _beams(copies: int, load):
    """``copies`` independent pinned-pinned ANCF beams along x (roller at x = L, where the
    compressive end load load(t) acts); returns the system, each copy's ODE2 indices and the
    objects its user functions need kept alive."""
    sc = exudyn.SystemContainer()
    mbs = sc.AddSystem()
    ground = mbs.AddMarker(ii.MarkerNodeCoordinate(nodeNumber=mbs.AddNode(ii.NodePointGround()), coordinate=0))
    template = ii.ObjectANCFCable2D(massPerLength=MASS_PER_LENGTH, bendingStiffness=EI, axialStiffness=EA)
    alive, copy_nodes = [sc], []
    for _ in range(copies):
        nodes = GenerateBeamElementsAlongLine(mbs, [0, 0, 0], [LENGTH, 0, 0], ELEMENTS, template)["nodes"]
        for node, axes in ((nodes[0], (0, 1)), (nodes[-1], (1,))):
            for axis in axes:
                marker = mbs.AddMarker(ii.MarkerNodeCoordinate(nodeNumber=node, coordinate=axis))
                mbs.AddObject(ii.ObjectConnectorCoordinate(markerNumbers=[ground, marker]))
        if load is not None:

            def end_force(mbs, t, value):
                return [-load(t), 0.0, 0.0]

            alive.append(end_force)
            end = mbs.AddMarker(ii.MarkerNodePosition(nodeNumber=nodes[-1]))
            mbs.AddLoad(ii.LoadForceVector(markerNumber=end, loadVector=[0, 0, 0], loadVectorUserFunction=end_force))
        copy_nodes.append(nodes)
    mbs.Assemble()  # ODE2 indices exist only after it
    indices = [np.concatenate([mbs.GetNodeODE2Index(n) + np.arange(4) for n in nodes]) for nodes in copy_nodes]
    return mbs, indices, alive


def _beam_multipliers(speed_ratio: float, amplitude: float, modes: int = 2, steps: int = 600):
    """Exudyn's multipliers of the beam under the end load P(t) = amplitude P_E cos(Omega t),
    Omega = speed_ratio w_1, over one period of the load, with their residuals, and the ANCF
    frequencies of the beam."""
    omega = speed_ratio * OMEGA_1
    period = 2.0 * math.pi / omega

    def load(t):
        return amplitude * EULER_LOAD * math.cos(omega * t)

    single, single_idx, keep_single = _beams(1, None)
    basis = ModalBasis.of(single, single_idx[0])
    mbs, indices, keep = _beams(2 * modes + 1, load)
    # start on the quasi-static solution: uniformly compressed by P(0) / EA, at rest (P'(0) = 0)
    strain = load(0.0) / EA
    reference = mbs.systemData.GetODE2Coordinates(configuration=exudyn.ConfigurationType.Reference)
    q0 = np.zeros(reference.size)
    for idx in indices:
        q0[idx[0::4]] = -strain * reference[idx[0::4]]
        q0[idx[2::4]] = -strain
    system = CopySystem(
        mbs=mbs,
        copies=indices,
        period=period,
        steps=steps,
        solve=functools.partial(simulation_settings, period / steps),
        reference=lambda t: (q0.copy(), np.zeros_like(q0)),
        reset_nominal=False,  # the straight beam is an exact solution: it cannot drift
    )
    estimate = estimate_multipliers(system, basis, modes)
    return estimate, basis.omega


def _mathieu_multipliers(n: int, speed_ratio: float, amplitude: float) -> np.ndarray:
    """Closed form for mode n of the continuum: sin(n pi x / L) stays a mode under a uniform
    axial force, so q'' + w_n^2 (1 - P(t) / P_n) q = 0, P_n = n^2 P_E (a Mathieu equation);
    its multipliers over one period of P by a scipy integration (DOP853, rtol 1e-12)."""
    omega_n, omega = n * n * OMEGA_1, speed_ratio * OMEGA_1

    def rhs(t, y):
        k = omega_n**2 * (1.0 - amplitude / n**2 * math.cos(omega * t))
        return [y[1], -k * y[0], y[3], -k * y[2]]

    sol = solve_ivp(rhs, (0.0, 2.0 * math.pi / omega), [1.0, 0.0, 0.0, 1.0], method="DOP853", rtol=1e-12, atol=1e-14)
    return np.linalg.eigvals(sol.y[:, -1].reshape(2, 2).T)


@pytest.mark.parametrize(
    "speed_ratio, amplitude, kind",
    [
        (2.04, 0.5, "4pi"),  # inside the principal tongue of mode 1: a real negative multiplier
        (0.97, 0.8, "2pi"),  # inside its second tongue: real positive
        (2.6, 0.5, None),  # between tongues: every multiplier on the unit circle
    ],
)
def test_beam_multipliers_reproduce_the_mathieu_equation(speed_ratio, amplitude, kind):
    estimate, omega = _beam_multipliers(speed_ratio, amplitude)
    closed = np.concatenate([_mathieu_multipliers(n, speed_ratio, amplitude) for n in (1, 2)])
    # The ANCF beam's frequencies against the continuum (8 elements: +1.6e-5 and +2.6e-4 for
    # modes 1 and 2) move the multipliers' arguments by that times w_n T, 6.7e-3 rad at most
    # here, and leave the moduli within the integrator's damping and the quasi-static axial
    # force's 3e-4 (measured: 8.3e-5 and 2.8e-3 rad at most). Tolerance: 1e-3 on |mu|, twice
    # the frequency error on arg mu.
    ancf_error = np.abs(omega[:2] / (OMEGA_1 * np.array([1.0, 4.0])) - 1.0)
    assert np.all(ancf_error < 1e-3)
    assert estimate.multipliers.size == 4  # every Mathieu multiplier of modes 1 and 2 resolved
    for mu in closed:
        nearest = estimate.multipliers[np.argmin(np.abs(estimate.multipliers - mu))]
        n = 1 if any(np.isclose(mu, m) for m in _mathieu_multipliers(1, speed_ratio, amplitude)) else 2
        phase_tolerance = 2.0 * ancf_error[n - 1] * n * n * OMEGA_1 * 2.0 * math.pi / (speed_ratio * OMEGA_1)
        assert abs(abs(nearest) / abs(mu) - 1.0) < 1e-3
        assert abs(np.angle(nearest / mu)) < max(phase_tolerance, 1e-3)
    lead = complex(estimate.multipliers[0])
    if kind is None:
        assert np.max(np.abs(estimate.multipliers)) < 1.0 + 1e-3
    else:
        assert multiplier_kind(lead) == kind
        assert abs(abs(lead) / np.max(np.abs(closed)) - 1.0) < 1e-3


def test_fourbar_multipliers_match_floquet_and_the_record_carries_them():
    """Case 4 at 120 rad/s, inside an unstable range of period 4 pi: fem_core's converged
    reference (10 modes, N1 = 64) has mu = -8.077; the Exudyn model's leading multiplier is
    -8.082 at the default step (tolerance 0.5 %: Exudyn's growth there agrees with the
    reference's to 0.03 %); the others it resolves (at least 5 of 2 k - 1 = 7) lie within
    1e-3 of the unit circle, as they must in an undamped model (measured: 2.6e-4 at most)."""
    case4 = load_mechanism("case4")
    record = SpeedRecord.from_json(
        run_task(MultiplierTask(case4, 120.0, multipliers.MultiplierSettings(check_convergence=False)))
    )
    mu = record.complex_multipliers()
    assert record.ok and record.leading_kind == "4pi" and record.verdict == "unstable"
    assert abs(mu[0].real / -8.077 - 1.0) < 5e-3
    assert len(mu) >= 6 and all(abs(abs(m) - 1.0) < 1e-3 for m in mu[1:])  # of at most 2 k = 8
    assert [abs(m) for m in mu] == sorted((abs(m) for m in mu), reverse=True)


def test_a_solver_failure_is_a_failed_run_with_its_reason(monkeypatch):
    def fail(mbs, settings):
        raise SolverFailure("Newton diverged (residual 1e+12 N) at t = 0.001 s")

    monkeypatch.setattr(multipliers, "solve", fail)
    result = exudyn_multipliers(load_mechanism("case4"), 120.0)
    assert result.failed and "Newton diverged" in result.status
    assert result.verdict == "failed" and result.leading_kind is None and result.multipliers.size == 0
    assert list(result.runs) == ["base"]  # no step halving after a failure


def test_the_type_check_counts_a_difference_within_the_measured_resolution_as_marginal():
    """compare_multipliers on records of the kind the sweep writes: Exudyn's -8.0805 (period
    4 pi) against fem_core's -8.077 agrees, deviation +0.04 %; a speed Exudyn finds stable
    where fem_core grows by 0.005 per revolution, below the 0.017 the run resolved there (case
    1 at 72.4 rad/s), is marginal; growth 0.05 beyond it disagrees."""
    from compare.crosscheck import compare_multipliers

    def record(mu, verdict, resolution):
        return SpeedRecord(
            case="case4",
            model="multipliers",
            speed_rad_s=120.0,
            multipliers=[[m.real, m.imag] for m in mu],
            verdict=verdict,
            resolution=resolution,
            numerical_damping=1.0 - abs(mu[0]),
        )

    unstable = compare_multipliers(record([-8.0805 + 0j, 1.0 + 0j], "unstable", 1.2e-3), np.array([-8.077 + 0j, 1.0]))
    assert unstable.type_check == "agree" and unstable.exudyn_state == "4pi"
    assert unstable.modulus_deviation == pytest.approx(8.0805 / 8.077 - 1.0) and unstable.numerical_damping is None
    on_circle = [np.exp(0.3j), np.exp(-0.3j)]
    weak = compare_multipliers(record(on_circle, "stable", 0.017), np.array([math.exp(0.005) * np.exp(1.1j), 1.0]))
    assert weak.type_check == "marginal" and weak.reference_state == "combination" and weak.modulus_deviation is None
    strong = compare_multipliers(record(on_circle, "stable", 0.017), np.array([-math.exp(0.05), 1.0 + 0j]))
    assert strong.type_check == "disagree" and strong.reference_state == "4pi"
    stable = compare_multipliers(record(on_circle, "stable", 1e-3), np.array([np.exp(1.1j), np.exp(-1.1j)]))
    assert stable.type_check == "agree" and stable.numerical_damping == pytest.approx(0.0, abs=1e-12)
