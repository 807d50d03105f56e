"""exudyn_models, the independent referee: its rigid-body loads, frequencies, cancellation loads,
growth rates (with and without material damping) against fem_core, and the sweep machinery
(failures recorded, resume from a partial results file, Dask identical to serial)."""

import json
import math

import numpy as np
import pytest

from compare.sweep import SerialExecutor, SweepStopped, read_results, run_sweep
from exudyn_models import build_fourbar, exudyn_frequencies, growth_rate, run_growth
from exudyn_models.cancellation import update_load_variables
from exudyn_models.growth import RunSettings
from exudyn_models.records import SpeedRecord
from exudyn_models.rigid import normal_acceleration, rigid_state
from exudyn_models.tasks import SpeedTask, run_task
from fem_core.assembly import ReducedSystem
from fem_core.eigen import natural_frequencies
from fem_core.forces import force_analysis
from fem_core.kinematics import kinematics
from fem_core.mechanism import BUILTIN_CASES, load_mechanism
from fem_core.modal import modal_model
from fem_core.settings import PAPER
from fem_core.stability import Floquet, PeriodicSystem

PHI = np.linspace(0.0, 2 * np.pi, 13, endpoint=False) + 0.1


@pytest.fixture(scope="module")
def case4():
    return load_mechanism("case4")


@pytest.fixture(scope="module")
def case4_reference(case4):
    """fem_core's converged linear reference: 8 modes, 64 coefficient harmonics."""
    return PeriodicSystem.from_modal(modal_model(ReducedSystem(case4), 8), 64)


@pytest.mark.parametrize("name", BUILTIN_CASES)
def test_rigid_body_loads_agree_with_fem_core_force_analysis(name):
    # exudyn_models derives the joint forces by single-link moment balances and the energy-rate
    # torque; fem_core solves the 13 x 13 Newton-Euler system: two derivations, round-off apart.
    mech = load_mechanism(name)
    fa = force_analysis(mech, PHI)
    kin = kinematics(mech, PHI)
    for k, phi in enumerate(PHI):
        state = rigid_state(mech, float(phi))
        for link in ("crank", "coupler", "rocker"):
            scale = max(np.max(np.abs(fa.axial_force[link])), 1e-12)
            assert abs(state.axial_force[link] - fa.axial_force[link][k]) <= 1e-10 * scale
        normal = {"crank": kin.phi2, "coupler": kin.phi3, "rocker": kin.phi4}
        pairs = {
            ("crank", "O23"): "O23 crank",
            ("coupler", "O23"): "O23 coupler",
            ("coupler", "O34"): "O34 coupler",
            ("rocker", "O34"): "O34 rocker",
            ("rocker", "O41"): "O41",
        }
        for (link, joint), label in pairs.items():
            angle = normal[link][k]
            n = np.array([-math.sin(angle), math.cos(angle)])
            expected = float(fa.joint_forces[label][k] @ n)
            scale = max(np.max(np.abs(fa.joint_forces[label])), 1e-12)
            assert abs(state.normal_force[(link, joint)] - expected) <= 1e-10 * scale
        # the coupler's normal acceleration a.n = c0 + c1 x: at x = 0 it is the crank tip's
        c0, c1 = normal_acceleration(mech, state, "coupler")
        tip = -mech.crank.length * np.array([math.cos(phi), math.sin(phi)])  # centripetal, per w2^2
        n3 = np.array([-math.sin(kin.phi3[k]), math.cos(kin.phi3[k])])
        assert c0 == pytest.approx(float(tip @ n3), abs=1e-12)
        assert c1 == pytest.approx(float(kin.g3[k]), abs=1e-12)


def test_constrained_frequencies_match_fem_core_for_case1_at_two_angles(case1):
    # 8 ANCF elements per link against the mesh-converged paper element (8 elements per link,
    # converged to 1e-6): the goal is 0.1 % for modes 1-5; measured 3e-4 at most.
    angles = np.radians([0.0, 90.0])
    exu = exudyn_frequencies(case1, angles, 5, elements_per_link=8)
    omega, _ = natural_frequencies(ReducedSystem(case1.with_mesh((8, 8, 8))), angles, 5)
    ref = omega / (2 * np.pi)
    np.testing.assert_allclose(exu, ref, rtol=1e-3)
    assert np.max(np.abs(exu / ref - 1)) > 1e-7  # two discretisations: not the same numbers


def test_builder_rejects_a_mesh_of_zero_elements(case1):
    with pytest.raises(ValueError, match="elements_per_link = 0"):
        build_fourbar(case1, 0.0, elements_per_link=0)


def test_cancellation_loads_keep_the_mechanism_straight_at_a_stable_speed(case4):
    # case 4 at 70 rad/s is stable (fem_core: |mu| = 1). With the cancellation loads the
    # straight, rigidly moving coupler is an exact solution: the nominal copy stays within a
    # few micrometres (measured 3.9 um on the 0.5 m coupler; the full model deflects 57 mm at
    # 40 rad/s) and Exudyn's axial force follows the rigid-body analysis (measured 0.3 %).
    run = run_growth(case4, 70.0, revolutions=3, max_revolutions=3, transient=0)
    assert run.status == "ok"
    assert run.peak_deflection < 2e-5
    assert run.axial_force_deviation < 0.01
    assert run.peak_compression_ratio > 0.5  # the coupler does carry a large compressive force


def test_the_forcing_table_repeats_the_forcing_of_the_first_revolution(case1):
    # The pre-step hook looks the cancellation loads up by step (exudyn_models.cancellation.
    # ForcingTable) instead of recomputing the kinematics. A step of revolution 7 gets the values
    # computed at its angle to round-off: the crank angle w t carries round-off growing with t,
    # which moves a load by up to 1.9e-13 of the largest at revolution 40 (measured on cases 1,
    # 2 and 4); held to 2e-11, 100 times that.
    from exudyn_models.benettin import IntegratedModel
    from exudyn_models.cancellation import load_items

    model = IntegratedModel.build(case1, 150.0, RunSettings(elements_per_link=2), copies=2).model
    update_load_variables(model, 0.0)
    table, h = model.forcing_table, model.step_size
    assert table.steps == round(2 * math.pi / (150.0 * h)) > 100
    scale = max(abs(v) for _, v in load_items(model, 0.0))
    for k in (0, 1, 37, table.steps - 1):
        t = (7 * table.steps + k) * h
        direct = np.array([v for _, v in load_items(model, t)])
        np.testing.assert_allclose(table.at(t), direct, rtol=0, atol=2e-11 * scale)
        assert table.at(t) is table.rows[k]  # looked up, not recomputed
    update_load_variables(model, (7 * table.steps + 37) * h)  # the hook sets the row's values
    names = [name for name, _ in load_items(model, 0.0)]
    assert model.load_variables["coupler.c1"].Evaluate() == table.rows[37][names.index("coupler.c1")]
    assert table.at(10.5 * h) is None  # between two steps: computed, not looked up
    update_load_variables(model, 10.5 * h)
    ny = model.load_variables["coupler.ny"].Evaluate()
    assert ny == pytest.approx(dict(load_items(model, 10.5 * h))["coupler.ny"], abs=1e-15)
    # a step that does not divide the revolution has no table: every time is computed
    model.set_step_size(1.001 * h)
    update_load_variables(model, 0.0)
    assert model.forcing_table.steps == 0 and model.forcing_table.at(5 * 1.001 * h) is None


@pytest.fixture(scope="module")
def growth_120(case4, tmp_path_factory):
    """Exudyn's growth study at 120 rad/s (case 4, default settings) as the sweep's task runs it
    (exudyn_models.tasks.run_task, i.e. growth_rate), its record in a results file: two tests
    read it, the cross-check's API resumes from it rather than running the same study again."""
    path = tmp_path_factory.mktemp("growth") / "case4_120.jsonl"
    (record,) = run_sweep(run_task, [SpeedTask(case4, 120.0, RunSettings())], results=path)
    return path, SpeedRecord.from_json(record)


def test_growth_rate_at_120_rad_s_matches_floquet(case4_reference, growth_120):
    # Unstable: fem_core 2.0887 per revolution; Exudyn measured 2.0895 (0.04 %). Tolerance 1 %,
    # the size of the ANCF-against-paper-element frequency differences' effect here.
    _, result = growth_120
    floquet = Floquet().stability(case4_reference, [120.0])
    reference = floquet.growth_per_revolution[0]
    assert result.verdict == "unstable" and result.converged
    # per second against fem_core's own conversion (w ln|mu| / 2 pi): the same 1 %, and a wrong
    # unit on either side (per revolution, per period, Hz for rad/s) would miss it by far
    assert result.growth_rate_per_s == pytest.approx(floquet.growth_rate_per_s[0], rel=1e-2)
    assert result.growth_per_revolution == pytest.approx(reference, rel=1e-2)


def test_growth_rate_at_95_rad_s_is_stable_like_floquet(case4, case4_reference):
    # Stable (fem_core |mu| = 1 to 1e-9): the measured growth must stay within the resolution
    # of a run of at most 24 revolutions (quasi-periodic separation). One run, no convergence
    # study (a quarter of the cost; the study is tested at 120 rad/s): with it, measured
    # 2026-12-22, the base run gave -0.00064 +- 0.017 per revolution, the half step -0.00122 and
    # the 100 times larger perturbation -0.00061, so the study moves nothing the test asserts.
    result = growth_rate(case4, 95.0, check_convergence=False, max_revolutions=24)
    assert Floquet().stability(case4_reference, [95.0]).stable[0]
    assert result.verdict == "stable"
    assert abs(result.growth_per_revolution) < 0.03


def test_material_damping_lowers_growth_as_in_floquet(case4, case4_reference):
    # D = beta K in fem_core against bendingDamping = beta EI, axialDamping = beta EA in Exudyn:
    # at 120 rad/s with beta = 2e-4 s both lower the growth by 0.0532 per revolution (measured
    # 0.05321 and 0.05323); tolerance 3 % of the reduction.
    beta = 2e-4
    floquet = Floquet()
    drop_fem = (
        floquet.stability(case4_reference, [120.0]).growth_per_revolution[0]
        - floquet.stability(case4_reference, [120.0], damping=beta).growth_per_revolution[0]
    )
    undamped = run_growth(case4, 120.0, revolutions=6, max_revolutions=6)
    damped = run_growth(case4, 120.0, revolutions=6, max_revolutions=6, damping=beta)
    drop_exu = undamped.growth_per_revolution - damped.growth_per_revolution
    assert drop_fem > 0.04
    assert drop_exu == pytest.approx(drop_fem, rel=0.03)


def test_modal_damping_ratio_against_exudyn_with_its_stiffness_proportional_equivalent(case4, case4_reference):
    # zeta = 1 % of every mode in fem_core's Floquet against Exudyn with beta = 2 zeta / w1 (w1 the
    # cycle mean of Exudyn's own first frequency, 92.146 rad/s), case 4 at 84.68 rad/s, the peak of the
    # 2pi range 81.95-91.68 rad/s, a first-mode resonance. The two damping models agree on mode 1 and
    # differ elsewhere (beta K gives mode j the ratio zeta w_j / w1 and damps the moving basis too):
    # Floquet (8 modes) with the equivalent beta gives 0.71284 per revolution, with zeta 0.71442 (+0.22 %),
    # its drop 2.2 % smaller. Exudyn (6 revolutions): 0.71296 with damping, 0.78329 without (Floquet
    # 0.78320). Tolerances: 1 % on the damped growth, 4 % on the drop (the model difference and the run's
    # resolution, about 1e-4 per revolution here); Floquet's rtol 1e-8 moves neither by 1e-12.
    from exudyn_models.frequencies import cycle_mean_frequency
    from fem_core.stability.damping import equivalent_stiffness_damping

    zeta, speed = 0.01, 84.68
    beta = equivalent_stiffness_damping(zeta, cycle_mean_frequency(case4))
    floquet = Floquet(rtol=1e-8)
    undamped_ref = floquet.stability(case4_reference, [speed]).growth_per_revolution[0]
    damped_ref = floquet.stability(case4_reference, [speed], damping_ratio=zeta).growth_per_revolution[0]
    undamped = run_growth(case4, speed, revolutions=6, max_revolutions=6).growth_per_revolution
    damped = run_growth(case4, speed, revolutions=6, max_revolutions=6, damping=beta).growth_per_revolution
    assert damped == pytest.approx(damped_ref, rel=0.01)
    assert undamped - damped == pytest.approx(undamped_ref - damped_ref, rel=0.04)
    assert undamped_ref - damped_ref > 0.06


def test_a_sweep_records_solver_and_task_failures_and_goes_on(case4, monkeypatch, tmp_path):
    # Three speeds: 40 rad/s runs, 120 rad/s is the full model whose ramp-up fails in Newton
    # (the coupler deflects by centimetres), and 77 rad/s raises inside the task.
    import exudyn_models.tasks as tasks

    real = tasks.validity_point

    def flaky(mech, speed, settings):
        if speed == 77.0:
            raise RuntimeError("injected failure")
        return real(mech, speed, settings)

    monkeypatch.setattr(tasks, "validity_point", flaky)
    full = RunSettings(linear_stability=False, revolutions=3)
    items = [SpeedTask(case4, w, full) for w in (40.0, 77.0, 120.0)]
    path = tmp_path / "sweep.jsonl"
    records = run_sweep(tasks.run_task, items, results=path, executor=SerialExecutor())
    assert [r["speed_rad_s"] for r in records] == [40.0, 77.0, 120.0]
    assert records[0]["status"] == "ok" and records[0]["bounded"]
    assert records[1]["status"].startswith("error: RuntimeError: injected failure")
    assert records[2]["status"].startswith("solver failure") and records[2]["failed"]
    assert records[2]["bounded"] is None and records[2]["verdict"] == "failed"  # no physical verdict
    assert records[2]["peak_deflection_ratio"] > 0.01  # the deflection seen before the failure
    assert len(read_results(path)) == 3


def test_a_sweep_resumes_from_a_partial_results_file(case4, tmp_path):
    items = [SpeedTask(case4, w) for w in (50.0, 60.0, 70.0)]
    path = tmp_path / "partial.jsonl"
    done = {
        **items[1].key(),
        "status": "ok",
        "growth_per_revolution": 0.125,
        "task": json.dumps(items[1].key(), sort_keys=True),
    }
    path.write_text(json.dumps(done) + "\n" + '{"case": "case4", "speed_ra')  # interrupted mid-line
    calls = []

    def fake(task):
        calls.append(task.speed)
        return {"status": "ok", "growth_per_revolution": task.speed / 1000.0}

    records = run_sweep(fake, items, results=path, executor=SerialExecutor())
    assert sorted(calls) == [50.0, 70.0]  # 60 rad/s came from the file
    assert [r["growth_per_revolution"] for r in records] == [0.05, 0.125, 0.07]
    assert len(read_results(path)) == 3


def test_a_dask_local_cluster_of_two_workers_gives_the_serial_results(case4):
    pytest.importorskip("distributed")
    from compare.sweep import DaskExecutor

    short = RunSettings(revolutions=2, max_revolutions=2)
    items = [SpeedTask(case4, w, short, check_convergence=False) for w in (110.0, 120.0)]
    serial = run_sweep(run_task, items)
    executor = DaskExecutor("local", workers=2)
    try:
        assert executor.workers == 2
        parallel = run_sweep(run_task, items, executor=executor)
    finally:
        executor.close()
    for a, b in zip(serial, parallel, strict=True):
        assert a["growth_per_revolution"] == b["growth_per_revolution"]  # bitwise: same runs
        assert a["runs"]["base"]["steps_per_revolution"] == b["runs"]["base"]["steps_per_revolution"]


def _crash_on_77(task):
    import os

    if task.speed == 77.0:
        os._exit(3)  # what a segfault in a C++ extension does to a worker
    return {"status": "ok", "growth_per_revolution": task.speed / 1000.0}


def test_a_worker_that_dies_is_reported_and_the_sweep_goes_on(case4):
    from compare.sweep import ProcessExecutor

    items = [SpeedTask(case4, w) for w in (50.0, 77.0, 90.0)]
    executor = ProcessExecutor(2)
    try:
        records = run_sweep(_crash_on_77, items, executor=executor)
    finally:
        executor.close()
    assert [r["status"] for r in records[::2]] == ["ok", "ok"]
    assert records[1]["status"].startswith("error: worker process died")
    assert records[2]["growth_per_revolution"] == 0.09


def _slow_crash_on_77(task):
    import time

    time.sleep(0.3)  # long enough that both sweeps have runs in flight when the worker dies
    return _crash_on_77(task)


def test_two_sweeps_on_one_executor_survive_a_worker_that_dies_in_one_of_them(case4):
    # The report maps its growth sweep and its designer runs on one pool at once: a worker that
    # dies breaks every pending run of both, and each sweep retries its own one by one, so only
    # the run that kills its worker again is an error. A review found by reading that two retries
    # could replace the pool under each other (now one thread at a time, and a run cancelled by
    # another's retry is retried, not recorded as an error); this test did not catch that race in
    # 3 runs of the old code, but it does catch the other defect the review found: a closed
    # executor must take no new work (a late thread forked a fresh pool after close()).
    import threading

    from compare.sweep import ProcessExecutor

    executor = ProcessExecutor(2)
    executor.start()
    out = {}

    def sweep(name, speeds):
        out[name] = run_sweep(_slow_crash_on_77, [SpeedTask(case4, w) for w in speeds], executor=executor)

    try:
        threads = [
            threading.Thread(target=sweep, args=("a", (50.0, 77.0, 90.0))),
            threading.Thread(target=sweep, args=("b", (60.0, 70.0, 80.0))),
        ]
        for th in threads:
            th.start()
        for th in threads:
            th.join(timeout=120)
    finally:
        executor.close()
    assert [r["status"] for r in out["b"]] == ["ok"] * 3
    assert [r["growth_per_revolution"] for r in out["b"]] == [0.06, 0.07, 0.08]
    assert out["a"][1]["status"].startswith("error: worker process died")
    assert [r["status"] for r in out["a"][::2]] == ["ok", "ok"]
    with pytest.raises(RuntimeError, match="closed"):
        list(executor.map_unordered(_crash_on_77, [SpeedTask(case4, 50.0)]))


def test_verdicts_near_the_stability_threshold_are_marginal_not_failures():
    # compare_verdicts: the reference's own threshold is STABLE_GROWTH = 0.01 per revolution and
    # an Exudyn run resolves growth to 3 x 0.003; the case found by the full report (case 3 at
    # 64.0 rad/s: reference 0.0148, Exudyn stable) is marginal, a clear disagreement is not.
    from compare.crosscheck import compare_verdicts

    assert compare_verdicts("stable", 0.0148) == "marginal"
    assert compare_verdicts("stable", 0.05) == "disagree"
    assert compare_verdicts("unstable", 0.005) == "marginal"  # a weak tongue below the threshold
    assert compare_verdicts("unstable", 0.0) == "disagree"  # exactly stable (|mu| = 1): resolvable
    assert compare_verdicts("failed", 0.0148) == "disagree"
    assert compare_verdicts("unstable", 2.09) == "agree"


def test_growth_crosscheck_of_one_speed_against_the_reference(case4, growth_120):
    # compare.crosscheck.growth_crosscheck, the API behind the report's growth table, for a
    # user's own speed list: case 4 at 120 rad/s. The reference (10 modes, 64 coefficient
    # harmonics) and the paper's setting (2 modes, N1 = 16) are checked against a second method
    # computed here: the same modal equations built in this test and integrated over one
    # revolution by scipy's DOP853, not by fem_core's Floquet integrator. Measured agreement
    # 2e-13 (10 modes) and 8e-13 (2 modes); tolerance 1e-8, far below what the two settings
    # differ by (2.0890 against 2.0818 per revolution) or a wrong speed would move. Exudyn is
    # checked against that independent reference within 1 %, as in the test above.
    from compare.crosscheck import SelectedSpeed, growth_crosscheck
    from fem_core.stability.analysis import stability_analysis

    analysis = stability_analysis(ReducedSystem(case4), PAPER)
    chosen = [SelectedSpeed(120.0, "unstable range", 105.0, 250.0, 1, 8.0)]
    (row,) = growth_crosscheck(case4, analysis, chosen, results=growth_120[0])  # the fixture's run, resumed
    assert len(read_results(growth_120[0])) == 1  # resumed, not run again under another key
    reference = _growth_by_scipy(PeriodicSystem.from_modal(modal_model(ReducedSystem(case4), 10), 64), 120.0)
    paper = _growth_by_scipy(PeriodicSystem.from_modal(modal_model(ReducedSystem(case4), 2), 16), 120.0)
    assert row.reference_growth == pytest.approx(reference, rel=1e-8)
    assert row.paper_method_growth == pytest.approx(paper, rel=1e-8)
    assert row.verdict_check == "agree" and row.exudyn_converged
    assert abs(row.relative_difference) <= 1e-2
    assert row.exudyn_growth == pytest.approx(reference, rel=1e-2)


def _growth_by_scipy(system, speed: float) -> float:
    """ln max|mu| of f'' + (lam / w^2 + p) f + c f' = 0 (' = d/dphi, e = 1) over phi in [0, 2 pi],
    from the system's Fourier coefficients, by scipy's DOP853 (rtol 1e-10): an integrator
    independent of fem_core's Floquet."""
    from closed_forms import modal_equations
    from scipy.integrate import solve_ivp

    n = system.n
    rhs = modal_equations(system, speed)
    sol = solve_ivp(rhs, (0.0, 2.0 * np.pi), np.eye(2 * n).ravel(), method="DOP853", rtol=1e-10, atol=1e-12)
    assert sol.success
    monodromy = sol.y[:, -1].reshape(2 * n, 2 * n)
    return float(np.log(np.max(np.abs(np.linalg.eigvals(monodromy)))))


_STOP = None  # the event test_a_stopped_sweep_keeps_what_came_before_and_nothing_after sets


def _square_then_stop_at_2(x):
    if x == 2:
        _STOP.set()  # what the report's main thread does on Ctrl-C, while this run finishes
    return {"value": x * x, "status": "ok"}


def test_a_stopped_sweep_keeps_what_came_before_and_nothing_after(tmp_path):
    # The report runs its sweep in a background thread (compare/report/background.py); on Ctrl-C
    # the main thread sets the stop event before the workers are killed, and a run that returns
    # after it (here the one that set it) is not recorded: a killed run's record would be a
    # failure reused by the next report as if it were a result.
    import threading

    from compare.report.background import Background

    global _STOP
    _STOP = threading.Event()
    results = tmp_path / "sweep.jsonl"
    with pytest.raises(SweepStopped, match="stopped with 1 of 3 records"):
        run_sweep(_square_then_stop_at_2, [1, 2, 3], lambda x: {"x": x}, results, SerialExecutor(), stop=_STOP)
    assert [(r["x"], r["value"]) for r in read_results(results)] == [(1, 1)]
    # Background hands back the work's value, or raises its exception where it is waited for
    assert Background(lambda stop: 7, in_background=True).result() == 7
    with pytest.raises(ZeroDivisionError):
        Background(lambda stop: 1 / 0, in_background=True).result()
