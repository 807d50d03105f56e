"""The typed sweep record that exudyn_models writes and compare reads (issue 10, section 1)."""

import json

from compare.sweep import SerialExecutor, read_results, run_sweep
from exudyn_models.records import SpeedRecord
from exudyn_models.tasks import SpeedTask
from fem_core.mechanism import load_mechanism


def test_a_failed_full_model_record_keeps_its_missing_verdict_as_null():
    rec = SpeedRecord(case="x", model="full", speed_rad_s=50.0, status="solver failure in revolution 3: ...")
    data = json.loads(json.dumps(rec.to_json()))
    assert data["bounded"] is None and data["small"] is None and "converged" not in data
    back = SpeedRecord.from_json({**data, "unknown_key": 1})
    assert not back.ok and back.bounded is None and back.speed_rad_s == 50.0


def test_a_linear_stability_record_round_trips_through_a_results_file(tmp_path):
    steel = load_mechanism("tests/data/steel.toml")
    written = SpeedRecord(
        case=steel.name,
        model="linear-stability",
        speed_rad_s=250.0,
        growth_per_revolution=0.246,
        verdict="unstable",
        converged=True,
        runs={"base": {"steps_per_revolution": 300}},
    )
    records = run_sweep(lambda task: written.to_json(), [SpeedTask(steel, 250.0)], results=tmp_path / "r.jsonl")
    on_disk = SpeedRecord.from_json(read_results(tmp_path / "r.jsonl")[0])
    assert (
        on_disk.growth_per_revolution == 0.246
        and on_disk.converged
        and on_disk.runs["base"]["steps_per_revolution"] == 300
    )
    # the key run_sweep added: what a rerun matches on
    assert on_disk.mechanism_sha256 == steel.fingerprint() and on_disk.task == records[0]["task"]
    assert "bounded" not in on_disk.to_json()  # full-model fields stay out of a linear record
    again = run_sweep(
        lambda task: {}, [SpeedTask(steel, 250.0)], results=tmp_path / "r.jsonl", executor=SerialExecutor()
    )
    assert again.reused == 1 and SpeedRecord.from_json(again[0]).growth_per_revolution == 0.246
