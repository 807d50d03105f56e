"""Mechanism files: the built-in cases, and one clear error per bad input (CLI exit status 2)."""

import dataclasses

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
        (["frequencies", "case1", "--element", "nope"], "invalid choice: 'nope' (choose from 'hermite-2node'"),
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
