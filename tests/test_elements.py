"""Element formulations against Euler-Bernoulli closed forms and the Euler load."""

import numpy as np
import pytest

from fem_core.beam import SingleBeam, cantilever_frequencies, pinned_pinned_frequencies
from fem_core.elements import Section, element_names, get_element
from fem_core.mechanism import load_mechanism

ELEMENTS = ["yu-cleghorn-3node", "hermite-2node"]
LINK = load_mechanism("case1").coupler


def test_registry_lists_both_formulations():
    assert set(ELEMENTS) <= set(element_names())
    assert get_element("yu-cleghorn-3node").n_dof == 9
    assert get_element("hermite-2node").n_dof == 6


@pytest.mark.parametrize("name", ELEMENTS)
def test_element_matrices_structure(name):
    el = get_element(name)
    m = el.matrices(0.07, Section.of(LINK), x_offset=0.1)
    for mat in (m.mass, m.stiffness, m.geometric_force, m.geometric_acceleration, m.geometric_centrifugal):
        np.testing.assert_allclose(mat, mat.T, atol=1e-12 * np.abs(mat).max())
    np.testing.assert_allclose(m.gyroscopic, -m.gyroscopic.T, atol=1e-15)
    # Total translational mass: rigid translation in u or in v has kinetic energy 1/2 m.
    u_dofs = [i for i, (_, d) in enumerate(el.dof_labels) if d == "u"]
    ones = np.zeros(el.n_dof)
    ones[u_dofs] = 1.0
    assert ones @ m.mass @ ones == pytest.approx(LINK.mass_per_length * 0.07, rel=1e-13)
    # A rigid rotation v = theta x has no strain energy.
    x_nodes = 0.07 * np.asarray(el.node_positions)
    rot = np.zeros(el.n_dof)
    for i, (node, d) in enumerate(el.dof_labels):
        rot[i] = x_nodes[node] if d == "v" else (1.0 if d == "theta" else 0.0)
    assert abs(rot @ m.stiffness @ rot) < 1e-12 * np.abs(m.stiffness).max()


@pytest.mark.parametrize(
    "name, n_el, rtol",
    [
        ("yu-cleghorn-3node", 8, 1e-6),
        ("yu-cleghorn-3node", 16, 5e-9),
        ("hermite-2node", 16, 5e-4),
        ("hermite-2node", 32, 3e-5),
    ],
)
@pytest.mark.parametrize("supports", ["clamped-free", "pinned-pinned"])
def test_converges_to_euler_bernoulli(name, n_el, rtol, supports):
    # Four bending modes. Measured worst errors: quintic 6.9e-7 (8 el.), 2.8e-9 (16 el.);
    # cubic Hermite 2.6e-4 (16), 1.6e-5 (32). Tolerances are those with a 1.5-3x margin.
    exact = (cantilever_frequencies if supports == "clamped-free" else pinned_pinned_frequencies)(LINK, 4)
    fe = SingleBeam(LINK, name, n_el, supports).frequencies(4)
    np.testing.assert_allclose(fe, exact, rtol=rtol)
    # Consistent mass, conforming: an upper bound. The eigenvalues carry about 1e-12 relative
    # round-off (measured at 32 quintic elements, where the discretisation error is below it),
    # so the bound is tested with 100 times that.
    assert np.all(fe >= exact * (1 - 1e-10))


@pytest.mark.parametrize("supports", ["clamped-free", "pinned-pinned"])
def test_quintic_converges_at_eighth_order(supports):
    # Frequency error of a conforming element of lateral degree 5: h^(2 (5 - 1)) = h^8, a ratio
    # of 256 per halving. Modes 3-4 from 8 to 16 elements measured 238-250; their errors at 16
    # elements (6.5e-11 and more) are 65 times and more the 1e-12 round-off.
    exact = (cantilever_frequencies if supports == "clamped-free" else pinned_pinned_frequencies)(LINK, 4)
    err = [SingleBeam(LINK, "yu-cleghorn-3node", n, supports).frequencies(4)[2:] / exact[2:] - 1 for n in (8, 16)]
    assert np.all(err[0] / err[1] > 200.0)


@pytest.mark.parametrize("supports", ["clamped-free", "pinned-pinned"])
def test_hermite_converges_at_fourth_order(supports):
    exact = (cantilever_frequencies if supports == "clamped-free" else pinned_pinned_frequencies)(LINK, 2)
    err = [np.max(SingleBeam(LINK, "hermite-2node", n, supports).frequencies(2) / exact - 1) for n in (8, 16)]
    assert err[0] / err[1] > 12.0  # h^4 would give 16


@pytest.mark.parametrize("name", ELEMENTS)
def test_euler_load_drives_pinned_pinned_frequency_to_zero(name):
    beam = SingleBeam(LINK, name, 8, "pinned-pinned")
    p_euler = LINK.euler_load()
    w0 = beam.frequencies(1)[0]
    w_half = beam.frequencies(1, axial_load=-0.5 * p_euler)[0]
    w_euler = beam.frequencies(1, axial_load=-p_euler)[0]
    # Closed form for the sine mode: w^2 = w0^2 (1 - P / P_E).
    assert w_half == pytest.approx(w0 * np.sqrt(0.5), rel=1e-3 if name == "hermite-2node" else 1e-7)
    assert abs(w_euler) / w0 < (0.03 if name == "hermite-2node" else 1e-3)


def test_elements_agree_on_the_mechanism_when_refined():
    from fem_core.assembly import ReducedSystem
    from fem_core.eigen import natural_frequencies

    mech = load_mechanism("case1")
    phi = np.radians([0.0, 90.0])
    paper, _ = natural_frequencies(ReducedSystem(mech.with_mesh((8, 8, 8))), phi, 10)
    hermite, _ = natural_frequencies(ReducedSystem(mech.with_mesh((40, 40, 40)), "hermite-2node"), phi, 10)
    # Hermite at 40 elements per link converges as h^4: 10th mode within 2e-5.
    np.testing.assert_allclose(hermite, paper, rtol=2e-5)
