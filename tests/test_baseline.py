"""The regression harness: the committed baseline reproduces, each shipped element formulation
is within its documented tolerance of it, and a 0.1 % change to an element matrix is caught,
both in place (the baseline's own element) and as a newly registered element."""

import dataclasses
from pathlib import Path

from compare.baseline import TOLERANCES, regress
from compare.cli import main
from fem_core.elements import NodalPolynomialElement, get_element, register_element, unregister_element

BASELINE = Path(__file__).resolve().parents[1] / "compare" / "data" / "baseline"


class StiffenedElement(NodalPolynomialElement):
    """The paper's element with its stiffness matrix 0.1 % too large."""

    def matrices(self, length, section, x_offset=0.0):
        m = super().matrices(length, section, x_offset)
        return dataclasses.replace(m, stiffness=1.001 * m.stiffness)


def test_the_unchanged_tree_reproduces_the_committed_baseline():
    result = regress("yu-cleghorn-3node", BASELINE)
    assert result["tolerance_set"] == "same" and result["regressions"] == 0
    assert len(result["differences"]) > 100


def test_the_hermite_element_is_within_its_documented_tolerance_of_the_reference():
    result = regress("hermite-2node", BASELINE)
    assert result["tolerance_set"] == "other" and result["regressions"] == 0
    # ...and it is a different discretisation, not the same numbers
    assert max(d.difference for d in result["differences"] if d.quantity == "frequencies") > 1e-4


def test_a_new_element_with_a_stiffness_off_by_0_1_percent_is_caught(capsys):
    register_element(StiffenedElement("stiffened-test", (0.0, 0.5, 1.0), "0.1 % stiffer"))
    try:
        rc = main(["regress", "--element", "stiffened-test", "--baseline", str(BASELINE)])
        out = capsys.readouterr().out
    finally:
        unregister_element("stiffened-test")
    assert rc == 1 and "MOVED frequencies" in out and "tolerances 'other'" in out


def test_the_paper_element_changed_in_place_is_caught(monkeypatch):
    element = get_element("yu-cleghorn-3node")
    original = type(element).matrices

    def perturbed(self, length, section, x_offset=0.0):
        m = original(self, length, section, x_offset)
        return dataclasses.replace(m, geometric_force=1.001 * m.geometric_force)  # only the axial-force term

    monkeypatch.setattr(type(element), "matrices", perturbed)
    result = regress("yu-cleghorn-3node", BASELINE)
    moved = {d.quantity for d in result["differences"] if not d.passed}
    assert result["regressions"] > 0 and "critical_speeds" in moved
    assert "frequencies" not in moved  # frozen-configuration frequencies do not see K_d0


def test_tolerance_sets_cover_every_quantity():
    assert (
        set(TOLERANCES["same"])
        == set(TOLERANCES["other"])
        == {"frequencies", "harmonics", "critical_speeds", "growth_rates"}
    )


def test_regress_without_a_baseline_exits_2(tmp_path, capsys):
    rc = main(["regress", "--baseline", str(tmp_path)])
    assert rc == 2 and "fourbar baseline save" in capsys.readouterr().err
