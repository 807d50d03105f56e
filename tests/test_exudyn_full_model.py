"""The full Exudyn model on a plain steel crank-rocker (tests/data/steel.toml), and failed runs
reported as failed (issue 1.4: "No silent wrong answers").

The 8 x 20 mm steel crank (EA = 32 MN) put the round-off floor of Newton's residual above the
fixed 1e-7 N tolerance: every ramp-up failed at step 13 and was reported as ``bounded: False``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from closed_forms import quasi_static_peak

import exudyn_models.integrator as integrator
import exudyn_models.solver as solver
from exudyn_models.builder import Motion, build_fourbar
from exudyn_models.validity import ValidityPoint, validity_point
from fem_core.mechanism import load_mechanism

STEEL = Path(__file__).parent / "data" / "steel.toml"


@pytest.fixture(scope="module")
def steel():
    return load_mechanism(STEEL)


def quasi_static_peak_deflection(mech, speed: float, nodes: int = 9, samples: int = 16) -> float:
    """Largest lateral deflection (m) of coupler and rocker from their chords, quasi-statically
    (:func:`closed_forms.quasi_static_chord_deflection`), at the nodes of an 8-element link and
    the 16 sampled crank angles."""
    return max(quasi_static_peak(mech, name, speed, nodes, samples) for name in ("coupler", "rocker"))


def test_steel_crank_rocker_at_5_rad_s_is_bounded_and_bends_like_quasi_static_beams(steel):
    # Before the fix: "solver failure during ramp-up", deflection 3e-17 m, bounded False.
    # 512 steps per revolution instead of the default 17565 keeps the test at a few seconds:
    # the failure did not depend on the step (the residual's floor is the same at h/4 and 4h)
    # and the quasi-static response does not need the third mode resolved (at 17565 steps and 8
    # revolutions the full run gives the same peak to 1e-4 at 10 rad/s: 4.5519e-5 m against the
    # closed form's 4.5542e-5 m).
    point = validity_point(
        steel, 5.0, steps_per_revolution=512, revolutions=3, ramp_revolutions=1.0, settle_revolutions=0.0
    )
    assert point.status == "ok" and not point.failed
    assert point.bounded is True and point.small is True and point.verdict == "small"
    assert point.revolutions == 3 and math.isfinite(point.growth_per_revolution)
    # Tolerance 1 %: the quasi-static beams leave out the dynamic amplification of the forcing's
    # harmonics k w2 by the first bending mode (470 rad/s: (k w2 / w1)^2 = 0.2 % at k = 4 and
    # less for the lower, dominant harmonics), the axial force (compression below 1e-3 of the
    # Euler load) and the vibration left by the ramp; measured: 3e-5 relative.
    reference = quasi_static_peak_deflection(steel, 5.0)
    assert reference == pytest.approx(1.1386e-5, rel=1e-3)  # the closed form itself, 11.4 um
    assert point.peak_deflection == pytest.approx(reference, rel=1e-2)
    assert point.peak_deflection_ratio == pytest.approx(reference / steel.coupler.length, rel=1e-2)
    # each link's own peak over the measured revolutions (the ramp-up left out), same tolerance
    for name in ("coupler", "rocker"):
        assert point.peak_deflection_by_link[name] == pytest.approx(quasi_static_peak(steel, name, 5.0), rel=1e-2)
    assert set(point.peak_deflection_by_link) == {"crank", "coupler", "rocker"}


def _stalled_residual(mech, elements_per_link: int = 8):
    """(residual in N, model): where full Newton ends after 12 iterations on the first step of the
    ramp-up with a tolerance far below round-off (two copies, as run_growth builds them)."""
    speed = 5.0
    period = 2.0 * math.pi / speed
    model = build_fourbar(
        integrator.simulation_mechanism(mech),
        0.0,
        elements_per_link,
        motion=Motion(speed=speed, ramp_time=3.0 * period),
        copies=2,
    )
    zero = np.zeros(model.mbs.systemData.ODE2Size())
    solver.set_state(model.mbs, zero, zero)
    h = period / 17565
    settings = integrator.simulation_settings(h, 0.0, h, absolute_tolerance=1e-14)
    settings.timeIntegration.newton.useModifiedNewton = False
    settings.timeIntegration.newton.maxIterations = 12
    with pytest.raises(solver.SolverFailure, match="Newton did not converge"):
        solver.solve(model.mbs, settings)
    return float(model.mbs.sys["dynamicSolver"].conv.residual), model


def test_newton_tolerance_lies_above_the_measured_round_off_floor(steel):
    # The floor of the 8-element steel model measured over 12 full-Newton iterations: 1.0 to
    # 2.3e-7 N (the old fixed tolerance was 1e-7). The estimate residual_roundoff() is 2.70e-7;
    # measured floors lie at 0.3 to 0.9 of it (steel, case 1, case 4, 4 to 16 elements), so
    # [0.1, 1] of it is the band asserted, and the tolerance, twice the estimate, lies above.
    floor, model = _stalled_residual(steel)
    estimate = model.residual_roundoff()
    # the estimate against its closed form, from tests/data/steel.toml's numbers (E b t, not the
    # model's own stiffness): eps sqrt(sum over 2 copies, 3 links, 9 nodes of (EA / l_e R)^2),
    # R = max(offset + x, l_e) with offsets 0, L2 and L1 (2.70e-7); round-off apart
    total = 0.0
    for length, thickness, offset in ((0.10, 8e-3, 0.0), (0.35, 4e-3, 0.10), (0.30, 4e-3, 0.35)):
        le = length / 8
        radius = np.maximum(offset + np.linspace(0.0, length, 9), le)
        total += 2 * float(np.sum((200e9 * 20e-3 * thickness / le * radius) ** 2))
    assert estimate == pytest.approx(np.finfo(float).eps * math.sqrt(total), rel=1e-12)
    assert 0.1 * estimate < floor < estimate
    assert integrator.newton_tolerance(model) == pytest.approx(2.0 * estimate)
    # case 4 (only the coupler flexible, aluminium) keeps the previous 1e-7
    case4 = build_fourbar(integrator.simulation_mechanism(load_mechanism("case4")), 0.0, 8, copies=2)
    assert integrator.newton_tolerance(case4) == integrator.NEWTON_TOLERANCE == 1e-7


def test_with_the_old_fixed_tolerance_the_steel_ramp_up_fails_and_says_so(steel, monkeypatch):
    # The cause, reproduced: a tolerance of 1e-7 N below the floor. The run must come back as
    # failed, with the Newton residual and where, and without a bounded / small verdict.
    monkeypatch.setattr(integrator, "ROUNDOFF_MARGIN", 0.0)
    point = validity_point(
        steel, 5.0, steps_per_revolution=512, revolutions=3, ramp_revolutions=1.0, settle_revolutions=0.0
    )
    assert point.failed and point.verdict == "failed"
    assert point.bounded is None and point.small is None
    assert point.status.startswith("solver failure during ramp-up: Newton did not converge: residual ")
    assert "tolerance 1e-07 N at t = " in point.status
    record = point.as_dict()
    assert record["failed"] is True and record["bounded"] is None and record["small"] is None


def test_an_absurd_step_count_is_reported_as_failed_not_unbounded(steel):
    # 4 steps per revolution at 200 rad/s (h = 7.9 ms, 1.7 periods of the third mode): Newton
    # cannot follow; the point is failed with its reason, never "bounded: False".
    point = validity_point(
        steel, 200.0, steps_per_revolution=4, revolutions=3, ramp_revolutions=1.0, settle_revolutions=0.0
    )
    assert point.failed and point.status.startswith("solver failure")
    assert point.bounded is None and point.small is None
    assert point.as_dict()["verdict"] == "failed"
    assert point.steps_per_revolution == 4


def test_a_validity_point_cannot_mix_a_failure_with_a_verdict():
    fields = dict(
        speed=5.0,
        peak_deflection=0.0,
        peak_deflection_ratio=0.0,
        peak_compression_ratio=0.0,
        growth_per_revolution=float("nan"),
        growth_uncertainty=float("nan"),
        revolutions=0,
        steps_per_revolution=512,
        wall_time=0.0,
    )
    with pytest.raises(ValueError, match="no bounded / small verdict"):
        ValidityPoint(bounded=False, small=False, status="solver failure during ramp-up: x", **fields)
    with pytest.raises(ValueError, match="needs its bounded and small verdicts"):
        ValidityPoint(bounded=None, small=None, status="ok", **fields)
    assert ValidityPoint(bounded=None, small=None, status="solver failure in revolution 2: x", **fields).failed


def test_the_nominal_copy_alone_moves_as_it_does_beside_a_perturbed_copy():
    # The forced-response check reads only the nominal copy's deflection, so it runs that copy
    # alone (RunSettings.disturbance = False, half the work). The two copies of a Benettin run
    # share no coupling, only Newton's stopping rule on their joint residual: the peaks agree to
    # Newton's tolerance (measured 1.3e-10 relative on this coarse mesh, 8e-9 at 8 elements per link);
    # held to 1e-6. Without a disturbance there is no growth (NaN), and no linear-stability run.
    from dataclasses import replace

    from compare.crosscheck import forced_settings
    from exudyn_models.settings import RunSettings

    case1 = load_mechanism("case1")
    alone = forced_settings(2e-4, elements_per_link=2, revolutions=2, ramp_revolutions=1.0, settle_revolutions=0.5)
    assert not alone.disturbance
    single, pair = (validity_point(case1, 12.5, s) for s in (alone, replace(alone, disturbance=True)))
    assert single.status == pair.status == "ok" and single.bounded and pair.bounded
    assert math.isnan(single.growth_per_revolution) and math.isfinite(pair.growth_per_revolution)
    assert single.revolutions == pair.revolutions == 2
    for name, peak in pair.peak_deflection_by_link.items():
        assert single.peak_deflection_by_link[name] == pytest.approx(peak, rel=1e-6)
        assert single.peak_deflection_by_link[name] > 1e-5  # a real deflection (0.15 mm)
    with pytest.raises(ValueError, match="disturbance = False: the linear-stability model"):
        RunSettings(disturbance=False)
    with pytest.raises(ValueError, match="revolutions = 12 and max_revolutions = 40 must be equal"):
        RunSettings(linear_stability=False, disturbance=False)
    assert "disturbance" not in RunSettings().key_fields() and "disturbance" in alone.key_fields()
