"""Closed-form kinematics against finite differences of the positions."""

import numpy as np
import pytest

from fem_core.kinematics import joint_positions, kinematics, link_angles
from fem_core.mechanism import BUILTIN_CASES, load_mechanism


@pytest.mark.parametrize("name", BUILTIN_CASES)
@pytest.mark.parametrize("branch", ["open", "crossed"])
def test_rates_against_finite_differences(name, branch):
    import dataclasses

    mech = dataclasses.replace(load_mechanism(name), branch=branch)
    phi = np.linspace(0.0, 2 * np.pi, 37)
    h = 1e-4
    kin = kinematics(mech, phi)

    plus, minus, mid = (np.array(link_angles(mech, phi + d)) for d in (h, -h, 0.0))
    # unwrap across the +-h steps (angles near +-pi)
    d1 = np.angle(np.exp(1j * (plus - minus))) / (2 * h)
    d2 = np.angle(np.exp(1j * (plus - mid))) / h**2 - np.angle(np.exp(1j * (mid - minus))) / h**2
    # Central differences: error O(h^2) ~ 1e-8 relative for rates; the second difference
    # loses digits to cancellation (eps / h^2 ~ 2e-8).
    np.testing.assert_allclose(kin.w3, d1[0], rtol=0, atol=1e-7)
    np.testing.assert_allclose(kin.w4, d1[1], rtol=0, atol=1e-7)
    np.testing.assert_allclose(kin.g3, d2[0], rtol=0, atol=2e-5)
    np.testing.assert_allclose(kin.g4, d2[1], rtol=0, atol=2e-5)


@pytest.mark.parametrize("name", BUILTIN_CASES)
def test_loop_closes_and_open_branch_is_above_ground(name):
    mech = load_mechanism(name)
    phi = np.linspace(0, 2 * np.pi, 91)
    pos = joint_positions(mech, phi)
    np.testing.assert_allclose(np.linalg.norm(pos["O34"] - pos["O23"], axis=-1), mech.coupler.length, rtol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(pos["O34"] - pos["O41"], axis=-1), mech.rocker.length, rtol=1e-13)
    assert pos["O34"][0, 1] > 0.0  # open assembly at phi2 = 0
