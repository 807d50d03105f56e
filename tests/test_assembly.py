"""Joints and the configuration-dependent reduction q_full = T(phi2) q_r."""

import numpy as np
import pytest

from fem_core.assembly import ReducedSystem
from fem_core.eigen import natural_frequencies
from fem_core.mechanism import load_mechanism

PHI = np.linspace(0.0, 2 * np.pi, 13, endpoint=False) + 0.1


def _variants():
    case1 = load_mechanism("case1")
    return {
        "flexible": ReducedSystem(case1),
        "hermite": ReducedSystem(case1, "hermite-2node"),
        "rigid crank": ReducedSystem(case1.replace_link("crank", rigid=True)),
        "rigid rocker": ReducedSystem(case1.replace_link("rocker", rigid=True)),
        "rigid coupler": ReducedSystem(case1.replace_link("coupler", rigid=True)),
        "rigid coupler+rocker": ReducedSystem(
            case1.replace_link("coupler", rigid=True).replace_link("rocker", rigid=True)
        ),
    }


VARIANTS = _variants()


@pytest.mark.parametrize("label", sorted(VARIANTS))
def test_transformation_satisfies_the_joints(label):
    sys = VARIANTS[label]
    (t,) = sys.transformation(PHI)
    a = sys._constraint_matrix(PHI)[0]
    assert np.max(np.abs(a @ t)) < 1e-12
    # T has full column rank: q_r are independent coordinates.
    assert np.min(np.linalg.svd(t, compute_uv=False)) > 1e-3


@pytest.mark.parametrize("label", sorted(VARIANTS))
def test_transformation_derivatives_against_finite_differences(label):
    sys = VARIANTS[label]
    h = 1e-4
    t, t1, t2 = sys.transformation(PHI, 2)
    tp, tm = sys.transformation(PHI + h)[0], sys.transformation(PHI - h)[0]
    # Central differences: truncation h^2 |T'''| / 6 ~ 1e-8, round-off eps / h^2 ~ 2e-8.
    np.testing.assert_allclose(t1, (tp - tm) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(t2, (tp - 2 * t + tm) / h**2, atol=5e-6)
    assert np.max(np.abs(t2)) > 0.1  # the test is not vacuous


def test_rigid_links_have_no_elastic_dof():
    flex = VARIANTS["flexible"].n
    assert VARIANTS["rigid crank"].n == flex - 12  # the crank's 12 independent DOFs vanish
    # A rigid rocker keeps one DOF, its small rotation about O41, which then carries the
    # coupler's O34 translations (two fewer independent DOFs on the coupler).
    assert VARIANTS["rigid rocker"].n == flex - 23 + 1 - 2


def test_pin_mass_carrier_does_not_change_the_physics():
    case3 = load_mechanism("case3")
    phi = np.radians([0.0, 77.0, 201.0])
    ref, _ = natural_frequencies(ReducedSystem(case3, pin_mass_carriers=("crank", "coupler")), phi, 10)
    for carriers in [("coupler", "rocker"), ("crank", "rocker"), ("coupler", "coupler")]:
        other, _ = natural_frequencies(ReducedSystem(case3, pin_mass_carriers=carriers), phi, 10)
        # identical up to round-off (axial stiffness makes K_r ill-conditioned: ~1e-10 seen)
        np.testing.assert_allclose(other, ref, rtol=1e-9)
    # and the pin masses matter: added mass lowers every frequency (Rayleigh)
    import dataclasses

    from fem_core.mechanism import PinMasses

    bare, _ = natural_frequencies(ReducedSystem(dataclasses.replace(case3, pin_masses=PinMasses())), phi, 10)
    assert np.all(ref < bare * (1 - 1e-5))
    assert np.max(1 - ref / bare) > 0.3  # modes that move the pins drop by tens of percent


@pytest.mark.parametrize("case, stiff_links", [("case2", ["crank"]), ("case4", ["crank", "rocker"])])
def test_rigid_flag_is_the_limit_of_the_papers_stiff_links(case, stiff_links):
    mech = load_mechanism(case)
    rigid = mech
    for name in stiff_links:
        rigid = rigid.replace_link(name, rigid=True)
    phi = np.radians([0.0, 90.0, 250.0])
    stiff, _ = natural_frequencies(ReducedSystem(mech), phi, 6)
    exact, _ = natural_frequencies(ReducedSystem(rigid), phi, 6)
    # E = 68900 GPa is 1000x the aluminium links: their compliance lowers the first three
    # modes by at most 1.4e-4 and modes 4-6 by at most 1.8e-3 (measured); truly rigid links
    # are the upper bound.
    np.testing.assert_allclose(stiff[:, :3], exact[:, :3], rtol=2e-4)
    np.testing.assert_allclose(stiff, exact, rtol=2.5e-3)
    # (within round-off: 1000x stiffer links leave K_r with ~1e-6 relative eigenvalue noise)
    assert np.all(exact >= stiff * (1 - 1e-5))
