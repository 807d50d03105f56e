"""fourbar critical-speeds, growth and chart: output formats and errors."""

import json

import numpy as np
import pytest

from compare.cli import main


def run(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def test_critical_speeds_json_schema_and_units(capsys):
    rc, out, _ = run(
        ["critical-speeds", "case3", "--speed-range", "300:600", "--units", "rpm", "--json", "--paper"]
        + ["--check-modes", "0"],
        capsys,
    )
    assert rc == 0 and out.count("\n") == 1
    data = json.loads(out)
    assert data["case"] == "case3"
    assert set(data["critical_speeds_rad_s"]) == {"2pi", "4pi"}
    lo, hi = 300 / 9.549296585513721, 600 / 9.549296585513721
    speeds = data["critical_speeds_rad_s"]["2pi"] + data["critical_speeds_rad_s"]["4pi"]
    assert speeds and all(lo <= w <= hi for w in speeds)
    for r in data["unstable_ranges"]:
        assert set(r) >= {
            "order",
            "lower_rad_s",
            "upper_rad_s",
            "lower_period",
            "upper_period",
            "predominant_link",
            "midpoint_multiplier",
        }
        assert r["midpoint_multiplier"] > 1.0 and r["predominant_link"] in ("crank", "coupler", "rocker")
    assert data["settings"]["modes"] == 2 and data["settings"]["harmonics"] == 33


def test_critical_speeds_case4_reports_table7_side_by_side(capsys):
    # the paper's setting, as the paper computed it: no modal check (tests/test_modal_check.py has it)
    rc, out, _ = run(["critical-speeds", "case4", "--json", "--paper", "--check-modes", "0"], capsys)
    data = json.loads(out)
    assert "modal_check" not in data
    t7 = data["paper_table7"]
    assert [r["order"] for r in t7["ranges"]] == [1, 2, 3, 4, 5, 6]
    # our physics: the paper's widest "stable gap" 202.7-465.4 rad/s is unstable throughout
    gap = t7["stable_gaps"][-1]
    assert gap["paper_stable_gap_rad_s"] == [202.679, 465.448] and gap["fraction_unstable_ours"] == 1.0
    assert data["diagnostics"]["coupler_euler_speed_rad_s"] == pytest.approx(64.0, abs=0.5)
    rc, text, _ = run(["critical-speeds", "case4", "--paper", "--check-modes", "0"], capsys)
    assert rc == 0 and "Table 7" in text and "Euler load" in text
    assert "modal check: none (--check-modes 0): whether more modes change these verdicts is not known" in text


def test_growth_json(capsys):
    rc, out, _ = run(["growth", "case4", "--speeds", "95", "120", "--json", "--paper", "--check-modes", "0"], capsys)
    data = json.loads(out)
    assert data["method"] == "floquet-modal" and data["speeds_rad_s"] == [95.0, 120.0]
    assert data["stable"] == [True, False]
    # what the model was made of (the issue-19 trial found these missing)
    assert (data["element"], data["mesh"], data["nfft"], data["derivative"]) == (
        "yu-cleghorn-3node",
        [2, 4, 4],
        1024,
        "five-point",
    )
    # a second method on the same equations: Hill's method (the harmonic-balance determinant's
    # characteristic exponents), which agrees with Floquet to 1e-6 relative in growth
    from fem_core.assembly import ReducedSystem
    from fem_core.mechanism import load_mechanism
    from fem_core.modal import modal_model
    from fem_core.stability import HarmonicBalance, PeriodicSystem

    modal = modal_model(ReducedSystem(load_mechanism("case4")), 2)
    hill = HarmonicBalance().stability(PeriodicSystem(modal.lam, modal.c, modal.p, 16), [95.0, 120.0])
    assert hill.stable.tolist() == [True, False]
    assert data["growth_rate_per_s"][1] == pytest.approx(float(hill.growth_rate_per_s[1]), rel=1e-6)


def test_chart_writes_files(tmp_path, capsys):
    rc, out, _ = run(
        ["chart", "case2", "--e-steps", "6", "--speed-range", "100:300", "--out", str(tmp_path), "--json"], capsys
    )
    data = json.loads(out)
    assert rc == 0 and data["e_steps"] == 6
    # the chart names its model and says that its modal convergence is not checked
    assert data["model"]["modes"] == 2 and data["model"]["coef_harmonics"] == 16
    assert (data["model"]["harmonics"], data["model"]["derivative"]) == (33, "five-point")
    assert data["model"]["modal_convergence"].startswith("whether more modes change this chart is not checked")
    rows = open(data["files"]["intervals_csv"]).read().splitlines()
    assert rows[0] == "e,lower_rad_s,upper_rad_s,max_multiplier,state"
    states = {line.rsplit(",", 1)[1] for line in rows[1:]}
    assert "unstable" in states and "stable" in states
    assert open(data["files"]["figure_png"], "rb").read(4) == b"\x89PNG"


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["critical-speeds", "case1", "--speed-range", "50:10"], "speed-range = '50:10'"),
        (["growth", "case1", "--speed-range", "1:2:3:4"], "expected LO:HI[:N]"),
        (["critical-speeds", "case1", "--speed-range", "10:20:3"], "N is not used here"),
        (["growth", "case1", "--speeds", "1e300"], "faster than any linkage"),
        (["frequencies", "case1", "--phi2", "nan"], "phi2 = 'nan': must be finite"),
        (["frequencies", "case1", "--phi2", "1e300"], "phi2 = 1e+300: must be at most 360"),
        (
            ["growth", "case2", "--nfft", "16", "--coef-harmonics", "16", "--modes", "2", "--speeds", "100"],
            "coef-harmonics = 16: must be at most nfft / 2 = 8 (16 crank angles resolve harmonics up to 8)",
        ),
        (
            ["critical-speeds", "case2", "--nfft", "16", "--modes", "2"],
            "coef-harmonics = 64 (the default with --modes): must be at most nfft / 2 = 8",
        ),
        (["chart", "case2", "--nfft", "16"], "coef-harmonics = 16 (the default): must be at most nfft / 2 = 8"),
        (["frequencies", "case1", "--mesh", "-1,4,4"], "crank.elements = -1: must be at least 1"),
        (["growth", "case1", "--speeds", "0"], "speeds = 0.0"),
        (["growth", "case1", "--speed-range", "10:20:0"], "N must be at least 2"),
        # one speed from a range would silently drop HI
        (["growth", "case1", "--speed-range", "10:20:1"], "speed-range = '10:20:1': N must be at least 2"),
        (["frequencies", "case1", "--mesh", "2,0,4"], "mesh = '2,0,4': coupler.elements = 0: must be at least 1"),
        (["chart", "case1", "--speed-range", "a:b"], "expected numbers"),
    ],
)
def test_bad_speed_ranges_exit_2(argv, expected, capsys):
    rc, _, err = run(argv, capsys)
    assert rc == 2 and expected in err and "Traceback" not in err


def test_critical_speeds_text_lists_the_stable_gaps_widest_first(capsys):
    # issue 20, item 1: the text names the gaps (the CSV and JSON always had them), not only
    # their number; the same gaps as the JSON's, widest first, in the units asked for.
    argv = ["critical-speeds", "case3", "--speed-range", "300:600", "--units", "rpm", "--paper", "--check-modes", "0"]
    rc, text, _ = run(argv, capsys)
    rc_json, out, _ = run(argv + ["--json"], capsys)
    assert rc == rc_json == 0
    gaps = sorted(json.loads(out)["stable_gaps"], key=lambda g: g["lower_rad_s"])
    # gaps that touch (one's upper bound is the next one's lower) are one stretch in the text
    stretches = [[gaps[0]["lower_rad_s"], gaps[0]["upper_rad_s"]]]
    for g in gaps[1:]:
        if g["lower_rad_s"] == stretches[-1][1]:
            stretches[-1][1] = g["upper_rad_s"]
        else:
            stretches.append([g["lower_rad_s"], g["upper_rad_s"]])
    rpm = 60 / (2 * 3.141592653589793)
    widths = sorted(((hi - lo) * rpm for lo, hi in stretches), reverse=True)
    block = text.split("Stable gaps (rpm), widest first")[1].split("\n", 1)[1]
    table = block.split("\n\n")[0].splitlines()[1:]
    assert len(table) == len(stretches) >= 2
    printed = [float(line.split()[2]) for line in table]
    assert printed == pytest.approx(widths, rel=1e-3)  # printed to 4 significant digits


def test_min_width_and_min_growth_shorten_the_table_not_the_results(capsys):
    # issue 20, item 2 (in part): the steel linkage's default window lists 64 ranges, many
    # narrower than a rad/s with growth near 1e-9 per revolution; --min-width / --min-growth
    # leave those out of the text table and say how many, while the JSON keeps every range.
    argv = ["critical-speeds", "steel-crank-rocker", "--paper", "--check-modes", "0", "--speed-range", "150:400"]
    rc, out, _ = run(argv + ["--json"], capsys)
    ranges = json.loads(out)["unstable_regions"]  # the text table's rows (adjacent ranges joined)
    rc_text, text, _ = run(argv + ["--min-width", "1", "--min-growth", "0.01"], capsys)
    assert rc == rc_text == 0
    kept = [
        r
        for r in ranges
        if (r["upper_rad_s"] is None or r["upper_rad_s"] - r["lower_rad_s"] >= 1.0)
        and np.log(r["max_multiplier_scanned"]) >= 0.01
    ]
    assert 0 < len(kept) < len(ranges)
    assert f"({len(ranges) - len(kept)} of {len(ranges)} rows not listed" in text
    table = text.split("Unstable ranges (rad/s):\n")[1].split("\n\n")[0].splitlines()
    rows = [line for line in table if line.strip() and line.split()[0].isdigit()]
    assert [float(line.split()[1]) for line in rows] == pytest.approx([r["lower_rad_s"] for r in kept], abs=1e-4)


def test_adjacent_unstable_ranges_are_one_region_where_the_state_does_not_change(tmp_path, capsys):
    # Issue 20, item 2: on the steel linkage (2 modes) a 4 pi tongue (281.9-295.4 rad/s) and a
    # 2 pi one overlap; harmonic balance's critical speeds at 295.44 and 296.36 rad/s cut the
    # unstable speeds into three ranges that touch. The text lists them as one region, the JSON
    # gives the region with its parts, the CSV numbers each part's region. Independent check of
    # the join: Floquet, integrated here at 1e-6 relative either side of each interior speed,
    # finds the motion unstable on both sides (max|mu| > 1 + 1e-6), so the state does not change.
    from fem_core.assembly import ReducedSystem
    from fem_core.mechanism import load_mechanism
    from fem_core.modal import modal_model
    from fem_core.stability import Floquet, PeriodicSystem

    steel = "tests/data/steel.toml"
    argv = ["critical-speeds", steel, "--modes", "2", "--check-modes", "0", "--speed-range", "270:340"]
    rc, out, _ = run([*argv, "--json", "--csv", str(tmp_path / "cs.csv")], capsys)
    data = json.loads(out)
    ranges, regions = data["unstable_ranges"], data["unstable_regions"]
    assert rc == 0 and len(ranges) == 5 and len(regions) == 3
    (joined,) = [r for r in regions if r["interior_rad_s"]]
    parts = [ranges[k] for k in joined["parts"]]
    assert len(parts) == 3 and joined["lower_rad_s"] == parts[0]["lower_rad_s"] == pytest.approx(281.893, abs=1e-3)
    assert joined["upper_rad_s"] == parts[-1]["upper_rad_s"] == pytest.approx(326.222, abs=1e-3)
    assert [p["upper_rad_s"] for p in parts[:-1]] == [q["lower_rad_s"] for q in parts[1:]] == joined["interior_rad_s"]
    assert joined["max_multiplier_scanned"] == max(p["max_multiplier_scanned"] for p in parts)
    # the order of a 2 pi region comes from a 2 pi critical speed (its bound or one inside it)
    # nearest its peak: even, as every 2 pi-periodic solution's (a 4 pi one's is odd)
    assert joined["type"] == "2pi" and joined["order"] == 4
    assert joined["order_from_rad_s"] in [w for w in data["critical_speeds_rad_s"]["2pi"]]
    for r in regions:
        if r["type"] in ("2pi", "4pi") and r["order_from_rad_s"] is not None:
            assert r["order"] % 2 == (0 if r["type"] == "2pi" else 1)
    critical = data["critical_speeds_rad_s"]["2pi"] + data["critical_speeds_rad_s"]["4pi"]
    assert all(any(abs(w - c) < 1e-9 for c in critical) for w in joined["interior_rad_s"])
    system = PeriodicSystem.from_modal(modal_model(ReducedSystem(load_mechanism(steel)), 2), 64)
    sides = [w * f for w in joined["interior_rad_s"] for f in (1 - 1e-6, 1 + 1e-6)]
    assert np.all(Floquet().stability(system, sides).max_multiplier > 1 + 1e-6)
    # the text: one row for the region, and a line that says how the rows were joined
    rc, text, _ = run(argv, capsys)
    assert "(5 ranges in 3 rows: 2 critical speed(s) lie inside an unstable region" in text
    assert sum("4pi/2pi +2 inside" in line for line in text.splitlines()) == 1
    lines = (tmp_path / "cs.csv").read_text().splitlines()
    header = next(x for x in lines if x.startswith("state,")).split(",")
    rows = [dict(zip(header, x.split(","), strict=True)) for x in lines if x.startswith(("stable", "unstable"))]
    assert [r["region"] for r in rows if r["state"] == "unstable"] == ["1", "1", "1", "2", "3"]


def test_an_ambiguous_order_is_flagged_and_its_energies_match_the_periodic_solution_integrated(capsys):
    # Issue 20, item 3. The order of a range is twice the index of the harmonic with the most
    # energy in the periodic solution at its critical speed; where the next harmonic has at least
    # half as much, either order fits and the output says so. Case 2 (paper setting, its default
    # window): the 2 pi region 113.7-180.4 rad/s takes its order from the 2 pi critical speed
    # nearest its peak, 139.44 rad/s: order 4, runner-up order 2. Independent check of the energy
    # ratio: the 2 pi-periodic solution at that critical speed, integrated by scipy's DOP853 from
    # the monodromy's eigenvector at +1 and split into harmonics by an FFT, against harmonic
    # balance's eigenvector. Measured 7.7e-12 relative; tolerance 1e-6 (at a critical speed the
    # multipliers are a near-double pair at +1, 1 +- 2.8e-6 i here, whose eigenvector another
    # machine's round-off can move by about the square root of its error, ~1e-8).
    from closed_forms import modal_equations
    from scipy.integrate import solve_ivp

    from fem_core.assembly import ReducedSystem
    from fem_core.mechanism import load_mechanism
    from fem_core.modal import modal_model
    from fem_core.stability import PeriodicSystem

    argv = ["critical-speeds", "case2", "--paper", "--check-modes", "0"]
    rc, out, _ = run([*argv, "--json"], capsys)
    (region,) = [r for r in json.loads(out)["unstable_regions"] if r["order_ambiguous"]]
    assert rc == 0 and region["type"] == "2pi" and (region["order"], region["order_runner_up"]) == (4, 2)
    assert region["order_from_rad_s"] == pytest.approx(139.443, abs=1e-3)
    speed = region["order_from_rad_s"]
    system = PeriodicSystem.from_modal(modal_model(ReducedSystem(load_mechanism("case2")), 2, 1024), 16)
    rhs, n = modal_equations(system, speed), system.n
    tight = {"method": "DOP853", "rtol": 1e-11, "atol": 1e-13}
    sol = solve_ivp(rhs, (0.0, 2 * np.pi), np.eye(2 * n).ravel(), **tight)
    values, vectors = np.linalg.eig(sol.y[:, -1].reshape(2 * n, 2 * n))
    start = np.real(vectors[:, np.argmin(np.abs(values - 1.0))])
    phi = np.linspace(0.0, 2 * np.pi, 256, endpoint=False)
    f = solve_ivp(rhs, (0.0, 2 * np.pi), start, t_eval=phi, **tight).y[:n]
    energy = np.sum(np.abs(np.fft.rfft(f, axis=1)) ** 2, axis=0)[1:40]  # harmonics 1, 2, ...
    first, second = np.argsort(-energy)[:2]
    assert (2 * (first + 1), 2 * (second + 1)) == (4, 2)
    assert energy[second] / energy[first] == pytest.approx(region["order_energy_ratio"], rel=1e-6)
    rc, text, _ = run(argv, capsys)
    assert f"'?': the next harmonic has at least half as much, so either order fits: {speed:.2f} rad/s: 4 or 2" in text
    assert any(line.split()[:1] == ["4?"] for line in text.splitlines())
