"""The forced steady-state response (fem_core.response, docs/formulation.md section 23) against
independent references: its own time-domain route (the monodromy), a quasi-static closed form,
the harmonic balance's critical speeds, Floquet, and the full Exudyn model; and `fourbar response`.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from closed_forms import quasi_static_chord_deflection

from compare.cli import main
from fem_core.assembly import ReducedSystem
from fem_core.mechanism import load_mechanism
from fem_core.response import ViscousDamping, forced_response, response_model
from fem_core.response_stability import harmonic_state, monodromy_state, response_stability
from fem_core.settings import ModelSettings
from fem_core.stability import Floquet, HarmonicBalance


@pytest.fixture(scope="module")
def steel():
    return load_mechanism("steel-crank-rocker")


@pytest.fixture(scope="module")
def steel_system(steel):
    return ReducedSystem(steel)


@pytest.fixture(scope="module")
def steel_model(steel_system):
    return response_model(steel_system, ModelSettings(modes=2))


def test_harmonic_balance_and_the_monodromy_give_the_same_periodic_solution(steel_system, steel_model):
    # Two routes to the periodic solution of (R1): harmonic balance in the frequency domain, and
    # x0 = (I - Phi(2 pi))^-1 x_p from the sixth-order Magnus integration of the augmented system
    # over one revolution (same truncated series). 40 rad/s, 2 modes, undamped, with beta K damping
    # and with a modal damping ratio of 2 %: measured 2e-10, 9e-10 and 9e-10 of the state (the
    # harmonics of the response there decay below 1e-8, the time integration is converged at 1024
    # steps to 1e-12); tolerance 1e-8.
    for damping in (
        None,
        ViscousDamping.stiffness_proportional(steel_model.modal, 2e-4),
        ViscousDamping.modal_ratio(steel_model.modal, 0.02),
    ):
        response = forced_response(steel_model, [40.0], damping)
        state, _ = monodromy_state(steel_model, 40.0, 1024, damping)
        hb = harmonic_state(response)
        assert np.max(np.abs(state - hb)) <= 1e-8 * np.max(np.abs(hb))
    # 150 rad/s, 4 modes: the harmonic balance converges spectrally onto the time-domain solution
    # (measured 2.1e-4 with H = 32, 3.4e-6 with H = 64), and its truncation estimate (the top
    # quarter's share) is of the size of that error (2.6e-4, 5.1e-6)
    errors = []
    for harmonics in (32, 64):
        model = response_model(steel_system, ModelSettings(modes=4), harmonics)
        response = forced_response(model, [150.0])
        state, multipliers = monodromy_state(model, 150.0, 2048)
        hb = harmonic_state(response)
        errors.append(np.max(np.abs(state - hb)) / np.max(np.abs(hb)))
        assert 0.2 * errors[-1] < response.truncation[0] < 5.0 * errors[-1]
    assert errors[1] < 0.05 * errors[0] and errors[1] < 1e-5
    # the homogeneous part's multipliers: the augmented integration against Floquet (canonical,
    # adaptive), two independent integrations of the same equations, measured 1.2e-13
    floquet = np.sort_complex(Floquet().multipliers(model.periodic, [150.0])[0])
    assert np.max(np.abs(np.sort_complex(multipliers) - floquet)) < 1e-9


def test_at_low_speed_the_response_is_the_quasi_static_beam_with_two_modes_and_the_static_correction(
    steel, steel_system, steel_model
):
    # Steel crank-rocker at 5 rad/s: the first natural frequency (470 rad/s) is 94 times the
    # crank speed, so the coupler and rocker bend quasi-statically like simply supported beams
    # under their own d'Alembert load (tests/closed_forms.py, on a fine grid of 401 points x 1024
    # angles). Tolerance 0.2 %: what the closed form leaves out, the axial force (compression
    # below 1e-3 of the Euler load) and the dynamic amplification of the loading harmonics k w2
    # ((k w2 / w1)^2 < 0.2 % for the dominant k <= 4); measured 0.03 % (coupler), 0.01 % (rocker).
    response = forced_response(steel_model, [5.0])
    phi2 = steel_model.phi2
    for name in ("coupler", "rocker"):
        length = getattr(steel, name).length
        x = np.linspace(0.0, length, 401)
        reference = np.abs(quasi_static_chord_deflection(steel, name, 5.0, x, phi2))
        k, p = np.unravel_index(np.argmax(reference), reference.shape)
        peaks = response.links[name]
        assert peaks.deflection[0] == pytest.approx(reference[k, p], rel=2e-3)
        assert peaks.deflection_x[0] == pytest.approx(x[p], abs=0.02 * length)
        assert peaks.deflection_phi2[0] == pytest.approx(phi2[k], abs=np.radians(2.0))
    # the peak bending stress of the same beams: M(x) = q0 x (L - x) / 2 + qL x (L^2 - x^2) / (6 L),
    # sigma = M h / (2 I); the same tolerance (measured 0.1 %), and 250 MPa gives the ratio
    for name in ("coupler", "rocker"):
        link = getattr(steel, name)
        length = link.length
        x = np.linspace(0.0, length, 401)[None, :]
        q0, ql = _closed_form_loads(steel, name, 5.0, phi2)
        moment = q0[:, None] * x * (length - x) / 2.0 + ql[:, None] * x * (length**2 - x**2) / (6.0 * length)
        stress = np.abs(moment) * link.thickness / (2.0 * link.second_moment)
        assert response.links[name].stress[0] == pytest.approx(stress.max(), rel=2e-3)
        assert response.links[name].stress_ratio[0] == pytest.approx(stress.max() / 250e6, rel=2e-3)
    # without the static correction of the modes above 2, two modes miss the rocker's peak by 3.7 %
    # and its stress by 4 %: the correction is what makes few modes enough
    plain = forced_response(response_model(steel_system, ModelSettings(modes=2), static_correction=False), [5.0])
    assert abs(plain.links["rocker"].deflection[0] / response.links["rocker"].deflection[0] - 1.0) > 0.02


def _closed_form_loads(mech, name, speed, phi2):
    """(q0, qL) of tests/closed_forms.py: the uniform and the triangular part of the load."""
    from fem_core.kinematics import kinematics

    kin = kinematics(mech, phi2)
    link = getattr(mech, name)
    if name == "coupler":
        a0, a1 = -mech.crank.length * np.sin(phi2 - kin.phi3), kin.g3
    else:
        a0, a1 = np.zeros_like(phi2), kin.g4
    return -link.mass_per_length * a0 * speed**2, -link.mass_per_length * a1 * link.length * speed**2


def test_the_response_is_singular_at_the_2pi_critical_speeds_of_harmonic_balance(steel_system):
    # The harmonic-balance matrix of the forced equations is the one whose singular points are
    # the 2 pi critical speeds of section 8 (same H, coefficients to 2H): approaching one, the
    # periodic response grows like 1 / |w - w_c| (forced resonance). 10 times closer: 10 times
    # larger, within 2 % (the regular part of the response; measured 0.1 %).
    model = response_model(steel_system, ModelSettings(modes=2), 16)
    critical = HarmonicBalance(16, 32, convergence_drop=0).critical_speeds(model.periodic).period_2pi
    w_c = float(critical[np.argmin(np.abs(critical - 300.0))])
    far, near = forced_response(model, [w_c * (1 + 1e-5), w_c * (1 + 1e-6)]).links["coupler"].deflection
    assert near / far == pytest.approx(10.0, rel=2e-2)


def test_the_periodic_solution_is_flagged_unstable_inside_an_unstable_range(steel_model):
    # The steel crank-rocker's combination band 332.74-334.01 rad/s (2 modes, README) against
    # the stable gap at 331.7 rad/s (the midpoint that missed the band, section 12): the verdict
    # on the periodic solution, fixed-step Floquet, against the adaptive Floquet of the same
    # equations (the verdict, and max|mu| to 1e-6: the step only moves boundaries, by O(h^6))
    speeds = [331.7, 333.9]
    stability = response_stability(steel_model, speeds)
    assert stability.verdicts == ("stable", "unstable")
    adaptive = Floquet().stability(steel_model.periodic, speeds).max_multiplier
    assert stability.max_multiplier == pytest.approx(adaptive, rel=1e-6)
    assert adaptive[1] > 1.02
    # below the lowest speed Floquet resolves, no verdict
    assert response_stability(steel_model, [1.0]).verdicts == ("not judged",)


def test_the_full_exudyn_model_bends_the_links_as_much_at_a_dynamic_speed():
    # Case 1 at 12.5 rad/s with beta K damping (2e-4 s, 1.4 to 2.6 % of critical for the first
    # mode): the first mode (137-264 rad/s over the cycle) lies among the loading harmonics 11-21,
    # so the response is dynamic, not quasi-static (its peaks are 1.1 to 1.4 times the w2^2 scaling
    # of those at 5 rad/s), and needs H = 64 harmonics (with H = 32 the rocker's peak moves by 3 %).
    # Same measure on both sides: the deflection from the chord at the full model's 9 nodes per
    # link, Exudyn sampled 512 times per revolution after the ramp-up's transient has decayed
    # (each measured revolution repeats the last to 1e-4). Tolerance 2 %: the peaks are 0.11 to
    # 0.15 % of the links' lengths, where the geometric nonlinearity is negligible; measured
    # -0.05 % (crank), -0.06 % (coupler), +0.37 % (rocker). The full table, to 30 rad/s and on the
    # steel linkage, is in docs/formulation.md section 23.
    from compare.crosscheck import exudyn_nodes, forced_settings
    from exudyn_models.validity import validity_point

    case1 = load_mechanism("case1")
    system = ReducedSystem(case1)
    model = response_model(system, ModelSettings(modes=4), 64, sample_points=exudyn_nodes(case1))
    damping = ViscousDamping.stiffness_proportional(model.modal, 2e-4)
    response = forced_response(model, [12.5], damping)
    point = validity_point(
        case1, 12.5, forced_settings(2e-4, revolutions=2, ramp_revolutions=2.0, settle_revolutions=1.0)
    )
    assert point.status == "ok" and point.bounded
    for name in ("crank", "coupler", "rocker"):
        assert point.peak_deflection_by_link[name] == pytest.approx(response.links[name].deflection[0], rel=2e-2)


# ------------------------------------------------------------------------------ the command
def test_response_json_gives_every_flexible_link_and_the_stress_ratio_only_with_a_yield_strength(capsys, tmp_path):
    two_modes = ["--modes", "2", "--check-modes", "0"]
    assert main(["response", "steel-crank-rocker", "--speeds", "40", "333.9", *two_modes, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["speeds_rad_s"] == [40.0, 333.9]
    assert set(out["links"]) == {"crank", "coupler", "rocker"}
    coupler = out["links"]["coupler"]
    assert coupler["stress_ratio"] == pytest.approx([s / 250e6 for s in coupler["peak_stress_pa"]], rel=1e-12)
    assert coupler["peak_deflection_m"][0] == pytest.approx(7.37e-4, rel=2e-3)  # Exudyn, 40 rad/s: 0.7374 mm
    assert out["stability"]["verdict"] == ["stable", "unstable"]
    assert "null" in out["assumptions"] or "none" in out["assumptions"]
    # the paper's case 1 gives no yield strength: no ratio (null), nothing assumed
    assert main(["response", "case1", "--speeds", "20", "--modes", "2", "--check-modes", "0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert all(link["stress_ratio"] is None for link in out["links"].values())
    assert all(link["yield_strength_pa"] is None for link in out["links"].values())
    # case 4 with rigid = true crank and rocker: only the coupler is flexible, only it is reported
    case4 = load_mechanism("case4").replace_link("crank", rigid=True).replace_link("rocker", rigid=True)
    path = tmp_path / "case4-rigid.toml"
    path.write_text(case4.to_toml())
    assert main(["response", str(path), "--speeds", "20", "--modes", "2", "--check-modes", "0", "--json"]) == 0
    assert set(json.loads(capsys.readouterr().out)["links"]) == {"coupler"}


def test_response_writes_its_figure_and_table_and_refuses_bad_input(tmp_path, capsys):
    out = tmp_path / "resp"
    csv = tmp_path / "r.csv"
    argv = ["response", "case1", "--speed-range", "5:30:4", "--modes", "2", "--check-modes", "0"]
    code = main([*argv, "--out", str(out), "--csv", str(csv)])
    assert code == 0
    assert (out / "response.png").stat().st_size > 10_000
    lines = csv.read_text().splitlines()
    assert len(lines) == 1 + 4 * 3 and lines[0].startswith("speed_rad_s,link,peak_deflection_mm")
    assert (out / "response.csv").read_text() == csv.read_text()
    capsys.readouterr()
    for argv, message in (
        (["--speeds", "0"], "crank speeds must be positive"),
        (["--speeds", "10", "--harmonics", "300"], "harmonics = 300"),
        (["--speeds", "10", "--workers", "2"], "--workers 2: not used without --exudyn"),
        (["--speeds", "10", "--damping", "-1"], "damping = -1.0"),
        (["--speed-range", "30:5"], "needs 0 < LO < HI"),
    ):
        assert _exit_code(["response", "case1", *argv]) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err


def _exit_code(argv) -> int:
    """main's status, or argparse's (it exits on a malformed option value)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def test_response_exudyn_compares_each_link_with_the_full_models_record(tmp_path, capsys):
    # The full model's record of the steel linkage at 40 rad/s, as `fourbar response
    # steel-crank-rocker --speeds 40 --exudyn` wrote it (13.5 s of Exudyn; 512 samples per
    # revolution, each link's own peak at its 9 nodes), reused from --results by its whole key:
    # the command compares without running Exudyn again. fem_core at the same nodes gives those
    # peaks within 0.05 % with 10 modes (measured -0.04, +0.01, +0.03 %; the deflection is 0.2 % of the length,
    # quasi-static: first mode 470 rad/s); tolerance 0.1 %.
    from compare.crosscheck import forced_settings
    from compare.sweep import key_text
    from exudyn_models.records import SpeedRecord
    from exudyn_models.tasks import SpeedTask

    steel = load_mechanism("steel-crank-rocker")
    key = SpeedTask(steel, 40.0, forced_settings(0.0)).key()
    measured = {"crank": 1.5422144795938513e-05, "coupler": 7.374308284580402e-04, "rocker": 4.629779401516455e-04}
    record = SpeedRecord(
        status="ok", failed=False, verdict="small", bounded=True, small=True, peak_deflection_by_link_m=measured
    ).to_json()
    results = tmp_path / "steel.jsonl"
    results.write_text(json.dumps({**record, **key, "task": key_text(key)}) + "\n")
    argv = ["response", "steel-crank-rocker", "--speeds", "40", "--exudyn", "--results", str(results)]
    assert main([*argv, "--harmonics", "64", "--modes", "10", "--check-modes", "0", "--json"]) == 0
    captured = capsys.readouterr()
    assert "1 of 1 results reused" in captured.err
    rows = {row["link"]: row for row in json.loads(captured.out)["exudyn"]}
    assert set(rows) == set(measured)
    for name, value in measured.items():
        assert rows[name]["exudyn"] == value and rows[name]["status"] == "ok"
        assert abs(rows[name]["difference"]) < 1e-3
        assert rows[name]["fem_core_at_nodes"] <= rows[name]["fem_core"]  # 9 nodes within the fine sampling


def test_response_chooses_its_modes_where_the_papers_two_miss_the_instability(capsys):
    # Case 1 at 114.7 rad/s: 2 modes call the periodic solution stable, more modes find it
    # unstable with max|mu| = exp(0.8545) per revolution in Exudyn's ANCF model (README). The
    # default chooses the modes by the verdicts and the peaks (docs/formulation.md section 23.1)
    # and lands within 2 % of Exudyn's multiplier (measured 0.2 %: the models' element and mesh
    # differ); --modes 2 keeps its stable verdict and warns that it needs more modes.
    assert main(["response", "case1", "--speeds", "114.7", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["model"]["chosen"] == "converged" and out["peak_convergence"]["converged"]
    assert out["model"]["modes"] >= 6 and out["stability"]["verdict"] == ["unstable"]
    assert out["stability"]["max_multiplier"][0] == pytest.approx(np.exp(0.8545), rel=0.02)
    changes = out["peak_convergence"]["largest_change"]
    assert max(changes[-2:]) <= out["peak_convergence"]["tolerance"] < changes[0]
    assert main(["response", "case1", "--speeds", "114.7", "--modes", "2", "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["stability"]["verdict"] == ["stable"]
    assert "2 modes are not enough at these speeds" in captured.err


def test_below_the_models_lowest_resolved_speed_fewer_modes_judge_and_say_so(capsys):
    # Issue 20, item 6: with 10 modes Floquet resolves the steel linkage only from 76.9 rad/s,
    # above most of its useful range. Below it each verdict now comes from the largest model
    # (2 modes apart) whose integration resolves that speed, and the output says which: at 20,
    # 40, 60 and 100 rad/s the models of 4, 6, 8 and 10 modes. The rule checked here against
    # each model's own lowest resolved speed (Floquet.min_speed), and each verdict against that
    # model's response_stability computed here.
    from fem_core.modal import modal_model
    from fem_core.stability import PeriodicSystem

    speeds = [20.0, 40.0, 60.0, 100.0]
    argv = ["response", "tests/data/steel.toml", "--speeds", *map(str, speeds), "--modes", "10", "--check-modes"]
    assert main([*argv, "0", "--json"]) == 0
    stability = json.loads(capsys.readouterr().out)["stability"]
    assert stability["modes"] == [4, 6, 8, 10]
    assert "at 3 speed(s) from 20 to 60 rad/s the verdict comes from 4-8 modes instead" in stability["checked"]
    system = ReducedSystem(load_mechanism("tests/data/steel.toml"))
    floor = {m: Floquet().min_speed(PeriodicSystem.from_modal(modal_model(system, m), 64)) for m in (4, 6, 8, 10, 12)}
    for w, m, verdict in zip(speeds, stability["modes"], stability["verdict"], strict=True):
        assert floor[m] <= w and (m == 10 or floor[m + 2] > w)
        own = response_stability(response_model(system, ModelSettings(modes=m)), [w])
        assert verdict == own.verdicts[0] and stability["max_multiplier"][speeds.index(w)] == pytest.approx(
            own.max_multiplier[0], rel=1e-9
        )
