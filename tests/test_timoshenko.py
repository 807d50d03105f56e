"""The shear-deformable elements (docs/formulation.md 3.1) against the exact Timoshenko beam, and
elements from outside the package (issue 21).

References: the Timoshenko pinned-pinned frequency equation (a quadratic in w^2 per mode), and
the exact solution of the beam's four first-order equations by the transfer matrix exp(A L)
(beam.timoshenko_frequencies), which no discretisation enters."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fem_core import elements, timoshenko
from fem_core.assembly import ReducedSystem
from fem_core.beam import (
    SingleBeam,
    pinned_pinned_frequencies,
    timoshenko_frequencies,
    timoshenko_pinned_pinned_frequencies,
)
from fem_core.dense import dense_solve
from fem_core.eigen import natural_frequencies
from fem_core.elements import Section, element_fingerprint, get_element
from fem_core.errors import FourbarInputError
from fem_core.mechanism import Link, load_mechanism
from fem_core.substructure import SPREAD_LIMIT, SubstructureSolver

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = "examples/hermite_element.py:HermiteElement"


@pytest.fixture(autouse=True)
def registry_as_it_was():
    """Plug-ins a test loads are registered under their spec: take them out again, so that other
    tests see the shipped registry (its list is in error messages)."""
    elements.element_names()  # the shipped plug-in modules, loaded once
    before = set(elements._REGISTRY)
    yield
    for name in set(elements._REGISTRY) - before:
        elements.unregister_element(name)


def steel(length=0.2, slenderness=1 / 8):
    return Link(length=length, youngs_modulus=200e9, density=7800.0, thickness=length * slenderness, width=0.01)


def test_the_transfer_matrix_solution_reproduces_the_pinned_pinned_frequency_equation():
    # two independent routes to the exact frequencies; 1e-11 is 100 x the 2.5e-13 measured
    for slenderness in (1 / 8, 1 / 12):
        link = steel(slenderness=slenderness)
        exact = timoshenko_pinned_pinned_frequencies(link, 5)
        assert timoshenko_frequencies(link, "pinned-pinned", 5) == pytest.approx(exact, rel=1e-11)
        # and below Euler-Bernoulli, by the shear and rotary effect
        assert np.all(exact < pinned_pinned_frequencies(link, 5))


@pytest.mark.parametrize("supports", ["pinned-pinned", "clamped-free"])
def test_the_timoshenko_element_converges_to_the_exact_frequencies_at_fourth_order(supports):
    link = steel()  # h / L = 1/8: shear lowers the first frequency by 2.5 %, the fourth by 24 %
    exact = timoshenko_frequencies(link, supports, 4)
    err = [SingleBeam(link, "timoshenko", n, supports, bending_only=True).frequencies(4) / exact - 1 for n in (8, 16)]
    # measured at 16 elements: 1e-6 (mode 1) to 1.7e-4 (mode 4); orders 3.9-4.0
    assert np.all(err[1] > 0.0)  # a consistent-mass Ritz model bounds from above
    assert np.max(err[1]) < 2.5e-4
    assert np.all(np.log2(err[0] / err[1]) > 3.7)


def test_the_interdependent_element_converges_at_second_order_only():
    # its constant shear strain per element (docstring): documented, and measured here
    link = steel()
    exact = timoshenko_frequencies(link, "pinned-pinned", 3)
    err = [
        SingleBeam(link, "timoshenko-iie", n, "pinned-pinned", bending_only=True).frequencies(3) / exact - 1
        for n in (8, 16)
    ]
    assert np.log2(err[0] / err[1]) == pytest.approx([2.0, 2.0, 2.0], abs=0.1)


def test_the_shear_effect_vanishes_as_the_square_of_the_slenderness():
    # (w_EB - w_T) / w_EB ~ (h / L)^2: halving h divides it by 4 (measured 3.91-3.98 for modes
    # 1-3; the rest is the next order); the elements' own errors at 16 elements are below 1e-6
    effect = []
    for slenderness in (1 / 40, 1 / 80):
        link = steel(slenderness=slenderness)
        w_t = SingleBeam(link, "timoshenko", 16, "pinned-pinned", bending_only=True).frequencies(3)
        w_eb = SingleBeam(link, "hermite-2node", 16, "pinned-pinned", bending_only=True).frequencies(3)
        effect.append(1.0 - w_t / w_eb)
    assert effect[0] / effect[1] == pytest.approx([4.0, 4.0, 4.0], rel=0.03)


@pytest.mark.parametrize("element", ["timoshenko", "timoshenko-iie"])
def test_no_shear_locking_at_a_slenderness_of_one_in_a_thousand(element):
    # a locking element is stiff by orders of magnitude on a coarse mesh; these match the Hermite
    # element's own discretisation error (against Euler-Bernoulli) to 0.1 % with 4 elements
    thin = Link(length=1.0, youngs_modulus=200e9, density=7800.0, thickness=1e-3, width=0.01)
    beam = SingleBeam(thin, element, 4, "pinned-pinned", bending_only=True)
    err_t = beam.frequencies(3) / timoshenko_pinned_pinned_frequencies(thin, 3) - 1
    hermite = SingleBeam(thin, "hermite-2node", 4, "pinned-pinned", bending_only=True)
    err_h = hermite.frequencies(3) / pinned_pinned_frequencies(thin, 3) - 1
    assert err_t / err_h == pytest.approx([1.0, 1.0, 1.0], rel=1e-3)


def test_the_rotary_inertia_is_kept_apart_from_the_translational_mass():
    # closed forms for one element: a rigid turn psi = 1 has rotary energy rhoI l, a translation
    # u = 1 has rhoA l; the centrifugal softening uses the translational part only
    link = steel()
    section = Section.of(link)
    length = 0.05
    em = get_element("timoshenko").matrices(length, section)
    turn = np.zeros(10)
    turn[[2, 9]] = 1.0  # psi at both ends, no bubble
    shift = np.zeros(10)
    shift[[0, 7]] = 1.0
    assert turn @ em.rotary_mass @ turn == pytest.approx(link.rotary_inertia * length, rel=1e-13)
    assert turn @ em.translational_mass @ turn == pytest.approx(0.0, abs=1e-20)
    assert shift @ em.translational_mass @ shift == pytest.approx(link.mass_per_length * length, rel=1e-13)
    assert turn @ em.stiffness @ turn == pytest.approx(section.shear_stiffness * length, rel=1e-12)  # pure shear


def test_the_substructure_solver_goes_dense_where_the_condensation_loses_digits():
    # a penalty of 1000 on the shear (and 1/1000 on the rotary inertia) spreads the links'
    # fixed-interface eigenvalues over 4.6e14; the condensation was off by 1.5e-3 there
    class Stiff(timoshenko.EulerBernoulliLimit):
        factor = 1e3

    stiff = Stiff(get_element("timoshenko"))
    stiff.name = "timoshenko@test-penalty-1000"
    elements.register_element(stiff, replace=True)
    try:
        system = ReducedSystem(load_mechanism("case1").with_mesh((4, 8, 8)), stiff.name)
        solver = SubstructureSolver(system)
        assert solver.spread > SPREAD_LIMIT
        phi = np.linspace(0.0, 2.0 * np.pi, 80, endpoint=False)
        assert solver.solve(phi, 3)[0] == pytest.approx(dense_solve(system, phi, 3)[0], rel=1e-13)
    finally:
        elements.unregister_element(stiff.name)


def test_an_element_written_outside_the_package_matches_the_registered_one():
    # examples/hermite_element.py builds the Hermite element in closed form; fem_core's is built
    # from the monomials: equal to round-off (measured 2.2e-16)
    mech = load_mechanism("case1")
    mine = natural_frequencies(ReducedSystem(mech, str(ROOT / EXAMPLE)), [0.3, 1.0], 4, method="dense")[0]
    ours = natural_frequencies(ReducedSystem(mech, "hermite-2node"), [0.3, 1.0], 4, method="dense")[0]
    assert mine == pytest.approx(ours, rel=1e-12)


def test_a_plug_in_element_goes_through_regress(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "compare.cli", "regress", "--element", EXAMPLE, "--json"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert (result["element"], result["tolerance_set"], result["regressions"]) == (EXAMPLE, "other", 0)
    assert len(result["differences"]) == 114


def test_a_bad_element_spec_is_refused_with_its_reason():
    out = subprocess.run(
        [sys.executable, "-m", "compare.cli", "regress", "--element", "no_such_module:Thing"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert out.returncode == 2
    assert "element = 'no_such_module:Thing': cannot import" in out.stderr
    assert "Traceback" not in out.stderr
    with pytest.raises(FourbarInputError, match="is not a fem_core.elements.BeamElement"):
        get_element("json:dumps")


def test_a_plug_in_in_a_cache_key_carries_the_hash_of_its_code(tmp_path):
    source = (ROOT / "examples" / "hermite_element.py").read_text()
    first, second = tmp_path / "a.py", tmp_path / "b.py"
    first.write_text(source)
    second.write_text(source + "\n# changed\n")
    fingerprints = [element_fingerprint(f"{path}:HermiteElement") for path in (first, second)]
    assert fingerprints[0] != fingerprints[1]
    assert all("#sha256:" in f for f in fingerprints)
    assert element_fingerprint("timoshenko") == "timoshenko"  # a shipped element: its name


def test_an_installed_entry_point_registers_its_element(monkeypatch):
    # entry points as importlib.metadata gives them: name, value, module and load()
    class Entry:
        name, value, module = "entry-point-hermite", "fem_core.elements:NodalPolynomialElement", "fem_core.elements"

        def load(self):
            return elements.NodalPolynomialElement("ignored", (0.0, 1.0))

    class Broken(Entry):
        name, value, module = "entry-point-broken", "no_such_package:Thing", "no_such_package"

        def load(self):
            raise ModuleNotFoundError("No module named 'no_such_package'")

    monkeypatch.setattr(elements, "_loaded", False)
    monkeypatch.setattr(elements, "_BROKEN", {})
    monkeypatch.setattr(elements.metadata, "entry_points", lambda group: [Entry(), Broken()] if group else [])
    element = get_element("entry-point-hermite")
    assert element.n_dof == 6 and "entry-point-hermite" in elements.element_names()
    # a broken plug-in breaks no other command; asked for, it is refused with its reason
    assert "entry-point-broken" not in elements.element_names()
    with pytest.raises(FourbarInputError, match="entry point 'no_such_package:Thing': No module named"):
        get_element("entry-point-broken")


def test_regress_separates_the_shear_effect_from_the_discretisation():
    # case 2 (slender links, L / h = 24 to 175): the element's Euler-Bernoulli limit passes the
    # 'other' tolerances of another formulation (it is the Hermite element's cubic: 0.0609 Hz and
    # 4.87e-5 relative, as hermite-2node), and shear and rotary inertia lower every frequency and
    # critical speed, by 1e-5 to 1e-3 (measured: up to 2.4e-4 and 6.1e-5)
    from compare.baseline import regress

    result = regress("timoshenko", cases=("case2",))
    assert result.regressions == 0 and result.tolerance_set == "other"
    assert result.limit_element == "timoshenko@shear-x10"
    moves = {
        q: [m.relative for m in result.physics_moves if m.quantity == q] for q in ("frequencies", "critical_speeds")
    }
    assert len(moves["frequencies"]) == 8 and len(moves["critical_speeds"]) == 38
    for values in moves.values():
        assert all(-1e-3 < v < -1e-6 for v in values)
