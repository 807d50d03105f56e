"""`fourbar report --quick` end to end (about three minutes on two cores): every file it refers
to exists, every check passes, and the numbers in the summary are the ones computed."""

import contextlib
import io
import json
import re

import pytest

from compare.cli import main

PRINTED = {}  # what the report printed on stdout


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        rc = main(["report", "--quick", "--out", str(out), "--workers", "2", "--json"])
    PRINTED["report --json"] = printed.getvalue()
    return rc, out


def test_report_json_prints_the_summary_it_wrote(quick_report):
    _, out = quick_report
    printed = PRINTED["report --json"]
    assert printed.count("\n") == 1
    assert json.loads(printed) == json.loads((out / "summary.json").read_text())


def test_quick_report_scans_every_interval_and_lists_combination_bands(quick_report):
    _, out = quick_report
    text = (out / "report.md").read_text()
    assert "every interval scanned by Floquet at 0.05 % of speed" in text
    header = (out / "critical_speeds_case3.csv").read_text().splitlines()[0].split(",")
    assert {"state", "type", "max_multiplier_scanned", "peak_speed_rad_s"} <= set(header)


def test_quick_report_runs_and_every_check_passes(quick_report):
    rc, out = quick_report
    summary = json.loads((out / "summary.json").read_text())
    failed = [c for c in summary["checks"] if c["passed"] is False]
    assert rc == 0 and not failed, failed
    names = " ".join(c["name"] for c in summary["checks"])
    for topic in ("Table 3", "Table 4", "Table 5", "Table 7", "Exudyn growth", "Material damping", "Full model"):
        assert topic in names
    # the explained differences from the paper are reported, not hidden
    assert any(c["status"].startswith("differs from the paper") for c in summary["checks"])


def test_quick_report_refers_only_to_files_it_wrote(quick_report):
    _, out = quick_report
    text = (out / "report.md").read_text()
    for name in re.findall(r"\]\(([^)]+\.png)\)", text) + re.findall(r"`([\w.]+\.(?:csv|json))`", text):
        assert (out / name).exists(), name
    for fig in ("fig5_case1.png", "fig6_case2_chart.png", "fig7_case3_modes.png", "growth_case4.png"):
        assert (out / fig).stat().st_size > 10_000


def test_quick_report_growth_table_agrees_with_its_summary(quick_report):
    _, out = quick_report
    lines = (out / "growth_crosscheck.csv").read_text().splitlines()
    rows = lines[1:]
    assert lines[0].split(",")[8:13] == [
        "exudyn_verdict",
        "reference_verdict",
        "verdict_check",
        "converged",
        "difference_pct",
    ]
    # --quick: a growth run at the widest of case 4's 2 chosen unstable ranges; its other speeds,
    # and all of cases 1 and 3, are judged by the multiplier runs alone (the next test)
    assert len(rows) == 1 and all(r.startswith("case4,") and ",unstable range," in r for r in rows)
    for r in rows:
        fields = r.split(",")
        assert fields[8] == fields[9]  # Exudyn's verdict, fem_core reference's verdict
        assert fields[10] == "agree"
        if fields[12]:  # difference in %, where the reference multiplier exceeds 1.1
            # The report's goal for users is 15 %; what the physics supports is tighter: the
            # ANCF and paper elements differ by 0.03 % in frequency, and the converged runs
            # agree within 0.1 % (case 4) to 3.4 % (case 1, flexible clamped crank, whose
            # weakly damped higher modes the generalized-alpha integrator damps). 5 % here.
            assert abs(float(fields[12])) <= 5.0


def test_quick_report_judges_its_stable_speeds_by_multipliers_and_says_what_it_leaves_out(quick_report):
    # The stable speeds (one per case) get no 40-revolution growth run in --quick: Exudyn's
    # multipliers judge them, each within the resolution its step halving measures (measured
    # 1.0e-3, 1.2e-2 and 1.0e-3 per revolution for cases 1, 3 and 4; 0.05 would no longer tell a
    # weak tongue from none), and the two checks only a growth run makes there are information
    # rows saying so, not checks that cannot fail.
    _, out = quick_report
    lines = (out / "multipliers_crosscheck.csv").read_text().splitlines()
    header = lines[0].split(",")
    rows = [dict(zip(header, r.split(","), strict=True)) for r in lines[1:]]
    stable = [r for r in rows if r["chosen_from"] == "stable gap"]
    assert len(stable) == 3
    for r in stable:
        assert r["fem_core_state"] == r["exudyn_state"] == "stable" and r["type_check"] == "agree"
        assert abs(float(r["numerical_damping"])) <= float(r["resolution_per_rev"]) < 0.05
        assert r["growth_wall_time_s"] == ""  # no growth run there
    # of the 2 unstable speeds per case, only case 4's wider range has a growth run beside its
    # multiplier run
    unstable = [r for r in rows if r["chosen_from"] == "unstable range"]
    assert len(unstable) == 6 and all(r["type_check"] == "agree" for r in unstable)
    assert [r["case"] for r in unstable if r["growth_wall_time_s"] != ""] == ["case4"]
    summary = json.loads((out / "summary.json").read_text())
    rows = {c["name"]: c for c in summary["checks"]}
    straight = rows["Linear-stability mode keeps the nominal straight at stable speeds"]
    assert straight["passed"] is None and straight["measured"].startswith("not measured: no growth runs")
    text = (out / "report.md").read_text()
    assert "`--quick` leaves out what the default profile computes:" in text
    assert "growth runs at all but the widest 1 of each case's chosen unstable ranges" in text
    assert "Exudyn's growth runs for case1, case3 (the growth table has case4)" in text


def test_report_rejects_an_unknown_case(capsys):
    rc = main(["report", "--quick", "--cases", "case1,case7"])
    assert rc == 2
    assert "case7" in capsys.readouterr().err


def test_quick_report_fits_the_force_analysis_scale(quick_report):
    # Section 7: the fit on the quick grid (25 scales) lands where the full grid does (0.1279, interval
    # 0.119-0.140; tests/test_paper_fit.py), within the grid's 19 % spacing before refinement.
    _, out = quick_report
    fit = json.loads((out / "paper_fit.json").read_text())
    assert 0.11 < fit["force_analysis_scale"] < 0.15
    lo, hi = fit["interval"]
    assert lo <= fit["force_analysis_scale"] <= hi
    assert len(fit["table7_residuals"]) == 6
    assert (out / "case3_prediction.csv").read_text().startswith("lower_rpm,upper_rpm")
    assert "## 7 What the paper computed" in (out / "report.md").read_text()
