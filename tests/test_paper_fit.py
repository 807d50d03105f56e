"""The force-analysis-scale knob and the fit of Table 7 (docs/formulation.md section 20)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from compare.cli import main
from compare.paper_fit import (
    STANDARD_GRAVITY,
    ScaleStudy,
    UnstableRange,
    fit_scale,
    match_table7,
    paper_rule_ranges,
)
from fem_core.assembly import ReducedSystem
from fem_core.eigen import eigen_sweep
from fem_core.forces import force_analysis
from fem_core.fourier import sample_angles
from fem_core.mechanism import load_mechanism
from fem_core.modal import modal_model, reduced_motion_matrices
from fem_core.stability.diagnostics import axial_force_margin
from fem_core.stability.results import CriticalSpeeds


@pytest.fixture(scope="module")
def case4():
    mech = load_mechanism("case4")
    system = ReducedSystem(mech)
    return system, eigen_sweep(system, 256, 2)


@pytest.fixture(scope="module")
def study():
    return ScaleStudy(load_mechanism("case4"))


def test_scale_one_is_exactly_the_physics(case4):
    # Multiplying by 1.0 is exact in floating point: the knob at its default must leave every
    # coefficient bit-identical (no tolerance), in the modal route and in the nodal route.
    system, sweep = case4
    base = modal_model(system, 2, 256, sweep=sweep)
    for s in (1.0, (1.0, 1.0)):
        knob = modal_model(system, 2, 256, sweep=sweep, force_analysis_scale=s)
        assert np.array_equal(knob.p, base.p) and np.array_equal(knob.c, base.c)
    phi = np.linspace(0.0, 2.0 * np.pi, 7)
    g0, k0 = reduced_motion_matrices(system, phi)
    g1, k1 = reduced_motion_matrices(system, phi, 1.0, 1.0)
    assert np.array_equal(g0, g1) and np.array_equal(k0, k1)


def test_knob_scales_only_the_force_analysis_parts(case4):
    # Kbar = S_P Pbar_o K_d0 + S_a abar_ox K_d1 - (centrifugal, mass, gyroscopic terms): P of
    # eq. (32) is affine in each scale, C does not depend on them. Round-off only: 1e-12.
    system, sweep = case4

    def p(s):
        return modal_model(system, 2, 256, sweep=sweep, force_analysis_scale=s).p

    p00, p10, p01 = p((0.0, 0.0)), p((1.0, 0.0)), p((0.0, 1.0))
    scale = np.max(np.abs(p00))
    assert np.max(np.abs(p((0.3, 0.7)) - (p00 + 0.3 * (p10 - p00) + 0.7 * (p01 - p00)))) < 1e-12 * scale
    # the joint-force part is not zero (case 4's coupler is compressed), and differs from the acceleration part
    assert np.max(np.abs(p10 - p00)) > 1e-3 * scale
    assert np.max(np.abs(p10 - p01)) > 1e-3 * scale
    c_half = modal_model(system, 2, 256, sweep=sweep, force_analysis_scale=0.5).c
    assert np.array_equal(c_half, modal_model(system, 2, 256, sweep=sweep).c)


def test_study_reproduces_the_direct_model(study):
    # ScaleStudy combines three modal models affinely; it must equal a direct evaluation.
    direct = modal_model(study.system, 2, 1024, force_analysis_scale=0.2)
    assert np.max(np.abs(study.periodic(0.2).p - direct.p)) < 1e-12 * np.max(np.abs(direct.p))


def test_table7_at_one_over_g_against_the_issues_patch(study):
    # The issue measured these with a throwaway patch of the 2-mode model at S = 1/9.81 (3
    # decimals printed): an independent implementation of the same knob. Tolerance: the rounding.
    ranges = study.ranges(1.0 / 9.81, "paper")
    expected = [(36.686, 36.702), (45.718, 45.784), (60.474, 60.859), (89.057, 89.985), (465.429, None)]
    for lo, hi in expected:
        best = min(ranges, key=lambda r: abs(r.lower - lo))
        # printed to 3 decimals; the top bound (465) differs by 5e-6 relative: 1e-5 relative
        assert best.lower == pytest.approx(lo, abs=1.5e-3, rel=1e-5)
        if hi is None:
            assert best.upper is None
        else:
            assert best.upper == pytest.approx(hi, abs=1.5e-3, rel=1e-5)


def test_paper_rule_pairs_bounds_of_each_period():
    crit = CriticalSpeeds(
        period_2pi=np.array([10.0, 11.0, 30.0, 31.0]),
        period_4pi=np.array([20.0, 22.0, 40.0]),
        orders_2pi=np.array([4, 4, 2, 2]),
        orders_4pi=np.array([3, 3, 1]),
    )
    got = [(r.lower, r.upper, r.lower_period) for r in paper_rule_ranges(crit, window=(5.0, 100.0))]
    assert got == [(10.0, 11.0, "2pi"), (20.0, 22.0, "4pi"), (30.0, 31.0, "2pi"), (40.0, None, "4pi")]


def test_match_is_one_to_one_and_residuals_are_log_ratios():
    t7 = [(465.448, None), (146.228, 202.679), (87.2, 91.706), (60.271, 60.988), (45.705, 45.791), (36.693, 36.706)]
    exact = [UnstableRange(lo, hi, "2pi", None if hi is None else "2pi", 1, None) for lo, hi in t7]
    shifted = [UnstableRange(r.lower * 1.01, r.upper and r.upper * 1.01, "2pi", "2pi", 1, 1) for r in exact]
    assert match_table7(exact).rss == pytest.approx(0.0, abs=1e-24)
    m = match_table7(shifted + exact[:1])
    assert np.allclose(m.residuals[1:], np.log(1.01)) and m.residuals[0] == pytest.approx(0.0, abs=1e-15)


def test_fit_prefers_a_weak_force_analysis(study):
    # A regression of the fit on a coarse grid: the paper's rule puts S near 0.13 (full grid:
    # 0.1279, interval 0.119-0.140) with an rms residual of about 1.4 %, while S = 1 is 19 % off.
    fit = fit_scale(study, "paper", np.geomspace(0.05, 1.0, 15))
    assert 0.11 < fit.scale < 0.15
    assert fit.interval[0] <= fit.scale <= fit.interval[1]
    assert np.sqrt(fit.rss / 11) < 0.03
    assert np.sqrt(study.match(1.0, "paper").rss / 11) > 0.10
    assert fit.contains_one_over_g == (fit.interval[0] <= 1 / STANDARD_GRAVITY <= fit.interval[1])


def test_sine_mode_weighted_compression_against_closed_form():
    # N(x) = a + b x + c x^2 per w2^2; int_0^L N cos^2(pi x / L) dx / (L / 2) in closed form:
    # a + b L / 2 + c L^2 (1/3 + 1/(2 pi^2)). Case 4's numbers of the issue: 64.0 and 85.5 rad/s.
    mech = load_mechanism("case4")
    link = mech.coupler
    fa = force_analysis(mech, sample_angles(1024))
    rho_a = link.mass_per_length
    a, b, c = (
        fa.axial_force["coupler"],
        rho_a * fa.axial_acceleration["coupler"],
        -0.5 * rho_a * fa.rates["coupler"] ** 2,
    )
    length = link.length
    exact = -(a + b * length / 2 + c * length**2 * (1.0 / 3.0 + 1.0 / (2.0 * np.pi**2)))
    weighted = axial_force_margin(mech, "coupler", measure="first-sine-mode")
    assert weighted.peak_compression_per_w2 == pytest.approx(exact.max(), rel=1e-6)
    assert weighted.euler_speed == pytest.approx(85.5, abs=0.05)
    assert axial_force_margin(mech, "coupler").euler_speed == pytest.approx(64.0, abs=0.05)


def test_cli_knob_reaches_the_analysis(capsys):
    code = main(["critical-speeds", "case4", "--force-analysis-scale", "0.10194", "--speed-range", "460:470", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["settings"]["force_analysis_scale"] == [0.10194, 0.10194]
    # at S = 1/9.81 the 4 pi critical speed of the unbounded top range sits at 465.43 (the issue's 465.429)
    assert any(abs(w - 465.43) < 0.01 for w in out["critical_speeds_rad_s"]["4pi"])


def test_cli_knob_reaches_the_forced_response(capsys):
    # `response --modes M` built its model without --force-analysis-scale (issue 19 found it: the
    # peaks were those of S = 1); they are now those of the modal model built with S
    from fem_core.assembly import ReducedSystem
    from fem_core.mechanism import load_mechanism
    from fem_core.response import forced_response, response_model
    from fem_core.settings import ModelSettings

    code = main(["response", "case1", "--modes", "2", "--speeds", "100", "--force-analysis-scale", "2", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["settings"]["force_analysis_scale"] == [2.0, 2.0]  # the output says which model it is
    model = response_model(ReducedSystem(load_mechanism("case1")), ModelSettings(modes=2, force_analysis_scale=2.0))
    direct = forced_response(model, [100.0]).links["coupler"].deflection
    unscaled = forced_response(response_model(ReducedSystem(load_mechanism("case1"))), [100.0])
    # the same computation through the command line: equal to round-off (1e-9 is far above it)
    assert out["links"]["coupler"]["peak_deflection_m"] == pytest.approx(direct.tolist(), rel=1e-9)
    # and S matters here: 0.110 m against 0.052 m at S = 1
    assert direct[0] > 2.0 * unscaled.links["coupler"].deflection[0]


@pytest.mark.parametrize(
    "argv",
    [
        ["critical-speeds", "case4", "--force-analysis-scale", "-1"],
        ["critical-speeds", "case4", "--force-analysis-scale", "nan"],
        ["growth", "case4", "--speeds", "100", "--method", "exudyn", "--force-analysis-scale", "0.5"],
    ],
)
def test_cli_refuses_bad_scales(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own type check exits with 2
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert "force-analysis-scale" in err and "Traceback" not in err


def test_growth_and_chart_report_the_knob_as_the_models_pair(capsys, tmp_path):
    # critical-speeds and response report (S_P, S_a) as the model's pair; growth and chart wrote
    # the option's number (a trial of issue 19 found the mismatch). Growth's multipliers are those
    # of the model built with S directly (the same computation: 1e-9 is far above round-off).
    from fem_core.assembly import ReducedSystem
    from fem_core.mechanism import load_mechanism
    from fem_core.settings import ModelSettings
    from fem_core.stability import Floquet, PeriodicSystem

    argv = ["growth", "case4", "--speeds", "100", "--modes", "2", "--check-modes", "0"]
    assert main([*argv, "--force-analysis-scale", "0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["force_analysis_scale"] == [0.5, 0.5]
    system = ReducedSystem(load_mechanism("case4"))

    def multipliers(scale):
        modal = ModelSettings(modes=2, force_analysis_scale=scale).build(system)
        periodic = PeriodicSystem.from_modal(modal, out["model"]["coef_harmonics"])
        return np.sort_complex(Floquet().stability(periodic, [100.0]).multipliers[0])

    given = np.sort_complex(np.array([complex(*m) for m in out["multipliers"][0]]))
    np.testing.assert_allclose(given, multipliers(0.5), rtol=0, atol=1e-9)
    assert np.max(np.abs(given - multipliers(1.0))) > 1e-3  # the knob moved them (stable: on the circle)
    chart = ["chart", "case2", "--e-steps", "2", "--speed-range", "100:110", "--out", str(tmp_path), "--json"]
    assert main([*chart, "--force-analysis-scale", "0.5"]) == 0
    assert json.loads(capsys.readouterr().out)["force_analysis_scale"] == [0.5, 0.5]
