"""The Exudyn side of the CLI: frequencies with --engine exudyn, growth --method exudyn with a
results file that a rerun resumes from, validity, and one-line errors."""

import json
import math

import pytest

from compare.cli import main
from compare.crosscheck import reference_growth
from fem_core.mechanism import load_mechanism


def run(argv, capsys):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_frequencies_with_the_exudyn_engine(capsys):
    rc, out, _ = run(["frequencies", "case1", "--engine", "exudyn", "--modes", "3", "--phi2", "0", "--json"], capsys)
    data = json.loads(out)
    assert rc == 0 and data["engine"] == "exudyn" and data["elements_per_link"] == 8
    # Table 3 (mesh 2) at phi2 = 0: 23.367, 48.114, 64.255 Hz; 8 ANCF elements within 3e-4
    assert data["frequencies_hz"][0] == pytest.approx([23.366, 48.114, 64.255], rel=3e-4)


def test_growth_with_exudyn_writes_and_resumes_a_results_file(tmp_path, capsys):
    path = tmp_path / "growth.jsonl"
    argv = ["growth", "case4", "--method", "exudyn", "--speeds", "110", "--revolutions", "4", "--workers", "1"]
    argv += ["--results", str(path), "--json"]
    rc, out, _ = run(argv, capsys)
    first = json.loads(out)
    assert rc == 0 and first["method"] == "exudyn" and first["verdict"] == ["unstable"]
    # fem_core's converged reference (10 modes, 64 coefficient harmonics) computed here, not
    # copied: Exudyn with 8 ANCF elements per link integrates every mode, so it is compared with
    # a converged linear result. Tolerance 1 %: the size of the effect of the ANCF-against-paper-
    # element frequency differences at these speeds (measured 0.04 % at 120 rad/s), well above
    # the run's own spread (1e-4).
    reference = reference_growth(load_mechanism("case4"), [110.0])
    assert first["growth_per_revolution"][0] == pytest.approx(reference.growth_per_revolution[0], rel=1e-2)
    # the multiplier column is per revolution: against the reference's max |mu| (the eigenvalue
    # of its monodromy matrix, not exp of anything the CLI computed), in log the same 1 %
    assert math.log(first["max_multiplier"][0]) == pytest.approx(math.log(reference.max_multiplier[0]), rel=1e-2)
    record = json.loads(path.read_text().splitlines()[0])
    for key in (
        "speed_rad_s",
        "growth_rate_per_s",
        "growth_per_revolution",
        "verdict",
        "converged",
        "peak_deflection_m",
        "wall_time_s",
        "status",
    ):
        assert key in record
    rc, out, _ = run(argv, capsys)  # the speed is in the file: nothing is recomputed
    assert rc == 0 and json.loads(out)["growth_per_revolution"] == first["growth_per_revolution"]
    assert len(path.read_text().splitlines()) == 1


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["frequencies", "case1", "--engine", "exudyn", "--elements-per-link", "0"], "elements-per-link = 0"),
        (["growth", "case4", "--method", "exudyn", "--speeds", "100", "--workers", "0"], "workers = 0"),
        (["growth", "case4", "--method", "exudyn", "--speeds", "100", "--damping", "-1"], "damping = -1.0"),
        (["validity", "case4", "--speed-range", "100:50:3"], "the range is empty"),
        (["validity", "case9", "--speed-range", "50:100:3"], "case9"),
        (
            ["growth", "case4", "--method", "exudyn-multipliers", "--speeds", "120", "--modes", "4"],
            "--modes 4: not used",
        ),
    ],
)
def test_bad_exudyn_input_exits_2_with_one_line(argv, expected, capsys):
    with pytest.raises(SystemExit) as exc:
        rc = main(argv)
        raise SystemExit(rc)
    _, err = capsys.readouterr()
    assert exc.value.code == 2 and expected in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_exudyn_multipliers_at_a_stable_speed_give_the_state_and_no_type(capsys):
    """Case 4 at 98.45 rad/s, inside a stable gap (fem_core's 10-mode reference: |mu| = 1): the
    leading pair lies on the unit circle within the run's resolution (measured 1 - |mu| = -8e-6
    against a resolution of 1.0e-3), so the JSON gives the state 'stable' and no type for it
    (it said 'combination', the type of any complex pair)."""
    argv = ["growth", "case4", "--method", "exudyn-multipliers", "--speeds", "98.45", "--workers", "1", "--json"]
    rc, out, _ = run(argv, capsys)
    data = json.loads(out)
    assert rc == 0 and data["verdict"] == ["stable"] and data["state"] == ["stable"]
    assert data["leading_kind"] == [None] and data["fem_core"]["state"] == ["stable"]
    assert abs(data["numerical_damping"][0]) < data["resolution_per_revolution"][0] < 0.01


def test_growth_with_exudyn_multipliers_next_to_floquet_modal(tmp_path, capsys):
    """``--method exudyn-multipliers --json`` and ``--method floquet-modal --json`` carry the
    same ``multipliers`` key ([re, im] pairs, largest modulus first), so a script can compare
    them; here case 4 at 120 rad/s (period 4 pi), fem_core with its converged reference setting
    (10 modes, N1 = 64). Tolerance 0.5 % on the leading multiplier, as in
    tests/test_exudyn_multipliers.py (measured 0.04 %)."""
    path = tmp_path / "multipliers.jsonl"
    argv = ["growth", "case4", "--method", "exudyn-multipliers", "--speeds", "120", "--workers", "1"]
    argv += ["--results", str(path), "--json"]
    rc, out, _ = run(argv, capsys)
    exudyn = json.loads(out)
    rc_fem, out_fem, _ = run(
        ["growth", "case4", "--speeds", "120", "--modes", "10", "--coef-harmonics", "64", "--json"], capsys
    )
    fem = json.loads(out_fem)
    assert rc == 0 and rc_fem == 0 and exudyn["method"] == "exudyn-multipliers"
    assert exudyn["leading_kind"] == ["4pi"] and exudyn["verdict"] == ["unstable"] and exudyn["type_check"] == ["agree"]
    # no numerical damping at an unstable speed (the table's '-'); the deviation of the moduli
    assert exudyn["numerical_damping"] == [None] and abs(exudyn["modulus_deviation"][0]) < 5e-3
    for data in (exudyn, fem):
        moduli = [abs(complex(*m)) for m in data["multipliers"][0]]
        assert moduli == sorted(moduli, reverse=True)
    lead, lead_fem = complex(*exudyn["multipliers"][0][0]), complex(*fem["multipliers"][0][0])
    assert abs(lead / lead_fem - 1.0) < 5e-3
    # the reference printed next to Exudyn's is the one floquet-modal computes with that setting
    assert exudyn["fem_core"]["multipliers"][0][0] == pytest.approx(fem["multipliers"][0][0], rel=1e-9)
    rc, again, _ = run(argv, capsys)  # resumed from the results file: nothing is recomputed
    assert rc == 0 and json.loads(again)["multipliers"] == exudyn["multipliers"]
    assert len(path.read_text().splitlines()) == 1


def test_exudyn_frequencies_say_when_the_ancf_mesh_is_too_coarse(capsys):
    # One ANCF element per link: doubling it moves the steel linkage's first mode by 10.5 %
    # (83.05 -> 75.16 Hz), far beyond the 1 % limit, so the command warns; the finer value it
    # quotes is what a run with 2 elements gives (the same solve, to 1e-9). The default 8 per
    # link moves by 5e-5 and passes.
    steel = "tests/data/steel.toml"
    argv = ["frequencies", steel, "--engine", "exudyn", "--modes", "3", "--phi2", "0", "--json"]
    rc, out, err = run([*argv, "--elements-per-link", "1"], capsys)
    check = json.loads(out)["mesh_check"]
    assert rc == 0 and not check["converged"] and check["max_relative_change"] > 0.05 and check["mode"] == 1
    assert "1 per link is too coarse for the modes asked" in err
    rc, out2, _ = run([*argv, "--elements-per-link", "2"], capsys)
    first = json.loads(out)["frequencies_hz"][0][0]
    assert abs(first / json.loads(out2)["frequencies_hz"][0][0] - 1.0) == pytest.approx(
        check["max_relative_change"], rel=1e-9
    )
    rc, out, err = run(argv, capsys)
    assert json.loads(out)["mesh_check"]["converged"] and "too coarse" not in err
