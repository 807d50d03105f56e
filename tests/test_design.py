"""Design maps, critical-speed sensitivities and the coefficient-resolution check
(docs/formulation.md sections 7.1 and 21)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from compare.cli import main
from compare.design_map import design_maps
from fem_core import fourier
from fem_core.assembly import ReducedSystem
from fem_core.design import DesignParameter, MapSettings, map_column, resolved_modal_model
from fem_core.errors import FourbarInputError, MechanismError
from fem_core.mechanism import load_mechanism
from fem_core.modal import modal_model
from fem_core.sensitivity import critical_speed_sensitivities
from fem_core.stability import Floquet, PeriodicSystem
from fem_core.stability.resolution import series_resolution

STEEL = "tests/data/steel.toml"


@pytest.fixture(scope="module")
def steel():
    return load_mechanism(STEEL)


def run(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def test_parameter_names_follow_the_toml(steel):
    p = DesignParameter.parse("coupler.thickness")
    assert p.value(steel) == 4e-3 and p.apply(steel, 5e-3).coupler.thickness == 5e-3
    assert DesignParameter.parse("pin_masses.crank_coupler").apply(steel, 0.1).pin_masses.crank_coupler == 0.1
    assert DesignParameter.parse("ground_length").apply(steel, 0.36).ground_length == 0.36
    for bad in ("coupler.colour", "coupler.elements", "wheel.length", "thickness"):
        with pytest.raises(FourbarInputError, match="parameter"):
            DesignParameter.parse(bad)
    with pytest.raises(MechanismError, match="full turn"):
        DesignParameter.parse("ground_length").apply(steel, 0.9)


def test_tail_fraction_is_parseval():
    # a cos 3 phi + b cos 20 phi: the share above harmonic 16 is |b| / sqrt(a^2 + b^2) exactly
    phi = fourier.sample_angles(256)
    x = 3.0 * np.cos(3 * phi) + 4.0 * np.cos(20 * phi)
    assert fourier.tail_fraction(x, 16) == pytest.approx(0.8, rel=1e-12)
    assert fourier.tail_fraction(x, 20) == pytest.approx(0.0, abs=1e-12)


def test_map_column_matches_adaptive_floquet(steel):
    # The map integrates each speed with a fixed step count (symplectic, O(h^6)); the adaptive
    # Floquet of `fourbar growth` converges its steps to 1e-8: the growth agrees to 1e-6.
    speeds = np.array([150.0, 250.0, 333.5])
    column = map_column(steel, speeds)
    modal = modal_model(ReducedSystem(steel), 2, 1024)
    direct = Floquet().stability(PeriodicSystem.from_modal(modal, 16), speeds)
    assert column.n_fft == 1024 and column.n_coef_harmonics == 16
    assert np.allclose(column.growth_per_revolution, np.log(direct.max_multiplier), atol=1e-6)
    assert column.growth_per_revolution[2] == pytest.approx(0.0505, abs=5e-4)  # the trust issue's band


def test_a_map_column_uses_the_element_of_its_settings(steel):
    # The element reaches every design: the two-node Hermite element's column equals the
    # adaptive Floquet of a modal model built on that element (1e-6, as above), and differs from
    # the paper element's by the discretisation difference, not by nothing.
    speeds = np.array([150.0, 333.5])
    hermite = map_column(steel, speeds, MapSettings(element="hermite-2node"))
    modal = modal_model(ReducedSystem(steel, "hermite-2node"), 2, 1024)
    direct = Floquet().stability(PeriodicSystem.from_modal(modal, 16), speeds)
    assert np.allclose(hermite.growth_per_revolution, np.log(direct.max_multiplier), atol=1e-6)
    paper_element = map_column(steel, speeds, MapSettings())
    assert not np.array_equal(hermite.critical_2pi, paper_element.critical_2pi)
    assert np.allclose(hermite.critical_2pi[:4], paper_element.critical_2pi[:4], rtol=1e-3)
    with pytest.raises(FourbarInputError, match="no-such-element"):
        MapSettings(element="no-such-element")


def test_a_sharp_veering_is_refined_not_misjudged(steel):
    # Coupler 5.6 mm: modes 1 and 2 nearly cross. At N_FFT 1024 and N1 16, Floquet said
    # max|mu| = 11.8 at 100 rad/s, a silent wrong answer: 13 % of the coefficients' content
    # lies above harmonic 256. Refined until resolved (N_FFT 4096, N1 1024) it is stable.
    mech = DesignParameter.parse("coupler.thickness").apply(steel, 5.6e-3)
    system = ReducedSystem(mech)
    coarse = modal_model(system, 2, 1024)
    assert not series_resolution(coarse, 16).sampled
    assert Floquet().stability(PeriodicSystem.from_modal(coarse, 16), [100.0]).max_multiplier[0] > 10.0
    modal, n1 = resolved_modal_model(system, MapSettings())
    assert modal.phi2.size == 4096 and n1 == 1024
    assert series_resolution(modal, n1).truncation_ok
    assert Floquet().stability(PeriodicSystem.from_modal(modal, n1), [100.0]).max_multiplier[0] < 1.0 + 1e-6


def test_maps_go_on_past_a_failed_design_and_resume(steel, tmp_path):
    speeds = np.linspace(100.0, 300.0, 9)
    vary = [("ground_length", np.array([0.35, 0.9])), ("coupler.thickness", np.array([4e-3, 5e-3]))]
    results = tmp_path / "map.jsonl"
    maps, records = design_maps(steel, vary, speeds, results=results)
    assert len(maps) == 2 and maps[0].growth.shape == (2, 9)
    assert [m.fixed for m in maps] == [("coupler.thickness", 4e-3), ("coupler.thickness", 5e-3)]
    for m in maps:
        ((value, reason),) = m.failures  # the 0.9 m ground cannot turn: no verdict, a reason
        assert value == 0.9 and "full turn" in reason
        assert np.all(np.isnan(m.growth[1])) and np.all(np.isfinite(m.growth[0]))
    again, records2 = design_maps(steel, vary, speeds, results=results)
    assert records2.reused == 4
    assert np.array_equal(again[1].growth[0], maps[1].growth[0])
    # a changed design under the same name is recomputed, never reused
    changed = dataclasses.replace(steel, coupler=dataclasses.replace(steel.coupler, width=21e-3))
    _, records3 = design_maps(changed, vary, speeds, results=results)
    assert records3.reused == 0


def test_design_map_command(tmp_path, capsys):
    rc, out, err = run(
        [
            "design-map",
            STEEL,
            "--vary",
            "coupler.thickness=3e-3:5e-3:3",
            "--speed-range",
            "100:400:12",
            "--out",
            str(tmp_path),
            "--workers",
            "1",
            "--modes",
            "2",
            "--check-modes",
            "0",
            "--json",
        ],
        capsys,
    )
    assert rc == 0, err
    summary = json.loads(out)
    assert summary["model"] == {"modes": 2, "coef_harmonics": 64, "chosen": "given"}
    (m,) = summary["maps"]
    assert m["values"] == pytest.approx([3e-3, 4e-3, 5e-3]) and len(m["growth_per_revolution"][0]) == 12
    assert (tmp_path / "design_map.png").stat().st_size > 10_000
    assert (tmp_path / "design_map.csv").read_text().startswith("coupler.thickness_m,speed_rad_s")
    # issue 20, item 4: the safe limit per design, from the safe cells (the first unsafe speed's
    # predecessor), in the JSON and in the text a designer reads
    speeds = np.linspace(100.0, 400.0, 12)
    expected = []
    for row in m["safe"]:
        bad = [k for k, ok in enumerate(row) if not ok]
        expected.append(None if row[0] is False else (speeds[-1] if not bad else speeds[bad[0] - 1]))
    assert m["safe_up_to_rad_s"] == pytest.approx(expected)
    argv = ["design-map", STEEL, "--vary", "coupler.thickness=3e-3:5e-3:3", "--speed-range", "100:400:12"]
    rc, out, err = run(argv + ["--out", str(tmp_path), "--workers", "1", "--modes", "2", "--check-modes", "0"], capsys)
    assert rc == 0, err
    line = next(x for x in out.splitlines() if "safe from the lowest speed, 100 rad/s" in x)
    for value, limit in zip(m["values"], expected, strict=True):
        said = "not safe at the lowest speed" if limit is None else f"up to {limit:.4g}"
        assert f"{value:.6g} m: {said}" in line
    # why a design is not safe, counted at the lowest speed from the JSON's own cells, and the
    # rule in words; --deflection-limit moves the safe cells by the deflection ratios alone
    ratios = np.array(m["deflection_ratio"], dtype=float)
    lowest = ratios[:, 0]
    said = next(x for x in out.splitlines() if "safe means" in x)
    assert "peak deflection below 1 % of the link's length" in said
    assert f"{int(np.sum(lowest >= 0.01))} deflect too far (up to {100 * lowest.max():.3g} % of length)" in said
    from compare.design_map import STABILITY_TOLERANCE

    mu = np.array(m["max_multiplier"], dtype=float)
    stable = np.isfinite(mu) & (mu <= 1.0 + STABILITY_TOLERANCE)
    limit = float(np.median(ratios[stable]))  # half the stable cells then fail the deflection
    more = ["--out", str(tmp_path), "--workers", "1", "--modes", "2", "--check-modes", "0"]
    rc, out, err = run([*argv, *more, "--deflection-limit", repr(limit), "--json"], capsys)
    (looser,) = json.loads(out)["maps"]
    assert rc == 0 and looser["deflection_limit"] == limit
    assert np.array_equal(np.array(looser["safe"]), stable & (ratios < limit))
    assert 0 < np.sum(looser["safe"]) < np.sum(stable)


def test_design_map_converges_where_the_papers_two_modes_miss_a_band(tmp_path, capsys):
    # Case 1 at 114.7 and 195.7 rad/s: stable with the paper's 2 modes, growing with more
    # (Exudyn's ANCF model: 0.8545 and 2.798 per revolution, README). The default map chooses its
    # modes by convergence and lands within 2 % of Exudyn (measured 0.2 % and 0.9 %: the two
    # models' element and mesh differ, and the sequence's own tolerance is 5 %); --paper is
    # stable at both speeds and warns that the map needs more modes.
    argv = ["design-map", "case1", "--vary", "coupler.thickness=1.6e-3:1.61e-3:2", "--speed-range"]
    argv += ["114.7:195.7:2", "--out", str(tmp_path), "--workers", "1", "--json"]
    rc, out, err = run(argv, capsys)
    assert rc == 0, err
    summary = json.loads(out)
    assert summary["model"]["chosen"] == "converged" and summary["modal_convergence"]["converged"]
    assert summary["model"]["modes"] >= 4
    growth = summary["maps"][0]["growth_per_revolution"][0]  # the design of case 1 itself
    assert growth == pytest.approx([0.8545, 2.798], rel=0.02)
    rc, out, err = run(argv + ["--paper"], capsys)
    assert rc == 0, err
    assert max(json.loads(out)["maps"][0]["max_multiplier"][0]) < 1.0 + 1e-9
    assert "2 modes are not enough for this map" in err


def test_a_failed_design_is_said_to_have_failed_in_the_safe_line(tmp_path, capsys):
    # a negative coupler thickness cannot be analysed: its column fails with the reason, and the
    # safe line says "failed", not "not safe" (no verdict is not an unsafe verdict)
    argv = ["design-map", STEEL, "--vary", "coupler.thickness=-3e-3:5e-3:2", "--speed-range", "100:200:5"]
    rc, out, err = run(argv + ["--out", str(tmp_path), "--workers", "1", "--modes", "2", "--check-modes", "0"], capsys)
    assert rc == 0, err
    line = next(x for x in out.splitlines() if "safe from the lowest speed" in x)
    assert "-0.003 m: failed (no verdict, see below)" in line and "0.005 m: " in line
    assert "coupler.thickness = -0.003: failed:" in out
    # said before any computation, and the failed design counts only as without a verdict, not
    # as deflecting too far or above yield (it has no deflection)
    assert "note: 1 of 2 designs cannot be built, listed as failed (first: coupler.thickness = -0.003" in err
    said = next(x for x in out.splitlines() if "safe means" in x)
    assert "of 2 designs" in said and "1 without a verdict" in said
    assert "2 deflect too far" not in said and "2 above yield" not in said


def test_design_map_refuses_a_range_of_designs_none_of_which_can_be_built(tmp_path, capsys):
    argv = ["design-map", STEEL, "--vary", "coupler.thickness=-3e-3:-1e-3:3", "--speed-range", "100:200:5"]
    rc, _, err = run(argv + ["--out", str(tmp_path)], capsys)
    assert rc == 2 and "vary: none of the 3 designs can be built (first: coupler.thickness = -0.003" in err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    "extra, field",
    [
        (["--vary", "coupler.colour=1:2:3"], "colour"),
        (["--vary", "coupler.thickness=5e-3:3e-3:4"], "LO < HI"),
        (["--vary", "coupler.thickness=3e-3:5e-3"], "LINK.FIELD=LO:HI:N"),
        (["--vary", "coupler.thickness=3e-3:5e-3:3", "--speed-range", "0:10:5"], "speed-range"),
    ],
)
def test_design_map_refuses_bad_input(extra, field, tmp_path, capsys):
    argv = ["design-map", STEEL, "--out", str(tmp_path)] + extra
    if "--speed-range" not in extra:
        argv += ["--speed-range", "10:100:5"]
    rc, _, err = run(argv, capsys)
    assert rc == 2 and field in err and "Traceback" not in err


def test_sensitivity_closed_form_and_two_methods(steel):
    # With crank and rocker rigid, every term of eq. (32) but Lambda is independent of the
    # coupler's E and Lambda is proportional to it: w_c grows as sqrt(E), elasticity 1/2 exactly.
    case4 = load_mechanism("case4").replace_link("crank", rigid=True).replace_link("rocker", rigid=True)
    rows = critical_speed_sensitivities(case4, DesignParameter.parse("coupler.youngs_modulus"), window=(30.0, 500.0))
    assert len(rows) > 40
    assert np.allclose([r.elasticity for r in rows], 0.5, atol=1e-5)
    # the eigenvalue derivative against central differences of the whole pipeline (measured 1.4e-6)
    p = DesignParameter.parse("coupler.thickness")
    eig = critical_speed_sensitivities(steel, p, window=(100.0, 200.0))
    fd = critical_speed_sensitivities(steel, p, window=(100.0, 200.0), method="pipeline")
    d, e = np.array([r.derivative for r in eig]), np.array([r.derivative for r in fd])
    assert len(d) > 20 and np.max(np.abs(d - e) / np.abs(e)) < 1e-4


def test_cli_warns_where_coefficients_are_not_resolved(steel, tmp_path, capsys):
    mech = dataclasses.replace(DesignParameter.parse("coupler.thickness").apply(steel, 5.6e-3), name="veering")
    path = tmp_path / "veering.toml"
    path.write_text(mech.to_toml())
    paper = ["--paper", "--check-modes", "0"]
    rc, _, err = run(["growth", str(path), "--speeds", "100", *paper], capsys)
    assert rc == 0 and "does not resolve them" in err
    rc, _, err = run(["growth", STEEL, "--speeds", "100", *paper], capsys)
    assert rc == 0 and "resolve" not in err


def test_damping_only_lowers_the_map(steel):
    # A modal damping ratio adds dissipation: no cell grows faster, and the narrow tongues at
    # low speed (growth ~1e-4 per revolution undamped) are suppressed by 1 %.
    speeds = np.linspace(100.0, 340.0, 25)
    bare = map_column(steel, speeds)
    damped = map_column(steel, speeds, MapSettings(damping_ratio=0.01))
    assert np.all(damped.growth_per_revolution <= bare.growth_per_revolution + 1e-9)
    assert np.sum(damped.max_multiplier > 1 + 1e-6) < np.sum(bare.max_multiplier > 1 + 1e-6)
    with pytest.raises(FourbarInputError, match="damping_ratio"):
        MapSettings(damping_ratio=1.5)


def test_map_carries_the_forced_response_limits():
    # The shipped steel case has a yield strength (250 MPa): the map's stress and deflection ratios are
    # the forced response's (section 23), and at 5 rad/s the linkage is far inside both limits.
    mech = load_mechanism("steel-crank-rocker")
    column = map_column(mech, np.array([5.0, 40.0]))
    from fem_core.response import forced_response, response_model

    resp = forced_response(response_model(ReducedSystem(mech)), np.array([5.0, 40.0]))
    expected = np.max([pk.deflection_ratio for pk in resp.links.values()], axis=0)
    assert np.allclose(column.deflection_ratio, expected, rtol=1e-9)
    assert column.stress_ratio is not None and column.stress_ratio[0] < 0.01 and column.deflection_ratio[0] < 1e-3
