"""Floquet with the multipliers' moduli converged (fem_core.stability.moduli) against Floquet
with the whole monodromy matrix converged, and the reference's modal check built on it."""

import numpy as np
import pytest

from compare.reference_check import ReferenceModeCheck
from fem_core.assembly import ReducedSystem
from fem_core.errors import FourbarInputError
from fem_core.mechanism import load_mechanism
from fem_core.modal import modal_model
from fem_core.stability import Floquet, PeriodicSystem
from fem_core.stability.moduli import GROWTH_TOL, growth_stability, moduli_converged_multipliers


@pytest.fixture(scope="module")
def case1_6_modes():
    return PeriodicSystem.from_modal(modal_model(ReducedSystem(load_mechanism("case1")), 6), 64)


def test_moduli_converged_growth_is_the_matrix_converged_one_at_fewer_steps(case1_6_modes):
    # Stable (65.6), combination / 2 pi tongues (114.7, 195.7) and an unstable range (300 rad/s).
    # The adaptation accepts a change of ln max|mu| (and of each modulus relative to the largest)
    # of GROWTH_TOL = 1e-7 between step counts, so its
    # result is within about 1e-7 / 63 (Richardson, sixth order) of the converged one; held to
    # GROWTH_TOL itself. Measured at 10 modes on cases 1, 3, 4: 3e-10, at 10 to 16 times fewer steps.
    speeds = [65.6, 114.7, 195.7, 300.0, 1200.0]
    floquet = Floquet()
    matrix = floquet.stability(case1_6_modes, speeds)
    matrix_steps = floquet.last_steps.copy()
    mult, steps = moduli_converged_multipliers(floquet, case1_6_modes, speeds)
    growth = np.log(np.max(np.abs(mult), axis=1))
    assert np.max(np.abs(growth - matrix.growth_per_revolution)) <= GROWTH_TOL
    relative = np.sort(np.abs(mult), axis=1) / np.exp(growth)[:, None]
    matrix_relative = np.sort(np.abs(matrix.multipliers), axis=1) / matrix.max_multiplier[:, None]
    assert np.max(np.abs(relative - matrix_relative)) <= GROWTH_TOL
    assert np.all(steps <= matrix_steps) and np.sum(steps) < np.sum(matrix_steps) / 2
    result = growth_stability(floquet, case1_6_modes, speeds)
    assert np.array_equal(result.stable, matrix.stable)
    assert result.stable.tolist() == [True, False, False, False, False]


def test_moduli_adaptation_names_the_speed_it_cannot_converge(case1_6_modes):
    # 1e-16 per revolution is below the round-off of a product of thousands of steps
    with pytest.raises(FourbarInputError, match="speed = 300 rad/s: the Floquet multipliers' moduli did not"):
        moduli_converged_multipliers(Floquet(max_steps=2048), case1_6_modes, [300.0], growth_tol=1e-16)
    with pytest.raises(FourbarInputError, match="growth_tol = 0"):
        moduli_converged_multipliers(Floquet(), case1_6_modes, [114.7], growth_tol=0)


def test_reference_mode_check_agrees_and_disagrees_by_its_tolerance():
    # growth 0.8543 and 1.2058 at 10 modes; 5 % or 0.01/rev allowed, and the same verdict
    same = ReferenceModeCheck((114.7, 181.2), {10: (0.8543, 1.2058), 11: (0.8542, 1.2054)}, {})
    assert same.agrees() and same.worst_change() == pytest.approx(4e-4)
    moved = ReferenceModeCheck((114.7, 181.2), {10: (0.8543, 1.2058), 11: (0.8543, 1.30)}, {})
    assert not moved.agrees()
    # within 0.01/rev, but across the verdict threshold (STABLE_GROWTH = 0.01 per revolution)
    flipped = ReferenceModeCheck((65.6,), {10: (0.008,), 11: (0.011,)}, {})
    assert not flipped.agrees() and "DIFFER" in flipped.describe()
    none = ReferenceModeCheck((98.4,), {10: (0.0,), 11: None}, {11: "tracked mode 11 returns with its sign flipped"})
    assert none.compared() == [] and "no other model" in none.describe()
    assert "11 modes cannot be used" in none.describe()
    assert ReferenceModeCheck.from_dict(same.as_dict()) == same
