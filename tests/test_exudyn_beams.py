"""The referee's second beam (issue 21): Exudyn's geometrically exact beam
(``ObjectBeamGeometricallyExact2D``, shear and rotary inertia) against fem_core's Timoshenko
element on the thick-link case, and against the ANCF cable where shear does not matter."""

import math

import numpy as np
import pytest

from compare.cli.args import BEAMS as CLI_BEAMS
from exudyn_models.beams import BEAMS
from exudyn_models.frequencies import exudyn_frequencies
from exudyn_models.growth import run_growth
from exudyn_models.multipliers import exudyn_multipliers
from exudyn_models.settings import RunSettings
from exudyn_models.validity import validity_point
from fem_core.assembly import ReducedSystem
from fem_core.eigen import natural_frequencies
from fem_core.mechanism import load_mechanism

THICK = load_mechanism("thick-crank-rocker")


def fem_core_hz(element, mesh=(8, 16, 16)):
    system = ReducedSystem(THICK.with_mesh(mesh), element)
    return natural_frequencies(system, [0.0], 5, method="dense")[0][0] / (2.0 * np.pi)


def test_the_thick_case_agrees_across_engines_with_and_without_shear():
    # converged meshes (fem_core 8/16/16; Exudyn 16 elements per link): measured at most 1.2e-5
    # apart (Timoshenko / geometrically exact and paper element / ANCF), against 1e-3 asked
    timoshenko, paper_element = fem_core_hz("timoshenko"), fem_core_hz("yu-cleghorn-3node")
    exact_beam = exudyn_frequencies(THICK, [0.0], 5, 16, "geometrically-exact")[0]
    ancf = exudyn_frequencies(THICK, [0.0], 5, 16, "ancf")[0]
    assert exact_beam == pytest.approx(timoshenko, rel=1e-4)
    assert ancf == pytest.approx(paper_element, rel=1e-4)
    # the shear effect, 0.8 % (mode 1) to 5.2 % (mode 5), measured on each side: equal to 2e-5
    effect_fem_core = 1.0 - timoshenko / paper_element
    effect_exudyn = 1.0 - exact_beam / ancf
    assert np.all((effect_fem_core > 0.007) & (effect_fem_core < 0.06))
    assert effect_exudyn == pytest.approx(effect_fem_core, abs=1e-4)


def test_the_quadratic_geometrically_exact_beam_converges_at_fourth_order():
    rows = [exudyn_frequencies(THICK, [0.0], 3, n, "geometrically-exact")[0] for n in (4, 8, 16)]
    ratio = (rows[0] - rows[1]) / (rows[1] - rows[2])
    assert np.all(ratio > 12.0)  # 2^4 = 16 (measured 15-16)


def test_growth_multipliers_and_the_full_model_run_on_the_geometrically_exact_beam():
    # case 1's links are slender (h / L 1/60 to 1/100): shear moves nothing the runs resolve, so
    # the two beams agree; at 195.7 rad/s Exudyn's ANCF growth is 2.798 per revolution and the
    # geometrically exact 2.801 (87.245 against 87.237 /s, full default runs). Short runs here:
    # 6 revolutions after a transient of 3, no convergence study (measured 2.8175 and 2.8163);
    # 2 % tolerance, the short run's distance from the full one being 0.6 %.
    case1 = load_mechanism("case1")
    short = RunSettings(revolutions=6, max_revolutions=6, transient=3)
    ancf = run_growth(case1, 195.7, short)
    exact_beam = run_growth(case1, 195.7, short, beam="geometrically-exact")
    assert not exact_beam.failed and exact_beam.growth_per_revolution == pytest.approx(2.80, rel=0.02)
    assert exact_beam.growth_per_revolution == pytest.approx(ancf.growth_per_revolution, rel=0.02)
    multipliers = exudyn_multipliers(
        case1, 195.7, revolutions=2, max_revolutions=2, check_convergence=False, beam="geometrically-exact"
    )
    assert multipliers.max_multiplier == pytest.approx(math.exp(2.80), rel=0.03)  # measured 16.69 (2 revolutions)
    # the full model at 5 rad/s bends like quasi-static beams (the ANCF test's closed form,
    # 1.1386e-5 m, tests/test_exudyn_full_model.py; measured 1.13896e-5 against ANCF's 1.13859e-5)
    steel = load_mechanism("steel-crank-rocker")
    point = validity_point(
        steel,
        5.0,
        steps_per_revolution=512,
        revolutions=3,
        ramp_revolutions=1.0,
        settle_revolutions=0.0,
        beam="geometrically-exact",
    )
    assert point.status == "ok" and point.bounded is True
    assert point.peak_deflection == pytest.approx(1.1386e-5, rel=1e-2)


def test_the_beam_is_part_of_a_task_key_only_when_it_is_not_the_default():
    # the keys of ANCF runs are those they had before the beam could be chosen
    assert "beam" not in RunSettings().key_fields()
    assert RunSettings(beam="geometrically-exact").key_fields()["beam"] == "geometrically-exact"
    with pytest.raises(Exception, match="beam = 'timoshenko'"):
        RunSettings(beam="timoshenko")


def test_the_command_line_offers_exudyn_s_beams():
    assert CLI_BEAMS == tuple(BEAMS)
