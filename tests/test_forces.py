"""Rigid-body dynamic force analysis: energy balance, pin-mass bookkeeping, end-force consistency."""

import numpy as np
import pytest

from fem_core.forces import force_analysis
from fem_core.mechanism import BUILTIN_CASES, load_mechanism

PHI = np.linspace(0.0, 2 * np.pi, 49, endpoint=False) + 0.05


@pytest.mark.parametrize("name", BUILTIN_CASES)
def test_crank_torque_times_speed_is_the_rate_of_kinetic_energy(name):
    mech = load_mechanism(name)
    fa = force_analysis(mech, PHI)
    h = 1e-5
    d_t = (force_analysis(mech, PHI + h).kinetic_energy - force_analysis(mech, PHI - h).kinetic_energy) / (2 * h)
    # per w2^2: tau w2 = dT/dt  ->  tau = dT/dphi2 (central difference, error ~ h^2 |T'''| ~ 1e-10)
    np.testing.assert_allclose(fa.crank_torque, d_t, atol=1e-8 * np.max(np.abs(d_t)) + 1e-12)
    assert np.max(np.abs(fa.crank_torque)) > 1e-4  # not trivially zero


@pytest.mark.parametrize("carriers", [("crank", "coupler"), ("coupler", "rocker"), ("crank", "rocker")])
def test_axial_forces_do_not_depend_on_which_link_carries_a_pin_mass(carriers):
    mech = load_mechanism("case3")  # 0.0271 kg at both moving pins
    particle = force_analysis(mech, PHI)
    lumped = force_analysis(mech, PHI, pin_mass_carriers=carriers)
    for link in ("crank", "coupler", "rocker"):
        np.testing.assert_allclose(lumped.axial_force[link], particle.axial_force[link], rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(lumped.axial_acceleration[link], particle.axial_acceleration[link], atol=1e-14)
    np.testing.assert_allclose(lumped.crank_torque, particle.crank_torque, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("name", BUILTIN_CASES)
def test_axial_force_at_the_far_end_equals_the_joint_force_there(name):
    # N(x) = P_o + rhoA a_ox x - 1/2 rhoA w~^2 x^2 must meet the axial component of the joint
    # force acting at x = L (equilibrium of the whole link along its axis).
    mech = load_mechanism(name)
    fa = force_analysis(mech, PHI)
    from fem_core.kinematics import kinematics

    kin = kinematics(mech, PHI)
    ends = {"crank": ("O23 crank", kin.phi2), "coupler": ("O34 coupler", kin.phi3), "rocker": ("O34 rocker", kin.phi4)}
    for link, (joint, angle) in ends.items():
        length = getattr(mech, link).length
        n_end = fa.axial_force_distribution(mech, link, [length])[:, 0]
        axis = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
        applied = np.sum(fa.joint_forces[joint] * axis, axis=-1)
        np.testing.assert_allclose(n_end, applied, atol=1e-12 + 1e-10 * np.max(np.abs(applied)))


def test_rotating_crank_is_in_tension_at_the_shaft():
    # A crank alone would be a rotating cantilever: N(L) = 0, N(0) = 1/2 rhoA w^2 L^2 > 0. In
    # the mechanism the coupler adds its pull; the crank force must still be tensile on average.
    fa = force_analysis(load_mechanism("case1"), PHI)
    assert np.mean(fa.axial_force["crank"]) > 0.0
