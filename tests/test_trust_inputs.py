"""Trust: a mechanism's name cannot leave the output folder, a changed design never reuses a
cached result, output paths are checked before any computing (issue 9, sections 1.1 and 2)."""

import dataclasses
import json

import pytest

from compare.cli import main
from compare.sweep import SerialExecutor, read_results, run_sweep
from exudyn_models.growth import RunSettings
from exudyn_models.tasks import SpeedTask
from fem_core.errors import MechanismError
from fem_core.mechanism import load_mechanism

STEEL = "tests/data/steel.toml"


def run_cli(argv):
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.mark.parametrize("name", ["../../escaped", "/tmp/abs", "", "a/b", ".hidden", "x" * 65])
def test_a_name_that_is_not_a_slug_is_refused(name):
    steel = load_mechanism(STEEL)
    with pytest.raises(MechanismError, match="name = "):
        dataclasses.replace(steel, name=name)


def test_the_fingerprint_sees_every_field_and_nothing_else():
    a, b = load_mechanism(STEEL), load_mechanism(STEEL)
    assert a.fingerprint() == b.fingerprint() and len(a.fingerprint()) == 64
    changed = [
        a.replace_link("coupler", thickness=5.0e-3),
        a.replace_link("crank", rigid=True),
        a.replace_link("rocker", elements=5),
        dataclasses.replace(a, ground_length=0.3500001),
        dataclasses.replace(a, pin_masses=dataclasses.replace(a.pin_masses, coupler_rocker=1e-3)),
    ]
    assert len({m.fingerprint() for m in changed} | {a.fingerprint()}) == len(changed) + 1


def _fake_growth(task):
    """Stands in for an Exudyn run: the coupler's thickness determines the 'result'."""
    return {"growth_per_revolution": task.mechanism.coupler.thickness * 100.0, "status": "ok"}


def test_a_changed_design_under_the_same_name_is_recomputed_not_reused(tmp_path):
    # The trial of the issue: 4 mm coupler, then 5 mm with the name unchanged, same file.
    path = tmp_path / "s.jsonl"
    four = load_mechanism(STEEL)
    five = four.replace_link("coupler", thickness=5.0e-3)
    first = run_sweep(_fake_growth, [SpeedTask(four, 250.0)], results=path, executor=SerialExecutor())
    assert first[0]["growth_per_revolution"] == pytest.approx(0.4) and first.reused == 0
    second = run_sweep(_fake_growth, [SpeedTask(five, 250.0)], results=path, executor=SerialExecutor())
    assert second[0]["growth_per_revolution"] == pytest.approx(0.5)  # the 5 mm design's own result
    assert second.reused == 0 and second.stale == 1
    assert "different mechanism or settings" in second.reuse_note(path)
    again = run_sweep(
        _fake_growth, [SpeedTask(four, 250.0), SpeedTask(five, 250.0)], results=path, executor=SerialExecutor()
    )
    assert again.reused == 2 and [r["growth_per_revolution"] for r in again] == pytest.approx([0.4, 0.5])
    assert len(read_results(path)) == 2


@pytest.mark.parametrize(
    "change",
    [
        {"revolutions": 13},
        {"perturbation": 2e-7},
        {"steps_per_revolution": 300},
        {"spectral_radius": 0.9},
        {"linear_stability": False},
        {"damping": 1e-4},
        {"elements_per_link": 4},
    ],
)
def test_every_run_setting_is_part_of_the_key(change):
    steel = load_mechanism(STEEL)
    base = SpeedTask(steel, 100.0, RunSettings())
    other = SpeedTask(steel, 100.0, dataclasses.replace(RunSettings(), **change))
    assert json.dumps(base.key(), sort_keys=True) != json.dumps(other.key(), sort_keys=True)
    assert base.key()["record_format"] == other.key()["record_format"] >= 2


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["sweep", STEEL, "--nfft", "8", "--out", STEEL], "is a file, not a folder"),
        (["chart", STEEL, "--e-steps", "2", "--out", "/proc/fourbar-test"], "cannot write there"),
        (["baseline", "save", "--out", STEEL], "is a file, not a folder"),
        (["report", "--quick", "--out", STEEL], "is a file, not a folder"),
        (["growth", STEEL, "--method", "exudyn", "--speeds", "100", "--results", "tests"], "is a folder, not a file"),
        (["critical-speeds", STEEL, "--csv", "tests"], "is a folder, not a file"),
    ],
)
def test_an_unwritable_output_is_refused_before_computing(argv, expected, capsys):
    assert run_cli(argv) == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err and err.count("\n") == 1


def test_regress_runs_from_any_folder_with_the_packaged_baseline(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert run_cli(["regress", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["regressions"] == 0 and out["baseline"].endswith("yu-cleghorn-3node.json")


def test_a_missing_baseline_names_each_file_once(tmp_path, capsys):
    assert run_cli(["regress", "--baseline", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("yu-cleghorn-3node.json") == 1


@pytest.mark.parametrize(
    "argv, expected",
    [
        # issue 20, item 7: the messages say what is wrong, with the command's name
        (["frequencies", "EMPTY"], "the file is empty (expected a mechanism TOML)"),
        (["frequencies", "FOLDER"], "is a folder; give a TOML file or a built-in case name"),
        (["frequencies", "case1", "case2"], "fourbar frequencies: error: unrecognized arguments: case2"),
    ],
)
def test_a_bad_case_argument_says_what_is_wrong(argv, expected, tmp_path, capsys):
    (tmp_path / "empty.toml").write_text("\n")
    argv = [str(tmp_path / "empty.toml") if a == "EMPTY" else str(tmp_path) if a == "FOLDER" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err and err.count("\n") == 1


def test_a_missing_output_folder_is_created_with_its_parents_before_computing(tmp_path, capsys):
    # the README's one rule for --out, --csv and --results: mkdir -p, then it must be writable
    target = tmp_path / "a" / "b" / "ranges.csv"
    assert main(["growth", "case2", "--speeds", "50", "--paper", "--check-modes", "0", "--csv", str(target)]) == 0
    assert target.read_text().startswith("speed_rad_s,")


#: a small design map of the steel linkage
MAP = ["design-map", STEEL, "--vary", "coupler.thickness=4e-3:6e-3:2", "--speed-range", "150:160:4"]


@pytest.mark.parametrize(
    "argv, expected",
    [
        # found by the issue-19 trial: design-map ran every design, failed each, and exited 0
        ([*MAP, "--modes", "100"], "modes = 100: the model has only"),
        # the parser said at least 4; the eigen sweep then refused 4 to 7
        (["critical-speeds", STEEL, "--nfft", "6"], "nfft = 6: must be at least 8"),
        ([*MAP, "--nfft", "5"], "nfft = 5: must be at least 8"),
    ],
)
def test_model_settings_no_design_can_have_are_refused_before_computing(argv, expected, tmp_path, capsys):
    assert run_cli([*argv, "--out", str(tmp_path)] if argv[0] == "design-map" else argv) == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err
