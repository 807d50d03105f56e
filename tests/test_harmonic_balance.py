"""Harmonic balance and Floquet through the public API, against Mathieu's characteristic values."""

import numpy as np
import pytest
import scipy.special

from fem_core.stability import Floquet, HarmonicBalance, PeriodicSystem, critical_speeds, floquet_multipliers

N = 64
PHI = 2 * np.pi * np.arange(N) / N


def mathieu(q):
    """Mathieu y'' + (a - 2 q cos 2t) y = 0 written in phi = 2t: f'' + (a/4 - q/2 cos phi) f = 0,
    i.e. lam = 1/4, p = -q/2 cos phi and 1/w^2 = a."""
    lam = np.full((N, 1, 1), 0.25)
    return lam, np.zeros((N, 1, 1)), (-(q / 2) * np.cos(PHI))[:, None, None]


@pytest.mark.parametrize("q", [0.5, 2.0, 6.0])
def test_mathieu_characteristic_values(q):
    lam, c, p = mathieu(q)
    res = critical_speeds(lam, c, p, n_harmonics=33, n_coef_harmonics=1)
    # period pi in t = 2 pi in phi: even orders; period 2 pi in t = 4 pi in phi: odd orders
    even = [scipy.special.mathieu_a(m, q) for m in range(0, 20, 2)] + [
        scipy.special.mathieu_b(m, q) for m in range(2, 20, 2)
    ]
    odd = [scipy.special.mathieu_a(m, q) for m in range(1, 20, 2)] + [
        scipy.special.mathieu_b(m, q) for m in range(1, 20, 2)
    ]
    for expected, found in ((even, res.period_2pi), (odd, res.period_4pi)):
        speeds = np.sort(np.array([a for a in expected if a > 0]) ** -0.5)
        rel = np.array([np.min(np.abs(found - w)) / w for w in speeds])
        assert rel.max() < 1e-8
        assert np.all(np.diff(found) >= 0)  # sorted (a_m and b_m coincide to round-off for small q)


def test_floquet_multipliers_at_mathieu_boundaries_are_plus_minus_one():
    q = 2.0
    lam, c, p = mathieu(q)
    a2, a3 = scipy.special.mathieu_a(2, q), scipy.special.mathieu_b(3, q)
    mu2 = floquet_multipliers(lam, c, p, a2**-0.5)
    mu3 = floquet_multipliers(lam, c, p, a3**-0.5)
    # a double multiplier at +1 / -1: sqrt-sensitive, so 1e-5 for a ~1e-10 monodromy error
    assert np.max(np.abs(mu2 - 1.0)) < 1e-4 and np.max(np.abs(mu3 + 1.0)) < 1e-4
    # inside the first tongue (between b1 and a1) the motion grows; below a0... stable
    a1, b1 = scipy.special.mathieu_a(1, q), scipy.special.mathieu_b(1, q)
    inside = floquet_multipliers(lam, c, p, (0.5 * (a1 + b1)) ** -0.5)
    assert np.max(np.abs(inside)) > 1.5
    between = floquet_multipliers(lam, c, p, (0.5 * (a1 + scipy.special.mathieu_b(2, q))) ** -0.5)
    assert abs(np.max(np.abs(between)) - 1.0) < 1e-12  # symplectic: exactly on the unit circle


def test_floquet_steps_converge_at_sixth_order():
    lam, c, p = mathieu(3.0)
    system = PeriodicSystem(lam, c, p)
    fl = Floquet()
    w = np.array([0.7])
    ref = fl.monodromy(system, w, n_steps=4096)
    e1 = np.max(np.abs(fl.monodromy(system, w, n_steps=64) - ref))
    e2 = np.max(np.abs(fl.monodromy(system, w, n_steps=128) - ref))
    assert e1 / e2 > 40.0  # 2^6 = 64 for a sixth-order method


def test_hill_growth_agrees_with_floquet_on_mathieu():
    q = 4.0
    lam, c, p = mathieu(q)
    system = PeriodicSystem(lam, c, p)
    b2, a2, b3 = (scipy.special.mathieu_b(2, q), scipy.special.mathieu_a(2, q), scipy.special.mathieu_b(3, q))
    # inside the tongue b2 < a < a2 (unstable) and in the stable band a2 < a < b3
    speeds = np.array([0.5 * (b2 + a2), 0.5 * (a2 + b3)]) ** -0.5
    hill = HarmonicBalance(30, 1).stability(system, speeds)
    flo = Floquet().stability(system, speeds)
    assert flo.growth_per_revolution[0] > 0.1 and flo.stable[1]
    # two independent routes (frequency domain, time domain) to 1e-9 per revolution
    np.testing.assert_allclose(hill.growth_per_revolution, flo.growth_per_revolution, atol=1e-9)


def test_bad_periodic_input_is_rejected():
    from fem_core.errors import FourbarInputError

    with pytest.raises(FourbarInputError, match="shapes differ"):
        PeriodicSystem(np.ones((8, 2, 2)), np.ones((8, 1, 1)), np.ones((8, 2, 2)))


def test_both_periods_solve_the_symmetric_definite_problem():
    # With the a_0 columns weighted so that the real basis is unitary up to a scale, B and L of a
    # Lagrangian system are symmetric for both periods and L is positive definite: the Cholesky
    # path (a factor in the cache) is taken for 2 pi and 4 pi alike.
    from fem_core.assembly import ReducedSystem
    from fem_core.mechanism import load_mechanism
    from fem_core.modal import modal_model
    from fem_core.stability import PeriodicSystem

    periodic = PeriodicSystem.from_modal(modal_model(ReducedSystem(load_mechanism("case1")), 2), 16)
    hb = HarmonicBalance()
    for period in ("2pi", "4pi"):
        assert hb._reduced(periodic, period, hb.n_harmonics)[2] is not None, period
