"""The regression harness: the committed baseline reproduces, each shipped element formulation
is within its documented tolerance of it, and a 0.1 % change to an element matrix is caught,
both in place (the baseline's own element) and as a newly registered element. Each value's
round-off is measured when the baseline is saved, and regress allows 10 times it."""

import dataclasses
import json
from pathlib import Path

import pytest

from compare import baseline
from compare.baseline import SPREAD_FACTOR, TOLERANCES, regress, save_baseline
from compare.cli import main
from fem_core.elements import NodalPolynomialElement, get_element, register_element, unregister_element
from fem_core.mechanism import BUILTIN_CASES

BASELINE = Path(__file__).resolve().parents[1] / "compare" / "data" / "baseline"


class StiffenedElement(NodalPolynomialElement):
    """The paper's element with its stiffness matrix 0.1 % too large."""

    def matrices(self, length, section, x_offset=0.0):
        m = super().matrices(length, section, x_offset)
        return dataclasses.replace(m, stiffness=1.001 * m.stiffness)


@pytest.fixture(scope="module")
def paper_quantities():
    """The baseline's quantities recomputed on this tree with the paper's element, once."""
    return baseline.compute_quantities("yu-cleghorn-3node")


@pytest.fixture
def computed_once(monkeypatch, paper_quantities):
    """regress() on this tree with the paper's element reuses the module's one computation of
    its quantities: the tests that use this fixture check how regress compares and reports (a
    doctored baseline, another machine), not the computation, which the first test checks."""
    real = baseline.compute_quantities

    def cached(element, perturbation=baseline.NOMINAL, cases=BUILTIN_CASES):
        same = element == "yu-cleghorn-3node" and perturbation == baseline.NOMINAL and tuple(cases) == BUILTIN_CASES
        return paper_quantities if same else real(element, perturbation, cases)

    monkeypatch.setattr(baseline, "compute_quantities", cached)


def test_the_unchanged_tree_reproduces_the_committed_baseline(computed_once):
    result = regress("yu-cleghorn-3node", BASELINE)
    assert result.tolerance_set == "same" and result.regressions == 0
    assert len(result.differences) > 100
    # every value compared with its measured round-off at hand
    assert all(d.spread is not None for d in result.differences)


def test_the_hermite_element_is_within_its_documented_tolerance_of_the_reference():
    result = regress("hermite-2node", BASELINE)
    assert result.tolerance_set == "other" and result.regressions == 0
    # ...and it is a different discretisation, not the same numbers
    assert max(d.difference for d in result.differences if d.quantity == "frequencies") > 1e-4
    # another formulation's difference is not round-off: no spread allowance
    assert all(d.spread is None for d in result.differences)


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
    moved = {d.quantity for d in result.differences if not d.passed}
    assert result.regressions > 0 and "critical_speeds" in moved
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


def _doctored_baseline(tmp_path, shift, spread):
    """The committed baseline with case 4's first frequency at phi2 = 0 moved by ``shift`` Hz
    and its stored spread set to ``spread``."""
    data = json.loads((BASELINE / "yu-cleghorn-3node.json").read_text())
    label = "case4 phi2 = 0 deg"
    data["quantities"]["frequencies"][label][0] += shift
    data["spread"]["frequencies"][label][0] = spread
    (tmp_path / "yu-cleghorn-3node.json").write_text(json.dumps(data))
    return tmp_path


@pytest.mark.parametrize("spread, regressions", [(0.0, 1), (2e-8, 0)])
def test_a_value_may_move_by_ten_times_its_stored_spread_and_no_more(tmp_path, spread, regressions, computed_once):
    # 1e-7 Hz is 6.8e-9 relative: above the declared 1e-9 (1.5e-8 Hz), below 10 x 2e-8 Hz.
    result = regress("yu-cleghorn-3node", _doctored_baseline(tmp_path, 1e-7, spread))
    assert result.regressions == regressions
    worst = max(result.differences, key=lambda d: d.difference)
    assert worst.label == "case4 phi2 = 0 deg" and worst.allowed == pytest.approx(
        max(1e-9 * worst.baseline, SPREAD_FACTOR * spread)
    )


def test_baseline_save_measures_each_values_round_off_and_the_machine(tmp_path):
    # Case 4, the paper's 68900 GPa crank and rocker: the dense solver on (K_r, M_r) and Newton
    # on det D once differed by 7e-8 relative in its first frequency. Now the two solvers and two
    # BLAS threads agree to 5e-15 (measured); 1e-11 is the bound, 2000 times that.
    data = json.loads(save_baseline(out=tmp_path, cases=("case4",)).read_text())
    assert set(data["provenance"]) == {"numpy", "scipy", "blas", "floquet_kernel", "numba", "cpu", "python"}
    assert len(data["perturbations"]) == 3
    for label, values in data["quantities"]["frequencies"].items():
        spread = data["spread"]["frequencies"][label]
        assert all(s <= 1e-11 * v for s, v in zip(spread, values, strict=True)), (label, spread)
    growth = data["spread"]["growth_rates"]
    assert set(growth) == {"case4 at 110 rad/s", "case4 at 120 rad/s", "case4 at 132.4 rad/s"}
    assert all(0.0 <= s[0] < 1e-7 for s in growth.values())


def test_regress_says_how_this_machine_differs_from_the_baseline(tmp_path, capsys, computed_once):
    data = json.loads((BASELINE / "yu-cleghorn-3node.json").read_text())
    data["provenance"]["cpu"] = "a CPU nobody has"
    (tmp_path / "yu-cleghorn-3node.json").write_text(json.dumps(data))
    assert main(["regress", "--baseline", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("this machine differs from the baseline's: "))
    assert "cpu: " in line and "(baseline: a CPU nobody has)" in line
    assert "declared" in out and "spread" in out and "no regressions" in out
