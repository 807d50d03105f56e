"""The report package's structure, without a report run: the sections' order, typed rows that
write the CSV the positional code wrote, a writer that refuses instead of dropping or
overwriting, summary rows whose kind is explicit, and the size limits."""

import ast
import csv
import dataclasses
import io
import math
from pathlib import Path
from types import MethodType, SimpleNamespace

import numpy as np
import pytest

import compare.report as report_pkg
from compare.csv_cells import csv_cell
from compare.report.checks import Check
from compare.report.profile import PROFILES
from compare.report.rows import GrowthRow, Table3Row, ValidityRow
from compare.report.sections import SECTION_TITLES, SECTIONS
from compare.report.writer import ReportWriter, dumps
from exudyn_models.growth import RunSettings
from fem_core.mechanism import BUILTIN_CASES as BUILTIN

PACKAGE = Path(report_pkg.__file__).parent


def _old_csv_line(row: list) -> str:
    """The positional code's rule (``Report.write_csv`` before the package), for comparison."""
    buf = io.StringIO()
    csv.writer(buf).writerow(["" if v is None else (f"{v:.10g}" if isinstance(v, float) else v) for v in row])
    return buf.getvalue()


def test_sections_are_listed_in_the_report_order():
    assert SECTION_TITLES == (
        "1 Natural frequencies",
        "2 Mode shapes",
        "3 Critical running speeds",
        "4 Stability chart",
        "5 Exudyn cross-check",
        "6 Validity of the linear theory (full model)",
        "7 What the paper computed",
        "8 Damping: the unstable ranges that survive",
        "9 For the designer",
        "10 Thick links: shear deformation and rotary inertia",
    )
    assert [s.__name__.rsplit(".", 1)[1] for s in SECTIONS] == [
        "frequencies",
        "mode_shapes",
        "critical_speeds",
        "chart",
        "exudyn_crosscheck",
        "validity",
        "paper_computed",
        "damping",
        "designer",
        "thick_links",
    ]
    assert [s.NUMBER for s in SECTIONS] == ["1", "2", "3", "4", "5", "6", "7", "8", "9", "10"]
    assert all(s.TITLE.startswith(s.NUMBER + " ") for s in SECTIONS)


def test_markdown_follows_the_section_list_not_the_order_sections_were_written(tmp_path):
    w = ReportWriter(tmp_path, SECTION_TITLES)
    w.add(SECTION_TITLES[5], "six")
    w.add(SECTION_TITLES[0], "one a")
    w.add(SECTION_TITLES[0], "one b")
    w.add(SECTION_TITLES[4], "five")
    assert w.sections_markdown() == [
        "## 1 Natural frequencies",
        "",
        "one a\none b",
        "",
        "## 5 Exudyn cross-check",
        "",
        "five",
        "",
        "## 6 Validity of the linear theory (full model)",
        "",
        "six",
        "",
    ]


def test_a_typed_row_writes_the_csv_the_positional_code_wrote(tmp_path):
    values = ["case1", 12.5, None, 0.0123456789012, 1 / 3, True, None, np.float64(2.5e-7), "ok"]
    row = ValidityRow(*values)
    path = ReportWriter(tmp_path, SECTION_TITLES).write_csv("validity.csv", ValidityRow, [row])
    text = path.read_bytes().decode()
    header = "case,speed_rad_s,peak_deflection_m,peak_deflection_ratio,peak_compression_ratio,bounded,small,"
    header += "growth_per_revolution,status\r\n"
    line = "case1,12.5,,0.0123456789,0.3333333333,True,,2.5e-07,ok\r\n"
    assert text == header + line
    assert line == _old_csv_line(values)
    assert row.values() == values  # report.json keeps the positional list


def test_growth_row_keeps_the_old_header_and_positions():
    old_header = [
        "case",
        "speed_rad_s",
        "chosen_from",
        "fem_core_paper_setting",
        "fem_core_reference",
        "exudyn",
        "exudyn_uncertainty",
        "exudyn_spread",
        "exudyn_verdict",
        "reference_verdict",
        "verdict_check",
        "converged",
        "difference_pct",
        "peak_deflection_m",
        "status",
        "wall_time_s",
    ]
    assert GrowthRow.header() == old_header
    # the positions the old Markdown and tests/test_report.py read: 8, 9 verdicts, 10 check, 12 difference
    assert old_header.index("exudyn_verdict") == 8 and old_header.index("difference_pct") == 12
    assert Table3Row.header()[12] == "d_hermite_mesh2_pct"  # the old code's r[12]


def test_one_csv_cell_rule_for_the_report_and_the_command_line():
    # the report's rows use the command line's rule (issue 19: there were two): no value, NaN and
    # infinities as an empty field, floats to 10 significant digits, ints as str() writes them
    assert csv_cell(None) == "" and csv_cell(float("nan")) == "" and csv_cell(math.inf) == ""
    assert csv_cell(np.float64(0.1) + np.float64(0.2)) == "0.3"
    assert csv_cell(123456789.123456) == "123456789.1"
    assert csv_cell(3) == 3 and csv_cell(np.int64(3)) == np.int64(3)
    row = ValidityRow(**{f: float("nan") for f in ValidityRow.header()})
    assert set(row.csv_dict().values()) == {""}


def test_writer_refuses_instead_of_dropping_or_overwriting(tmp_path):
    w = ReportWriter(tmp_path, SECTION_TITLES)
    row = ValidityRow("case1", 1.0, None, None, None, None, None, None, "ok")
    with pytest.raises(TypeError):
        w.write_csv("validity.csv", GrowthRow, [row])  # a row of another table
    w.write_csv("validity.csv", ValidityRow, [row])
    with pytest.raises(ValueError, match="twice"):
        w.write_csv("validity.csv", ValidityRow, [row])
    with pytest.raises(ValueError):
        w.path("sub/file.csv")
    with pytest.raises(KeyError):
        w.add("7 Appendix", "text")
    with pytest.raises(ValueError):
        ReportWriter(tmp_path, ("a", "a"))
    assert w.files == ["validity.csv"]
    assert dumps({"x": [float("nan"), np.float64(1.5), math.inf]}) == '{\n "x": [\n  null,\n  1.5,\n  null\n ]\n}'


def test_results_file_is_deleted_once_with_fresh(tmp_path):
    (tmp_path / "sweep.jsonl").write_text("old\n")
    w = ReportWriter(tmp_path, SECTION_TITLES, fresh=True)
    p = w.results_file("sweep.jsonl")
    assert not p.exists()
    p.write_text("new\n")
    assert w.results_file("sweep.jsonl").read_text() == "new\n"
    assert w.files == []  # results files are not listed among the report's files


def test_rows_that_cannot_fail_are_labelled():
    info = Check.info("x", "informational", "1", "5")
    diff = Check.paper_difference("Table 7", "reproduced?", "100 %", "3")
    assert (info.kind, info.passed, info.status) == ("info", None, "info")
    assert (diff.kind, diff.passed, diff.status) == ("paper", None, "differs from the paper (explained)")
    assert Check.measured_check("y", "t", "m", np.bool_(False), "1").status == "FAIL"
    with pytest.raises(ValueError):
        Check("z", "t", "m", None, "1")  # a check without a verdict
    with pytest.raises(ValueError):
        Check("z", "t", "m", True, "1", "info")  # an info row with one
    with pytest.raises(ValueError):
        Check("z", "t", "m", None, "1", "note")


def test_table7_row_is_a_paper_difference(tmp_path, monkeypatch):
    """Table 7's summary row cannot fail: it is written as kind "paper", not as a check without
    a verdict (the section runs on stand-ins for the analysis, no computation)."""
    import fem_core.stability.diagnostics as diagnostics
    from compare.paper import PaperStableGap, Table7Comparison
    from compare.report.core import Report
    from compare.report.sections import critical_speeds

    t7 = Table7Comparison((), (PaperStableGap((50.0, 60.0), 0.75, 1.5),))
    margin = SimpleNamespace(peak_compression_per_w2=1.0, euler_load=2.0, euler_speed=3.0)
    monkeypatch.setattr(diagnostics, "axial_force_margin", lambda mech: margin)
    monkeypatch.setattr(diagnostics, "mathieu_parameters", lambda modal, w: (np.ones(len(w)), np.ones(len(w))))
    report = SimpleNamespace(
        table7=lambda: t7,
        analyses={"case4": SimpleNamespace(modal=None)},
        cases=("case2", "case4"),
        mechs={"case4": None},
        data={},
        checks=[],
        writer=ReportWriter(tmp_path, SECTION_TITLES),
    )
    report.paper_difference = MethodType(Report.paper_difference, report)
    critical_speeds.table7(report)
    (row,) = report.checks
    assert (row.kind, row.passed, row.section) == ("paper", None, "3")
    assert row.measured == "unstable fractions 75 %"
    assert report.writer.files == ["table7.json"]


def test_profile_owns_the_run_settings_the_sweep_keys_were_made_of():
    quick = PROFILES["quick"]
    assert (quick.unstable_speeds, quick.stable_speeds, quick.validity_speeds, quick.curve_speeds) == (2, 1, 3, 20)
    assert quick.growth_settings() == RunSettings()
    assert quick.damping_settings(0.0) == RunSettings(revolutions=6, max_revolutions=6)
    assert quick.damping_settings(quick.damping_beta) == RunSettings(revolutions=6, max_revolutions=6, damping=2e-4)
    assert quick.validity_settings() == RunSettings(
        linear_stability=False, revolutions=4, max_revolutions=4, transient=2
    )
    assert report_pkg.GROWTH_CASES == ("case1", "case3", "case4")


def test_quick_says_what_it_leaves_out_for_the_cases_it_has():
    # Found by review: `report --quick --cases case1,case3` makes no growth runs at all (--quick
    # makes them for case 4 only), and the summary must say so for those cases rather than claim
    # a growth table of case 4; the growth section's note likewise.
    from compare.crosscheck import SelectedSpeed
    from compare.report.sections.exudyn_crosscheck import _profile_note

    quick = PROFILES["quick"]
    assert any("growth runs for case1, case3 (the growth table has case4)" in s for s in quick.left_out())
    subset = " ".join(quick.left_out(("case1", "case3")))
    assert "growth runs for case1, case3 (the growth table has no case)" in subset
    assert not any("growth table" in s for s in quick.left_out(("case4",)))
    assert "growth runs at the widest 1 unstable range(s) of case4 only" in " ".join(_profile_note(quick, BUILTIN))
    assert "of no case of this report only" in " ".join(_profile_note(quick, ("case1",)))
    assert not _profile_note(PROFILES["default"], BUILTIN)
    wide, narrow = (SelectedSpeed(w, "unstable range", w - d, w + d, 0, 2.0) for w, d in ((100.0, 5.0), (200.0, 1.0)))
    assert quick.growth_speeds("case1", [wide, narrow]) == []
    assert quick.growth_speeds("case4", [wide, narrow]) == [wide]
    assert PROFILES["default"].growth_speeds("case1", [wide, narrow]) == [wide, narrow]
    with pytest.raises(ValueError, match="paper_fit_two_scale_rules"):
        dataclasses.replace(quick, paper_fit_two_scale_rules=("paper", "theirs"))


def test_the_sweep_hands_out_its_longest_runs_first():
    # plan._cost ranks the tasks so that no long run starts last while the other worker idles
    # (the default report's longest, a 40-revolution growth run at case 3's stable 63.2 rad/s,
    # took 53 s of a 395 s sweep): stable-speed growth runs first, slower speeds before faster
    # ones, fem_core's chunks last.
    from compare.report.plan import FloquetCurveTask, _cost
    from exudyn_models.tasks import MultiplierTask, SpeedTask
    from fem_core.mechanism import load_mechanism

    mech, quick = load_mechanism("case3"), PROFILES["quick"]
    growth = SpeedTask(mech, 63.2, quick.growth_settings())
    assert _cost(growth, stable_gap=True) > _cost(growth) > _cost(SpeedTask(mech, 177.6, quick.growth_settings()))
    assert _cost(MultiplierTask(mech, 57.2)) > _cost(MultiplierTask(mech, 253.1)) > 0.0
    assert _cost(SpeedTask(mech, 45.8, quick.validity_settings())) > 0.0
    assert _cost(FloquetCurveTask(mech, (100.0, 200.0))) == 0.0


def test_no_module_over_500_lines_and_no_function_over_80():
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text()
        assert text.count("\n") <= 500, path
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                assert node.end_lineno - node.lineno + 1 <= 80, f"{path.name}:{node.name}"
