"""The command line explains itself and refuses what it would ignore (issue 9, sections 2-4):
help with defaults and examples, --version, options that do nothing refused, CSV beside JSON,
`fourbar modes`, the Euler-load warning, Ctrl-C."""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from compare.cli import build_parser, main
from compare.cli.reference import END, START, reference_text

STEEL = "tests/data/steel.toml"
ROOT = Path(__file__).resolve().parents[1]


def run(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def subcommands():
    parser = build_parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return action.choices


def test_version(capsys):
    rc, out, _ = run(["--version"], capsys)
    assert rc == 0 and out.startswith("fourbar ") and out.split()[1][0].isdigit()


@pytest.mark.parametrize("name", sorted(subcommands()))
def test_every_command_has_examples_and_states_its_defaults(name):
    sub = subcommands()[name]
    text = sub.format_help()
    assert "example" in text, name
    assert "``" not in text and ":func:" not in text and "_REGISTRY" not in text
    for action in sub._actions:
        if action.option_strings and action.default not in (None, False, "==SUPPRESS==") and action.help:
            assert "default" in (sub._get_formatter()._get_help_string(action) or ""), (name, action.dest)


def test_the_cli_reference_in_the_docs_is_the_parser_s():
    text = (ROOT / "docs" / "cli.md").read_text()
    block = text.split(START, 1)[1].split(END, 1)[0].strip()
    assert block == reference_text().strip()


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["frequencies", STEEL, "--engine", "exudyn", "--mesh", "2,4,4"], "--mesh 2,4,4: not used by --engine exudyn"),
        (
            ["frequencies", STEEL, "--engine", "exudyn", "--element", "hermite-2node"],
            "--element hermite-2node: not used",
        ),
        (["frequencies", STEEL, "--elements-per-link", "4"], "--elements-per-link 4: not used by --engine fem_core"),
        (
            ["growth", STEEL, "--speeds", "100", "--results", "x.jsonl"],
            "--results x.jsonl: not used by --method floquet",
        ),
        (["growth", STEEL, "--speeds", "100", "--revolutions", "5", "--workers", "2"], "--revolutions 5, --workers 2"),
        (["growth", STEEL, "--speeds", "100", "--elements-per-link", "4"], "--elements-per-link 4: not used"),
        (["growth", STEEL, "--speeds", "100", "--method", "exudyn", "--modes", "4"], "--modes 4: not used by --method"),
    ],
)
def test_an_option_that_would_be_ignored_is_refused(argv, expected, capsys):
    rc, _, err = run(argv, capsys)
    assert rc == 2 and expected in err and err.startswith(f"fourbar {argv[0]}: error:")
    assert err.count("\n") == 1


def test_critical_speeds_csv_holds_the_json_bands(tmp_path, capsys):
    path = tmp_path / "bands.csv"
    argv = ["critical-speeds", STEEL, "--speed-range", "320:340", "--paper", "--check-modes", "0"]
    rc, out, _ = run([*argv, "--json", "--csv", str(path)], capsys)
    data = json.loads(out)
    lines = path.read_text().splitlines()
    # the header comment says which model the numbers come from
    assert lines[0] == "# model: 2 modes, N1 = 16 (the paper's setting, --paper)" and lines[1] == "# modal check: none"
    rows = list(csv.DictReader(line for line in lines if not line.startswith("#")))
    assert rc == 0 and len(rows) == len(data["unstable_ranges"]) + len(data["stable_gaps"])
    combination = [r for r in rows if r["type"] == "combination"]
    assert len(combination) == 1 and combination[0]["state"] == "unstable"
    assert float(combination[0]["lower_rad_s"]) == pytest.approx(332.741, abs=2e-3)
    assert "scanned by Floquet at 0.05 % of speed" in data["checked"]


def test_growth_in_rpm_and_csv_agree_with_rad_s(tmp_path, capsys):
    path = tmp_path / "growth.csv"
    rc, out, _ = run(["growth", STEEL, "--speeds", "3184.7", "--units", "rpm", "--json", "--csv", str(path)], capsys)
    data = json.loads(out)
    assert rc == 0 and data["speeds_rad_s"][0] == pytest.approx(3184.7 * 2 * math.pi / 60)
    row = next(csv.DictReader(path.open()))
    assert float(row["speed_rpm"]) == pytest.approx(3184.7)
    assert float(row["growth_per_revolution"]) == pytest.approx(data["growth_per_revolution"][0], rel=1e-9)


def test_modes_writes_shapes_whose_frequencies_exudyn_confirms(tmp_path, capsys):
    rc, out, _ = run(["modes", STEEL, "--phi2", "30", "--modes", "2", "--out", str(tmp_path), "--json"], capsys)
    data = json.loads(out)
    assert rc == 0 and Path(data["files"]["figure_png"]).read_bytes()[:4] == b"\x89PNG"
    rows = list(csv.DictReader(open(data["files"]["csv"])))
    crank = [r for r in rows if r["mode"] == "1" and r["link"] == "crank"]
    # undeformed crank from O12 to O23 at 30 degrees
    end = np.array([float(crank[-1]["x_m"]), float(crank[-1]["y_m"])])
    np.testing.assert_allclose(end, 0.10 * np.array([math.cos(math.pi / 6), math.sin(math.pi / 6)]), atol=1e-12)
    from exudyn_models.frequencies import exudyn_frequencies
    from fem_core.mechanism import load_mechanism

    exu = exudyn_frequencies(load_mechanism(STEEL), [math.pi / 6], 2, 8)[0]
    np.testing.assert_allclose(data["frequencies_hz"], exu, rtol=2e-3)  # mesh 2/4/4 against 8 ANCF elements


def test_a_speed_beyond_the_coupler_euler_load_is_warned_about(capsys):
    rc, out, err = run(["growth", STEEL, "--speeds", "300", "--json"], capsys)
    assert rc == 0 and "warning: above 265.4 rad/s" in err
    # the threshold: the Euler load pi^2 E I / L^2 of the 4 x 20 mm, 0.35 m coupler (1719 N)
    euler = math.pi**2 * 200e9 * 0.02 * 4e-3**3 / 12 / 0.35**2
    assert euler == pytest.approx(1719.0, abs=1.0)
    rc, _, err = run(["growth", STEEL, "--speeds", "200", "--json"], capsys)
    assert rc == 0 and "warning" not in err


def test_ctrl_c_stops_the_sweep_keeps_what_is_written_and_exits_130(tmp_path):
    results = tmp_path / "sweep.jsonl"
    cmd = [sys.executable, "-m", "compare.cli", "growth", STEEL, "--method", "exudyn"]
    # unstable speeds: 4 revolutions each, about 5 s a run (a stable one would extend to 40)
    cmd += ["--speed-range", "380:420:6", "--revolutions", "4", "--workers", "2", "--results", str(results)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        cmd, cwd=ROOT, stderr=subprocess.PIPE, stdout=subprocess.PIPE, start_new_session=True, env=env
    )
    deadline = time.time() + 240
    while time.time() < deadline and not (results.exists() and results.read_text().count("\n") >= 1):
        time.sleep(0.2)
    written = results.read_text().count("\n") if results.exists() else 0
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal does on Ctrl-C: the whole group
    t0 = time.time()
    _, err = proc.communicate(timeout=60)
    stopped_in = time.time() - t0
    err = err.decode()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted; results written so far are kept in" in err
    assert stopped_in < 15  # not waiting for the remaining Exudyn runs
    assert written >= 1 and results.read_text().count("\n") >= written


def _variant(tmp_path, name, **changes):
    """steel.toml with ``section.key = value`` changes, as a new file."""
    text = Path(STEEL).read_text()
    for dotted, value in changes.items():
        section, key = dotted.split("__")
        head, sep, rest = text.partition(f"[{section}]")
        block, nxt, tail = rest.partition("\n[")
        lines = [f"{key} = {value}" if line.startswith(f"{key} =") else line for line in block.splitlines()]
        text = head + sep + "\n".join(lines) + ("\n" + nxt + tail if nxt else "")
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return str(path)


def test_the_euler_warning_names_the_first_link_to_buckle_whichever_it_is(tmp_path, capsys):
    from fem_core.mechanism import load_mechanism
    from fem_core.stability.diagnostics import axial_force_margin

    thin = _variant(tmp_path, "thin-rocker", rocker__thickness="2.5e-3")
    margins = {n: axial_force_margin(load_mechanism(thin), n) for n in ("crank", "coupler", "rocker")}
    first = min(margins.values(), key=lambda m: m.euler_speed)
    # the rocker's Euler load is the closed form pi^2 E I / L^2 of a 2.5 x 20 mm, 0.30 m bar
    assert first.link == "rocker" and first.euler_load == pytest.approx(
        math.pi**2 * 200e9 * 0.02 * 2.5e-3**3 / 12 / 0.30**2, rel=1e-12
    )
    rc, _, err = run(["growth", thin, "--speeds", str(1.05 * first.euler_speed), "--json"], capsys)
    assert rc == 0 and f"warning: above {first.euler_speed:.4g} rad/s the rocker's" in err
    # critical-speeds warns too, with --json, when its window reaches beyond
    window = f"{0.9 * first.euler_speed:.6g}:{1.1 * first.euler_speed:.6g}"
    argv = ["critical-speeds", thin, "--speed-range", window, "--json", "--paper", "--check-modes", "0"]
    rc, _, err = run(argv, capsys)
    assert rc == 0 and "the rocker's peak rigid-body compression" in err


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["critical-speeds", STEEL, "--speed-range", "1:20"], "below the lowest speed Floquet resolves"),
        (["chart", STEEL, "--speed-range", "1e-5:20", "--e-steps", "2"], "below the lowest speed Floquet resolves"),
        (["growth", STEEL, "--method", "exudyn", "--speeds", "1e-5"], "the lowest speed within it is"),
        (["validity", STEEL, "--speeds", "1e-5"], "the lowest speed within it is"),
        (["growth", STEEL, "--method", "floquet-nodal", "--speeds", "100", "--modes", "4"], "--modes 4: not used"),
        (
            ["growth", STEEL, "--method", "floquet-nodal", "--speeds", "600", "--max-seconds", "1e-3"],
            "max_seconds = 0.001",
        ),
        (  # the step limit binds, not the time budget: the refusal says so instead of "raise the budget"
            ["growth", STEEL, "--method", "floquet-nodal", "--speeds", "20", "--max-seconds", "8000"],
            "262144 steps per revolution are above max_steps, which a larger --max-seconds does not lift",
        ),
        (["growth", STEEL, "--method", "exudyn", "--speeds", "100", "--scheduler", "bogus"], "scheduler = 'bogus'"),
        (["frequencies", STEEL, "--engine", "exudyn", "--modes", "500", "--phi2", "0"], "the Exudyn model has only"),
        (["growth", STEEL, "--method", "exudyn", "--speeds", "100", "--results", STEEL], "not a results file"),
    ],
)
def test_what_the_methods_cannot_support_is_refused_in_one_line(argv, expected, capsys):
    before = Path(STEEL).read_text()
    rc, _, err = run(argv, capsys)
    assert rc == 2 and expected in err and "Traceback" not in err and err.count("\n") == 1, err
    assert Path(STEEL).read_text() == before  # --results never appends to a file that is not a results file


def test_degenerate_link_proportions_are_refused(tmp_path, capsys):
    huge = _variant(tmp_path, "huge", coupler__length="1e4", rocker__length="1e4")
    rc, _, err = run(["frequencies", huge], capsys)
    assert rc == 2 and "numerically degenerate" in err and "Traceback" not in err


def test_a_full_model_run_of_this_very_mechanism_warns_where_it_deflected(tmp_path, monkeypatch, capsys):
    from fem_core.mechanism import load_mechanism

    steel_path = str(Path(STEEL).resolve())
    steel = load_mechanism(steel_path)
    other = steel.replace_link("coupler", thickness=5e-3)
    (tmp_path / "results").mkdir()
    records = [
        # what `fourbar report` / `validity --results` leaves: the full model's record, keyed by fingerprint
        {"model": "full", "speed_rad_s": 40.0, "status": "ok", "small": False, "bounded": True,
         "peak_deflection_ratio": 0.021, "mechanism_sha256": steel.fingerprint()},  # fmt: skip
        {"model": "full", "speed_rad_s": 20.0, "status": "ok", "small": False, "bounded": False,
         "peak_deflection_ratio": 0.5, "mechanism_sha256": other.fingerprint()},  # another design: ignored
    ]  # fmt: skip
    (tmp_path / "results" / "sweep.jsonl").write_text("\n".join(json.dumps(r) for r in records) + "\n")
    monkeypatch.chdir(tmp_path)
    rc, _, err = run(["growth", steel_path, "--speeds", "50", "--json"], capsys)
    assert rc == 0 and "warning: at 40 rad/s the full Exudyn model of this mechanism deflected by 2.1 %" in err
    rc, _, err = run(["growth", steel_path, "--speeds", "30", "--json"], capsys)
    assert rc == 0 and "full Exudyn model" not in err  # below every record of this design; the other is ignored


def test_every_flexible_links_euler_load_is_in_the_diagnostics_and_chart_warns(tmp_path, capsys):
    # issue 20, item 5: a thin rocker buckles first (its Euler load pi^2 E I / L^2, below; at
    # 166.6 rad/s); the diagnostics name every flexible link, not only the coupler, and chart
    # warns like the other commands
    from fem_core.mechanism import load_mechanism
    from fem_core.stability.diagnostics import axial_force_margin

    thin = _variant(tmp_path, "thin-rocker", rocker__thickness="2.5e-3")
    rc, out, _ = run(
        ["critical-speeds", thin, "--speed-range", "100:150", "--paper", "--check-modes", "0", "--json"], capsys
    )
    links = json.loads(out)["diagnostics"]["links"]
    rocker = axial_force_margin(load_mechanism(thin), "rocker")
    assert rc == 0 and set(links) == {"crank", "coupler", "rocker"}
    assert links["rocker"]["euler_speed_rad_s"] == pytest.approx(rocker.euler_speed, rel=1e-12)
    assert links["rocker"]["euler_load_N"] == pytest.approx(math.pi**2 * 200e9 * 0.02 * 2.5e-3**3 / 12 / 0.30**2)
    rc, _, err = run(["chart", thin, "--e-steps", "2", "--speed-range", "100:200", "--out", str(tmp_path)], capsys)
    assert rc == 0 and f"warning: above {rocker.euler_speed:.4g} rad/s the rocker's" in err


def test_growth_max_seconds_is_the_model_sequence_budget(capsys):
    # --max-seconds with the default method bounds its model sequence (it was refused, against
    # its help): a budget below the 4-mode model's estimate ends the sequence at 2 and says so
    rc, out, err = run(["growth", STEEL, "--speeds", "150", "250", "--max-seconds", "0.001", "--json"], capsys)
    assert rc == 0, err
    notes = json.loads(out)["modal_convergence"]["notes"]
    assert any("over the 0.001 s budget; the sequence ends at 2" in n for n in notes)
