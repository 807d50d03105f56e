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
    ],
)
def test_bad_exudyn_input_exits_2_with_one_line(argv, expected, capsys):
    with pytest.raises(SystemExit) as exc:
        rc = main(argv)
        raise SystemExit(rc)
    _, err = capsys.readouterr()
    assert exc.value.code == 2 and expected in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
