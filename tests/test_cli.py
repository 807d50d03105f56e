"""The fourbar command line: output formats and files."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from compare.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_frequencies_json_is_one_object(capsys, tables):
    assert main(["frequencies", "case1", "--phi2", "0", "90", "--mesh", "1,2,2", "--json"]) == 0
    out = capsys.readouterr().out
    data = json.loads(out)
    assert out.count("\n") == 1
    assert data["case"] == "case1" and data["element"] == "yu-cleghorn-3node" and data["mesh"] == [1, 2, 2]
    assert data["phi2_deg"] == [0.0, 90.0]
    f = np.array(data["frequencies_hz"])
    assert f.shape == (2, 10)
    np.testing.assert_allclose(f[0], tables["table3"]["phi2_deg_0"]["mesh1"], atol=5e-4)


def test_frequencies_hermite_element(capsys):
    assert (
        main(["frequencies", "case1", "--element", "hermite-2node", "--mesh", "8,8,8", "--modes", "3", "--json"]) == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert data["element"] == "hermite-2node"
    np.testing.assert_allclose(data["frequencies_hz"][0], [23.366, 48.114, 64.255], rtol=2e-4)


def test_sweep_writes_csvs_and_figure(tmp_path, capsys, tables):
    assert main(["sweep", "case1", "--nfft", "64", "--modes", "3", "--out", str(tmp_path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    rows = list(csv.reader(open(summary["files"]["frequencies_csv"])))
    assert rows[0] == ["phi2_deg", "f1_hz", "f2_hz", "f3_hz"] and len(rows) == 65
    assert float(rows[1][1]) == np.float64(float(rows[1][1])) and abs(float(rows[1][1]) - 23.366) < 1e-3
    harm = list(csv.reader(open(summary["files"]["harmonics_csv"])))
    assert harm[0][:3] == ["order", "f1_cos_hz", "f1_sin_hz"] and len(harm) == 34
    png = open(summary["files"]["figure_png"], "rb").read(8)
    assert png.startswith(b"\x89PNG")
    # the mean of the first frequency against the paper's Table 4 (33.6 Hz, printed rounded):
    # 0.03 Hz, the Table 4 tolerance; 64 configurations already give the 1024-angle mean
    assert abs(summary["mean_hz"][0] - tables["table4"]["f1_cos"][0]) < 0.03


def test_output_piped_into_a_reader_that_stops_early_is_not_an_error():
    # `fourbar frequencies ... | head -1`: the reader closes the pipe after one line. The table
    # (2000 angles, about 150 kB) is larger than a pipe buffer, so the write must hit EPIPE.
    import subprocess
    import sys

    code = (
        "import sys; from compare.cli import main; "
        "sys.exit(main(['frequencies', 'case1', '--modes', '2', '--phi2', *(str(0.18 * i) for i in range(2000))]))"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = proc.stdout.readline()
    proc.stdout.close()
    rc = proc.wait(timeout=120)
    stderr = proc.stderr.read().decode()
    assert first.startswith(b"case1")
    assert rc == 0, stderr
    assert "Traceback" not in stderr


def test_ctrl_c_before_any_result_says_none_was_kept(tmp_path, monkeypatch, capsys):
    # a Ctrl-C before the first run finished: the message must not claim kept results
    from compare.cli import growth

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setitem(growth.GROWTH_METHODS, "exudyn", interrupted)
    results = tmp_path / "r.jsonl"
    rc = main(["growth", "case1", "--speeds", "100", "--method", "exudyn", "--results", str(results)])
    err = capsys.readouterr().err
    assert rc == 130 and f"interrupted; no result had finished, so {results} holds none from this run" in err
    results.write_text('{"case": "case1"}\n')
    assert main(["growth", "case1", "--speeds", "100", "--method", "exudyn", "--results", str(results)]) == 130
    assert f"interrupted; results written so far are kept in {results}" in capsys.readouterr().err


def test_ctrl_c_in_a_report_names_the_records_its_folder_keeps(tmp_path, monkeypatch, capsys):
    # The report's results are a folder of *.jsonl records (found interrupting `report --quick`
    # after 35 s: 16 records kept, yet the message said none was, since it looked for one file)
    import compare.report

    def interrupted(out, *args, **kwargs):
        (Path(out) / "sweep.jsonl").write_text("")
        (Path(out) / "designer_sweep.jsonl").write_text('{"case": "case1"}\n')
        raise KeyboardInterrupt

    monkeypatch.setattr(compare.report, "run_report", interrupted)
    out = tmp_path / "out"
    assert main(["report", "--quick", "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert f"interrupted; results written so far are kept in {out} (designer_sweep.jsonl), and a rerun" in err


def test_ctrl_c_while_the_command_line_loads_is_one_line_and_130():
    # Found by the issue-21 new-user trial: an interrupt in the first ~1.5 s (the imports)
    # printed a traceback. Simulated: the import of compare.cli raises KeyboardInterrupt.
    code = (
        "import builtins\n"
        "real = builtins.__import__\n"
        "def fake(name, *args, **kwargs):\n"
        "    if name == 'compare.cli':\n"
        "        raise KeyboardInterrupt\n"
        "    return real(name, *args, **kwargs)\n"
        "builtins.__import__ = fake\n"
        "from compare.console import entry\n"
        "entry()\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 130
    assert out.stderr.strip() == "fourbar: interrupted"
