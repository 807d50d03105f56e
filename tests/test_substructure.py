"""The substructure (dynamic stiffness) eigensolver against dense LAPACK, configuration by
configuration: the same frequencies to round-off and the same mode shapes."""

import numpy as np
import pytest

from fem_core.assembly import ReducedSystem
from fem_core.eigen import dense_solve, eigen_sweep
from fem_core.fourier import sample_angles
from fem_core.mechanism import load_mechanism
from fem_core.substructure import SubstructureSolver


def _variants():
    out = {name: load_mechanism(name) for name in ("case1", "case2", "case3", "case4")}
    out["case1 rigid rocker"] = out["case1"].replace_link("rocker", rigid=True)
    out["case1 rigid coupler"] = out["case1"].replace_link("coupler", rigid=True)
    out["case4 rigid crank+rocker"] = out["case4"].replace_link("crank", rigid=True).replace_link("rocker", rigid=True)
    out["case3 mesh 10/10/10"] = out["case3"].with_mesh((10, 10, 10))
    return out


VARIANTS = _variants()


@pytest.mark.parametrize("label", sorted(VARIANTS))
def test_substructure_matches_dense_lapack(label):
    mech = VARIANTS[label]
    system = ReducedSystem(mech)
    phi = sample_angles(256)
    omega, modes = SubstructureSolver(system).solve(phi, 8)
    check = np.arange(1, 256, 23)
    ref_w, ref_x = dense_solve(system, phi[check], 8)
    # Both are exact up to round-off, which the links' axial stiffness puts at ~1e-9 relative
    # (the paper's E = 68900 GPa links: ~1e-6, measured 2e-6 for case 4 at mesh 10/10/10).
    stiff = mech.crank.youngs_modulus > 1e13 or mech.rocker.youngs_modulus > 1e13
    np.testing.assert_allclose(omega[check], ref_w, rtol=1e-6 if stiff else 1e-8)
    m = system.mass(phi[check])
    overlap = np.abs(np.einsum("nim,nij,njm->nm", modes[check], m, ref_x))
    assert np.min(overlap) > 1 - 1e-8
    norms = np.einsum("nim,nij,njm->nm", modes[check], m, modes[check])
    np.testing.assert_allclose(norms, 1.0, atol=1e-9)


def test_sweep_is_the_same_with_either_solver():
    system = ReducedSystem(load_mechanism("case3"))
    fast = eigen_sweep(system, 128, 4, method="substructure")
    slow = eigen_sweep(system, 128, 4, method="dense")
    np.testing.assert_allclose(fast.omega, slow.omega, rtol=1e-8)
    np.testing.assert_allclose(fast.modes, slow.modes, atol=1e-6 * np.abs(slow.modes).max())


PRESS_LINKAGE = """
name = "press-linkage"
ground_length = 0.300
branch = "open"
[crank]
length = 0.080
youngs_modulus = 200e9
density = 7800.0
thickness = 6.0e-3
width = 20.0e-3
elements = 2
rigid = true
[coupler]
length = 0.320
youngs_modulus = 200e9
density = 7800.0
thickness = 2.0e-3
width = 20.0e-3
elements = 4
[rocker]
length = 0.240
youngs_modulus = 200e9
density = 7800.0
thickness = 2.0e-3
width = 20.0e-3
elements = 4
[pin_masses]
coupler_rocker = 0.050
"""


def test_a_dynamic_stiffness_singular_to_the_last_bit_still_gives_its_null_vector(tmp_path):
    # The README's example linkage (rigid crank, pin mass at O34): with 14 modes the inverse
    # iteration meets a D(lambda) that is exactly singular in floating point even after its tiny
    # shift (LinAlgError before the SVD fallback). Frequencies against dense LAPACK at every
    # angle, to the round-off of the links' axial stiffness (1e-8 relative, as above).
    path = tmp_path / "press.toml"
    path.write_text(PRESS_LINKAGE)
    system = ReducedSystem(load_mechanism(str(path)))
    phi = sample_angles(1024)
    solver = SubstructureSolver(system)
    omega, _ = solver.solve(phi, 14)
    ref, _ = dense_solve(system, phi, 14)
    np.testing.assert_allclose(omega, ref, rtol=1e-8)
