"""The modal check: every verdict of critical-speeds and growth checked against 10 modes (N1 = 64),
on a mechanism where 2 modes miss unstable ranges (case 1 at 114.7 and 195.7 rad/s grow by 0.854
and 2.79 per revolution with 10 modes; Exudyn: 0.8545 and 2.798)."""

import json

import numpy as np
import pytest

from compare.cli import main
from fem_core.assembly import ReducedSystem
from fem_core.mechanism import load_mechanism
from fem_core.stability import Floquet
from fem_core.stability.analysis import stability_analysis
from fem_core.stability.convergence import modal_check, reference_model


def run(argv, capsys):
    rc = main(argv)
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


@pytest.fixture(scope="module")
def case1_check():
    analysis = stability_analysis(ReducedSystem(load_mechanism("case1")), speed_range=(100.0, 200.0))
    return analysis, modal_check(analysis)


def _band_at(check, speed):
    return next((b for b in check.bands if b.lower <= speed <= b.upper), None)


def test_the_check_finds_what_two_modes_miss_in_case1(case1_check):
    analysis, check = case1_check
    # 2 modes: both speeds in stable gaps
    for w in (114.7, 195.7):
        iv = next(iv for iv in analysis.intervals if iv.lower <= w < (iv.upper or np.inf))
        assert not iv.unstable
    assert not check.holds and check.check_modes == 10 and check.check_coef_harmonics == 64
    for w, growth in ((114.7, 0.854), (195.7, 2.79)):
        band = _band_at(check, w)
        assert band is not None and band.change == "appears"
        # the band's peak on the 0.2 % grid, at least the growth at the speed itself (grid
        # spacing 0.2 %: the peak is within a cell of the tongue's top)
        assert band.peak_growth >= 0.95 * growth


def test_the_checks_grid_growth_is_the_adaptive_reference_growth(case1_check):
    # The grid integrates with a fixed step count; at an unstable grid speed its growth agrees
    # with the adaptive integration of the same model (rtol 1e-10): measured 1.1e-11 relative at
    # 114.89 rad/s and 4.0e-11 at 197.81 (the step's error is below the adaptation's tolerance
    # there); 1e-8 is 250 times that.
    analysis, check = case1_check
    band = _band_at(check, 114.7)
    periodic, modes, _ = reference_model(analysis.modal)
    adaptive = Floquet().stability(periodic, [band.peak_speed]).growth_per_revolution[0]
    assert modes == 10 and band.peak_growth == pytest.approx(adaptive, rel=1e-8)


def test_critical_speeds_says_that_two_modes_are_not_enough(capsys):
    rc, text, err = run(["critical-speeds", "case1", "--speed-range", "100:200"], capsys)
    assert rc == 0
    line = next(x for x in text.splitlines() if x.startswith("modal check: 10 modes (N1 = 64) against this 2-mode"))
    assert "The verdicts change" in line and "use --modes 10 --coef-harmonics 64" in line
    assert "112.8-116.7" in line and "193.5-197.8" in line
    assert "warning: 2 modes are not enough here" in err
    rc, out, _ = run(["critical-speeds", "case1", "--speed-range", "100:200", "--json"], capsys)
    data = json.loads(out)["modal_check"]
    assert data["holds"] is False and data["speeds_checked"] == 347
    assert any(b["lower_rad_s"] <= 114.7 <= b["upper_rad_s"] and b["change"] == "appears" for b in data["bands"])


def test_growth_names_the_speeds_that_more_modes_change(capsys):
    rc, text, err = run(["growth", "case1", "--speeds", "114.7", "150", "195.7", "--json"], capsys)
    check = json.loads(text)["modal_check"]
    assert rc == 0 and check["changed_speeds_rad_s"] == [114.7, 195.7] and check["stable"] == [False, False, False]
    np.testing.assert_allclose(check["growth_per_revolution"][0], 0.854, atol=5e-4)
    np.testing.assert_allclose(check["growth_per_revolution"][2], 2.79, atol=5e-3)
    rc, text, err = run(["growth", "case1", "--speeds", "114.7", "--modes", "10", "--coef-harmonics", "64"], capsys)
    assert "modal check" not in text  # 10 modes already: nothing to check against


def test_a_check_that_holds_says_so_and_one_that_cannot_run_says_why(capsys):
    # The steel crank-rocker at 90 and 100 rad/s: stable with 2 and with 10 modes.
    rc, text, _ = run(["growth", "steel-crank-rocker", "--speeds", "90", "100"], capsys)
    assert rc == 0 and "every verdict and growth rate holds" in text
    # 40 rad/s is below the lowest speed the 10-mode reference resolves (76.9 rad/s): not checked,
    # and not reported as holding
    rc, text, _ = run(["growth", "steel-crank-rocker", "--speeds", "40", "--json"], capsys)
    check = json.loads(text)["modal_check"]
    assert check["checked"] is False and "not resolved by the 10-mode reference" in check["notes"][0]


def test_the_check_is_refused_where_it_does_nothing(capsys):
    rc, _, err = run(["growth", "case1", "--speeds", "120", "--method", "floquet-nodal", "--check-modes", "4"], capsys)
    assert rc == 2 and "--check-modes" in err
