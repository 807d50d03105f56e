"""The paper's eigenanalysis results: Table 3 (frequencies) and Table 4 (harmonics), case 1."""

import numpy as np
import pytest

from fem_core.assembly import ReducedSystem
from fem_core.eigen import eigen_sweep, natural_frequencies


@pytest.mark.parametrize("mesh_name, mesh", [("mesh1", (1, 2, 2)), ("mesh2", (2, 4, 4))])
def test_table3_to_the_printed_digit(tables, case1, mesh_name, mesh):
    omega, _ = natural_frequencies(ReducedSystem(case1.with_mesh(mesh)), np.radians([0.0, 90.0]), 10)
    ours = omega / (2 * np.pi)
    for row, key in enumerate(["phi2_deg_0", "phi2_deg_90"]):
        paper = np.array(tables["table3"][key][mesh_name])
        # Printed to 3 decimals (5-6 significant digits): 0.01 % is about ten printed units.
        np.testing.assert_allclose(ours[row], paper, rtol=1e-4)
        # in fact every value rounds to the printed one
        assert np.max(np.abs(ours[row] - paper)) <= 0.0005 + 1e-9


def test_table3_ansys_column_with_ten_elements_per_link(tables, case1):
    omega, _ = natural_frequencies(ReducedSystem(case1.with_mesh((10, 10, 10))), np.radians([0.0, 90.0]), 10)
    ours = omega / (2 * np.pi)
    for row, key in enumerate(["phi2_deg_0", "phi2_deg_90"]):
        ansys = np.array(tables["table3"][key]["ansys"])
        # ANSYS 5.5 beam elements (different element, unknown options): the paper itself reports
        # up to 0.8 % difference.
        np.testing.assert_allclose(ours[row], ansys, rtol=1e-2)


@pytest.fixture(scope="module")
def case1_sweep(case1_mesh2):
    return eigen_sweep(case1_mesh2, 1024, 2)


def test_table4_means_and_cosine_harmonics(tables, case1_sweep):
    cos, sin = case1_sweep.harmonics_hz(34)
    t4 = tables["table4"]
    for j, key in enumerate(["f1", "f2"]):
        # Printed to 3 decimals (the means to 33.6 / 49.5): 0.03 Hz covers the means' rounding.
        np.testing.assert_allclose(np.abs(cos[:33, j]), t4[f"{key}_cos"], atol=0.03)
        np.testing.assert_allclose(np.abs(cos[1:33, j]), t4[f"{key}_cos"][1:], atol=0.006)


def test_table4_sine_column_is_shifted_by_one_order(tables, case1_sweep):
    cos, sin = case1_sweep.harmonics_hz(34)
    t4 = tables["table4"]
    for j, key in enumerate(["f1", "f2"]):
        printed = np.array(t4[f"{key}_sin"])
        # The printed row m is our order m + 1 (m = 1..32) to the printed digit...
        np.testing.assert_allclose(np.abs(sin[2:34, j]), printed[1:33], atol=0.0035)
        # ...and does not match our order m at all ...
        assert np.max(np.abs(np.abs(sin[1:33, j]) - printed[1:33])) > 0.9
        # ...and our first sine harmonic (1.414 Hz and 1.088 Hz) is missing from the table.
        assert abs(sin[1, j]) > 1.0


def test_sweep_modes_are_mass_normalised_tracked_and_match_direct_solves(case1_mesh2, case1_sweep):
    sw = case1_sweep
    k = [0, 100, 511, 900]
    direct, _ = natural_frequencies(case1_mesh2, sw.phi2[k], 2)
    # same problem, batched differently: round-off of the ill-conditioned K_r (~1e-9)
    np.testing.assert_allclose(sw.omega[k], direct, rtol=1e-8)
    m = case1_mesh2.mass(sw.phi2[k])
    x = sw.modes[k]
    np.testing.assert_allclose(np.swapaxes(x, 1, 2) @ m @ x, np.broadcast_to(np.eye(2), (4, 2, 2)), atol=1e-10)
    # sign continuity: neighbouring modes overlap positively everywhere, including across 2 pi
    mm = case1_mesh2.mass(sw.phi2)
    ov = np.einsum("kim,kij,kjm->km", np.roll(sw.modes, 1, axis=0), mm, sw.modes)
    assert np.min(ov) > 0.99
