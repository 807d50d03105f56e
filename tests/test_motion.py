"""Motion-dependent matrices: Southwell's rotating cantilever, the Lagrangian structure of the
reduced nodal equations (eq. 22) and of the modal equations (eq. 32)."""

import numpy as np
import pytest

from fem_core import fourier
from fem_core.assembly import ReducedSystem
from fem_core.beam import SingleBeam
from fem_core.mechanism import load_mechanism
from fem_core.modal import modal_model, reduced_motion_matrices
from fem_core.stability.periodic import PeriodicSystem


@pytest.mark.parametrize("element", ["yu-cleghorn-3node", "hermite-2node"])
def test_southwell_coefficient_of_a_rotating_cantilever(element):
    crank = load_mechanism("case1").crank
    beam = SingleBeam(crank, element, 16, "clamped-free")
    w0 = beam.frequencies(1)[0]
    spin = 0.01 * w0
    w = beam.frequencies(1, spin=spin)[0]
    k = (w**2 - w0**2) / spin**2 + 1.0  # in-plane: w^2 = w0^2 + (k - 1) W^2
    assert k == pytest.approx(1.193, abs=1e-3)  # Southwell: 1.1933 for the first mode


@pytest.mark.parametrize(
    "label, mech",
    [
        ("case1", load_mechanism("case1")),
        ("case3", load_mechanism("case3")),
        ("case4 rigid", load_mechanism("case4").replace_link("crank", rigid=True).replace_link("rocker", rigid=True)),
    ],
)
def test_reduced_nodal_equations_are_lagrangian(label, mech):
    # M_r q'' + Gbar_r q' + (K_r/w^2 + Kbar_r) q = 0 comes from a Lagrangian, which requires
    # sym(Gbar_r) = M_r' and skew(Kbar_r) = N' with N = skew(Gbar_r) / 2. These identities tie
    # together T', T'', the kinematics and the force analysis: any sign or factor slip breaks them.
    system = ReducedSystem(mech)
    phi = fourier.sample_angles(256)
    g, k = reduced_motion_matrices(system, phi)
    m_r = system.mass(phi)
    sym_g, skew_g = 0.5 * (g + np.swapaxes(g, 1, 2)), 0.5 * (g - np.swapaxes(g, 1, 2))
    skew_k = 0.5 * (k - np.swapaxes(k, 1, 2))
    dm = fourier.derivative(m_r, 1, "spectral")
    dn = fourier.derivative(0.5 * skew_g, 1, "spectral")
    # spectral derivatives of smooth data: round-off level (2e-13 seen)
    assert np.max(np.abs(sym_g - dm)) <= 1e-9 * np.max(np.abs(dm))
    assert np.max(np.abs(skew_k - dn)) <= 1e-9 * np.max(np.abs(dn))


@pytest.mark.parametrize("name", ["case2", "case3", "case4"])
def test_modal_coefficients_are_lagrangian_before_the_projection(name):
    # The five-point mode derivatives leave a defect of their truncation error: measured 1.7e-4
    # (case 2), 5.6e-6 (case 3), 5.7e-5 (case 4); bound 5e-4, three times the largest. The
    # projection onto the exact identities only removes that, so it moves P by as little.
    mm = modal_model(ReducedSystem(load_mechanism(name)), 2, lagrangian=False)
    assert 0.0 < mm.lagrangian_defect < 5e-4
    projected = modal_model(ReducedSystem(load_mechanism(name)), 2, sweep=mm.sweep)
    assert np.max(np.abs(projected.p - mm.p)) <= 5e-4 * np.max(np.abs(mm.p))
    # and the result passes the independent check of the structure (spectral derivative of C,
    # 1e-9 relative), which the raw coefficients fail
    assert PeriodicSystem(projected.lam, projected.c, projected.p).is_lagrangian
    assert not PeriodicSystem(mm.lam, mm.c, mm.p).is_lagrangian
