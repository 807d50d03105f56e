"""The modal damping ratio and the damping that suppresses each unstable range
(docs/formulation.md section 22): the damped oscillator and the damped Mathieu equation in closed
form, the thresholds against the damped Floquet scan of the same ranges, the command line."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from compare.cli import main
from compare.report.sections.damping import damped_mathieu
from fem_core.assembly import ReducedSystem
from fem_core.errors import FourbarInputError
from fem_core.mechanism import load_mechanism
from fem_core.settings import PAPER
from fem_core.stability import Floquet, PeriodicSystem
from fem_core.stability.analysis import stability_analysis
from fem_core.stability.damping import (
    SuppressionSettings,
    damped_analysis,
    suppression_thresholds,
    surviving_ranges,
)

STEEL = Path(__file__).parent / "data" / "steel.toml"


def run(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's refusals
        rc = exc.code
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def test_damping_ratio_decays_a_constant_oscillator_as_its_closed_form():
    # f'' + (2 zeta w0 / W) f' + (w0 / W)^2 f = 0 over phi in [0, 2 pi] (x'' + 2 zeta w0 x' + w0^2 x = 0
    # with phi = W t): multipliers exp(2 pi (-zeta +- i sqrt(1 - zeta^2)) w0 / W); one zeta per speed in
    # one call. Tolerance 1e-9: the adaptive integration's rtol is 1e-10.
    n, w0 = 32, 3.0
    system = PeriodicSystem(np.full(n, w0**2), np.zeros(n), np.zeros(n))
    speeds, zeta = np.array([1.0, 2.0, 5.0]), np.array([0.0, 0.01, 0.3])
    mult = Floquet().multipliers(system, speeds, damping_ratio=zeta)
    modulus = np.exp(-2.0 * np.pi * zeta * w0 / speeds)
    phase = np.abs(np.angle(np.exp(2j * np.pi * np.sqrt(1.0 - zeta**2) * w0 / speeds)))
    np.testing.assert_allclose(np.abs(mult), np.column_stack([modulus, modulus]), rtol=1e-9)
    np.testing.assert_allclose(np.abs(np.angle(mult)), np.column_stack([phase, phase]), atol=1e-8)


def test_damped_mathieu_first_tongue_needs_zeta_of_mu_over_two():
    # x'' + 2 zeta w0 x' + w0^2 (1 + 2 mu cos W t) x = 0 with modal damping 2 zeta w0 sqrt(1 + 2 mu cos W t):
    # to first order in mu the first tongue (W near 2 w0) grows at mu w0 / 2 per unit time at its centre,
    # and damping takes zeta w0 (the modulation of the damping enters only in quadrature, at relative
    # order mu^2), so zeta_min = mu / 2 (1 + O(mu^2)). The tongue's bounds come from scipy's Mathieu
    # characteristic values. Measured relative errors +0.143 % (mu = 0.1) and +0.035 % (mu = 0.05), a
    # coefficient 0.14 of mu^2: asserted within mu^2 (coefficient 1) and falling four-fold (3.5 to 4.5)
    # when mu halves, which is what second order means; the tongue's centre is W = 2 w0 + O(mu^2).
    settings = SuppressionSettings(rtol=1e-7, refine_rounds=12)
    errors = []
    for mu in (0.1, 0.05):
        system, tongue = damped_mathieu(mu)
        (threshold,) = suppression_thresholds(system, [tongue], settings=settings)
        errors.append(threshold.damping_ratio / (0.5 * mu) - 1.0)
        assert abs(errors[-1]) <= mu**2
        assert threshold.speed == pytest.approx(2.0, abs=mu**2)
        assert tongue[0] < threshold.speed < tongue[1]
    assert 3.5 < errors[0] / errors[1] < 4.5


def test_modal_damping_needs_positive_frequencies_and_a_ratio_below_one():
    n = 16
    buckled = PeriodicSystem(np.full(n, -1.0), np.zeros(n), np.zeros(n))
    with pytest.raises(FourbarInputError, match="positive natural frequencies"):
        Floquet().multipliers(buckled, [1.0], damping_ratio=0.01)
    fine = PeriodicSystem(np.ones(n), np.zeros(n), np.zeros(n))
    for bad in (1.0, -0.01, float("nan")):
        with pytest.raises(FourbarInputError, match="damping_ratio = "):
            Floquet().multipliers(fine, [1.0], damping_ratio=bad)


@pytest.fixture(scope="module")
def steel_window():
    return stability_analysis(ReducedSystem(load_mechanism(STEEL)), PAPER, speed_range=(225.0, 336.0))


def test_thresholds_agree_with_the_damped_scan_of_each_range(steel_window):
    # Second method: the damped Floquet scan of the whole window (0.05 % of speed, edges bisected to
    # 1e-6) at 5 % below and above a range's threshold finds a surviving part of that range below and
    # none above (the surviving width falls like the square root of the margin: about 0.2 of the range
    # at 5 %, several grid cells). At 1 % the scan's survivors are the ranges whose threshold is above
    # 1 %. Measured: 2pi range 226.23-230.59 rad/s 1.042 %, combination band 332.74-334.01 0.5006 %.
    ranges = steel_window.unstable_ranges
    thresholds = suppression_thresholds(steel_window.system, ranges)
    by_lower = {round(iv.lower, 1): (iv, th) for iv, th in zip(ranges, thresholds, strict=True)}
    for key, expected in ((226.2, 0.01042), (332.7, 0.005006)):
        iv, th = by_lower[key]
        assert th.damping_ratio == pytest.approx(expected, rel=2e-3)
        for factor, survives in ((0.95, True), (1.05, False)):
            damped = damped_analysis(steel_window, factor * th.damping_ratio)
            parts = next(s.parts for s in surviving_ranges(steel_window, damped)[0] if s.range is iv)
            assert bool(parts) == survives, (key, factor, parts)
            if parts:
                assert iv.lower < parts[0].lower < th.speed < parts[-1].upper < iv.upper
    damped = damped_analysis(steel_window, 0.01)
    surviving, destabilised = surviving_ranges(steel_window, damped)
    assert [s.survives for s in surviving] == [th.survives(0.01) for th in thresholds]
    assert not destabilised


def test_critical_speeds_suppression_and_damping_ratio_on_the_command_line(capsys, tmp_path):
    csv_path = tmp_path / "ranges.csv"
    rc, out, _ = run(
        [
            "critical-speeds",
            str(STEEL),
            "--speed-range",
            "326:336",
            "--paper",
            "--check-modes",
            "0",
            "--suppression",
            "--damping-ratio",
            "0.004",
            "--json",
            "--csv",
            str(csv_path),
        ],
        capsys,
    )
    assert rc == 0
    data = json.loads(out)
    # issue 20, item 1: the CSV has the surviving (damped) parts of each range, as the JSON
    rows = [r for r in csv.DictReader(line for line in csv_path.open() if not line.startswith("#"))]
    damped = {e["lower_rad_s"]: e["surviving"] for e in data["damped"]["ranges"]}
    unstable = [r for r in rows if r["state"] == "unstable"]
    assert unstable and "surviving_damped_rad_s" in rows[0]
    for row in unstable:
        # the CSV writes the range's lower bound to 10 digits: match it to the JSON's
        expected = next(v for k, v in damped.items() if k == pytest.approx(float(row["lower_rad_s"]), rel=1e-9))
        text = "; ".join(f"{p['lower_rad_s']:.6g}-{p['upper_rad_s']:.6g}" for p in expected)
        assert row["surviving_damped_rad_s"] == text
    (band,) = [r for r in data["unstable_ranges"] if r["type"] == "combination"]
    assert band["suppression_damping_ratio"] == pytest.approx(0.005006, rel=2e-3)
    (entry,) = [r for r in data["damped"]["ranges"] if r["lower_rad_s"] == band["lower_rad_s"]]
    (part,) = entry["surviving"]
    assert band["lower_rad_s"] < part["lower_rad_s"] < band["suppression_speed_rad_s"] < part["upper_rad_s"]
    assert part["lower_period"] == part["upper_period"] == "damped"
    # at the threshold and its speed the damped growth is zero (dg/dzeta = 2 pi w1 / w2, about 9 per rev)
    rc, out, _ = run(
        [
            "growth",
            str(STEEL),
            "--speeds",
            str(band["suppression_speed_rad_s"]),
            "--damping-ratio",
            str(band["suppression_damping_ratio"]),
            "--paper",
            "--check-modes",
            "0",
            "--json",
        ],
        capsys,
    )
    assert rc == 0 and abs(json.loads(out)["growth_per_revolution"][0]) < 1e-4


@pytest.mark.parametrize(
    "argv, message",
    [
        (["growth", "case4", "--speeds", "95", "--damping-ratio", "1"], "damping-ratio = 1.0: must be below 1"),
        (
            ["growth", "case4", "--speeds", "95", "--damping-ratio", "-0.01"],
            "damping-ratio = -0.01: must be at least 0",
        ),
        (["growth", "case4", "--speeds", "95", "--damping-ratio", "nan"], "damping-ratio = 'nan': must be finite"),
        (["critical-speeds", "case4", "--damping-ratio", "x"], "damping-ratio = 'x': must be a number"),
        (
            ["growth", "case4", "--speeds", "95", "--damping-ratio", "0.01", "--damping", "1e-4"],
            "--damping 0.0001: not used with --damping-ratio",
        ),
        (["chart", "case2", "--damping-ratio", "0.01"], "unrecognized arguments: --damping-ratio"),
    ],
)
def test_bad_damping_ratio_is_one_error_line(argv, message, capsys):
    rc, _, err = run(argv, capsys)
    assert rc == 2 and message in err and "Traceback" not in err
