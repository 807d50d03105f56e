"""Mechanism files: the built-in cases, and one clear error per bad input (CLI exit status 2)."""

import dataclasses
from pathlib import Path

import pytest

from compare.cli import main
from fem_core.mechanism import BUILTIN_CASES, Link, Mechanism, MechanismError, load_mechanism


def test_builtin_cases_match_table2():
    c = {name: load_mechanism(name) for name in BUILTIN_CASES}
    assert c["case1"].crank.youngs_modulus == 200e9 and c["case1"].coupler.length == 0.2794
    assert c["case2"].crank.youngs_modulus == 68900e9 and c["case2"].crank.thickness == 4.24e-3
    assert c["case3"].pin_masses.crank_coupler == 0.0271 == c["case3"].pin_masses.coupler_rocker
    assert c["case4"].ground_length == 0.5 and c["case4"].coupler.length == 0.5
    assert all(m.mesh == (2, 4, 4) for m in c.values())  # the paper's mesh 2
    # A = b h, I = b h^3 / 12 (h in-plane)
    link = c["case1"].crank
    assert link.area == pytest.approx(25.4e-3 * 1.6e-3, rel=1e-15)
    assert link.second_moment == pytest.approx(25.4e-3 * 1.6e-3**3 / 12, rel=1e-15)


def test_round_trip_through_toml(tmp_path):
    mech = load_mechanism("case3").replace_link("rocker", rigid=True)
    path = tmp_path / "m.toml"
    path.write_text(mech.to_toml())
    assert load_mechanism(path) == mech
    with_yield = mech.replace_link("coupler", yield_strength=2.5e8)
    path.write_text(with_yield.to_toml())
    assert load_mechanism(path) == with_yield and load_mechanism(path).coupler.yield_strength == 2.5e8


def test_the_shipped_steel_crank_rocker_is_the_test_linkage_with_a_yield_strength():
    # the shipped case (loaded by name) and tests/data/steel.toml (the README's quick start, the
    # trust tests) describe one linkage: every field equal but the name, the description and the
    # shipped case's assumed yield strength (250 MPa, A36 steel)
    shipped = load_mechanism("steel-crank-rocker")
    test_copy = load_mechanism(Path(__file__).parent / "data" / "steel.toml")
    assert shipped.name == "steel-crank-rocker" and test_copy.name == "my-steel"
    assert all(link.yield_strength == 250e6 for link in shipped.links)
    assert all(link.yield_strength is None for link in test_copy.links)
    same = dataclasses.replace(shipped, name=test_copy.name, description=test_copy.description)
    for name in ("crank", "coupler", "rocker"):
        same = same.replace_link(name, yield_strength=None)
    assert same == test_copy


def test_an_absent_yield_strength_keeps_the_fingerprint_and_a_given_one_changes_it():
    # results cached under a mechanism's fingerprint stay valid for files without the new field;
    # the sha-256 of case 1's description is that of the release before the field existed
    case1 = load_mechanism("case1")
    assert case1.fingerprint().startswith("0fcb82940244")
    assert case1.replace_link("crank", yield_strength=3e8).fingerprint() != case1.fingerprint()


BASE = load_mechanism("case1").to_toml()


def _edit(text, old, new):
    assert old in text
    return text.replace(old, new, 1)


BAD_FILES = {
    "negative length": (_edit(BASE, "length = 0.1\n", "length = -0.1\n"), "crank.length = -0.1"),
    "zero thickness": (_edit(BASE, "thickness = 0.0016\n", "thickness = 0.0\n"), "crank.thickness = 0.0"),
    "zero elements": (_edit(BASE, "elements = 4", "elements = 0"), "coupler.elements = 0"),
    "unknown key": (BASE + "colour = 'red'\n", "pin_masses.colour"),
    "missing key": (_edit(BASE, "density = 7800.0\n", ""), "crank.density: missing"),
    "unknown branch": (_edit(BASE, 'branch = "open"', 'branch = "sideways"'), "branch = 'sideways'"),
    "no full turn": (_edit(BASE, "length = 0.1\n", "length = 0.3\n"), "cannot make a full turn"),
    "malformed": ("name = 'x\n", "malformed TOML"),
    "string modulus": (
        _edit(BASE, "youngs_modulus = 200000000000.0", "youngs_modulus = 'steel'"),
        "crank.youngs_modulus = 'steel': must be a number",
    ),
    "negative pin mass": (
        _edit(BASE, "crank_coupler = 0.0", "crank_coupler = -1.0"),
        "pin_masses.crank_coupler = -1.0",
    ),
    "zero yield strength": (
        _edit(BASE, "rigid = false\n", "rigid = false\nyield_strength = 0.0\n"),
        "crank.yield_strength = 0.0: must be positive",
    ),
    "infinite yield strength": (
        _edit(BASE, "rigid = false\n", "rigid = false\nyield_strength = inf\n"),
        "crank.yield_strength = inf: must be finite",
    ),
    "string yield strength": (
        _edit(BASE, "rigid = false\n", "rigid = false\nyield_strength = '250 MPa'\n"),
        "crank.yield_strength = '250 MPa': must be a number",
    ),
}


@pytest.mark.parametrize("label", sorted(BAD_FILES))
def test_bad_file_gives_one_clear_error(label, tmp_path, capsys):
    text, expected = BAD_FILES[label]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(MechanismError, match=None) as info:
        load_mechanism(path)
    assert expected in str(info.value)
    assert main(["frequencies", str(path)]) == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err and err.count("\n") == 1


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["frequencies", "case7"], "case = 'case7': unknown case name"),
        (["frequencies", "case1", "--mesh", "2,0,4"], "coupler.elements = 0"),
        (["frequencies", "case1", "--mesh", "2,4"], "mesh = '2,4'"),
        (["frequencies", "case1", "--element", "nope"], "element = 'nope': unknown element (registered: hermite-2node"),
        (["frequencies", "case1", "--modes", "0"], "modes = 0"),
        (["sweep", "case1", "--nfft", "x"], "nfft = 'x'"),
    ],
)
def test_bad_cli_input_exit_status_2(argv, expected, capsys):
    assert run_cli(argv) == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err and err.count("\n") == 1


def run_cli(argv) -> int:
    """Exit status of ``fourbar argv`` (argparse errors raise SystemExit)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def test_dataclass_validation_names_the_field():
    good = load_mechanism("case1")
    with pytest.raises(MechanismError, match="coupler.width = -1"):
        dataclasses.replace(good, coupler=dataclasses.replace(good.coupler, width=-1.0))
    with pytest.raises(MechanismError, match="all true"):
        Mechanism(
            name="x",
            ground_length=0.254,
            crank=Link(0.1, 1e9, 1e3, 1e-3, 1e-2, rigid=True),
            coupler=Link(0.2794, 1e9, 1e3, 1e-3, 1e-2, rigid=True),
            rocker=Link(0.2667, 1e9, 1e3, 1e-3, 1e-2, rigid=True),
        )
