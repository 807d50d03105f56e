"""The Floquet scan of every interval between critical speeds (issue 9, item 1.2): a
combination resonance inside a "stable gap" of harmonic balance is found, typed and bounded.

References: Floquet at the two speeds of the issue's reproduction (333.5 and 333.9 rad/s grow,
2 modes); the first-order condition of a sum-type combination resonance, nu_1(w) + nu_2(w) = k
with nu_j = sqrt(mean(Lambda_jj) / w^2 + mean(P_jj)) the natural frequencies per revolution;
Floquet just outside and inside each bisected edge.
"""

import numpy as np
import pytest
from scipy.optimize import brentq

from fem_core.assembly import ReducedSystem
from fem_core.mechanism import load_mechanism
from fem_core.settings import PAPER, ScanSettings
from fem_core.stability import Floquet
from fem_core.stability.analysis import stability_analysis

WINDOW = (150.0, 345.0)  # rad/s: the steel linkage's combination bands of order 3 to 7


@pytest.fixture(scope="module")
def steel():
    return ReducedSystem(load_mechanism("tests/data/steel.toml"))


@pytest.fixture(scope="module")
def scanned(steel):
    return stability_analysis(steel, PAPER, speed_range=WINDOW)


def band_at(analysis, speed):
    return next(iv for iv in analysis.intervals if iv.lower <= speed <= (iv.upper or np.inf))


def test_the_midpoint_alone_calls_the_gap_stable(steel):
    # what the tool printed before: 326.22-337.15 rad/s "stable", only 331.68 checked
    midpoint_only = stability_analysis(steel, PAPER.without_scan(), speed_range=(320.0, 340.0))
    gap = band_at(midpoint_only, 333.9)
    assert not gap.unstable and gap.lower == pytest.approx(326.222, abs=1e-3)
    assert gap.upper == pytest.approx(337.146, abs=1e-3)


def test_the_scan_finds_the_combination_band_inside_that_gap(scanned):
    band = band_at(scanned, 333.9)
    assert band is band_at(scanned, 333.5) and band.unstable
    assert band.kind == "combination" and band.lower_period == band.upper_period == "combination"
    assert abs(band.peak_multiplier.imag) > 0.1  # a complex pair leaves the unit circle
    # Floquet at the two speeds (2 modes, N1 = 16): 0.0505 and 0.0290 per revolution
    growth = Floquet().stability(scanned.system, [333.5, 333.9]).growth_per_revolution
    np.testing.assert_allclose(growth, [0.0505, 0.0290], atol=5e-4)
    assert band.max_multiplier >= np.exp(growth.max())
    # neighbours: the stable rest of the harmonic-balance interval, bounded by its 2 pi speeds
    below, above = band_at(scanned, band.lower - 0.01), band_at(scanned, band.upper + 0.01)
    assert not below.unstable and not above.unstable
    assert below.lower_period == "2pi" and above.upper_period == "2pi"
    assert scanned.combination_ranges and band in scanned.combination_ranges


def test_bisected_edges_hold_against_an_independent_floquet_run(scanned):
    tol = 2e-5  # 20 x the bisection tolerance (1e-6 relative)
    edges = [(iv.lower, iv.upper) for iv in scanned.combination_ranges]
    assert len(edges) >= 3
    outside = np.array([[lo * (1 - tol), hi * (1 + tol)] for lo, hi in edges]).ravel()
    inside = np.array([[lo * (1 + tol), hi * (1 - tol)] for lo, hi in edges]).ravel()
    f = Floquet(rtol=1e-12, canonical=False)  # the other integration path
    assert np.all(f.stability(scanned.system, outside).max_multiplier < 1 + 1e-6)
    assert np.all(f.stability(scanned.system, inside).max_multiplier > 1 + 1e-6)


def test_low_order_combination_bands_sit_where_first_order_theory_puts_them(scanned):
    lam = np.mean(np.diagonal(scanned.modal.lam, axis1=1, axis2=2), axis=0)
    p = np.mean(np.diagonal(scanned.modal.p, axis1=1, axis2=2), axis=0)

    def predicted(k):
        return brentq(lambda w: np.sqrt(lam / w**2 + p).sum() - k, 50.0, 2000.0)

    centres = [0.5 * (iv.lower + iv.upper) for iv in scanned.combination_ranges]
    # orders 6 and 7 (narrow bands, weak modulation): within 1 % of nu_1 + nu_2 = k; the
    # first-order condition ignores the modulation's own frequency shift (q ~ 5 here)
    for k in (6, 7):
        w = predicted(k)
        assert min(abs(c / w - 1) for c in centres) < 0.01


def test_the_window_restricts_the_work_and_agrees_with_the_wider_scan(steel, scanned):
    narrow = stability_analysis(steel, PAPER, speed_range=(320.0, 340.0))
    n_wide, n_narrow = scanned.settings.scan.speeds_scanned, narrow.settings.scan.speeds_scanned
    assert n_narrow == pytest.approx(np.log(340 / 320) / 5e-4, rel=0.05) and n_narrow < n_wide / 10
    a, b = band_at(narrow, 333.9), band_at(scanned, 333.9)
    assert a.lower == pytest.approx(b.lower, rel=2e-6) and a.upper == pytest.approx(b.upper, rel=2e-6)
    assert narrow.intervals[0].lower_period == "window" and narrow.intervals[-1].upper_period == "window"


def test_the_summary_states_what_was_checked(scanned):
    text = scanned.describe_check()
    assert "every interval scanned by Floquet at 0.05 % of speed" in text and "bisected to 1e-06" in text
    with pytest.raises(ValueError, match="scan resolution"):
        ScanSettings(resolution=0.0)


def test_the_step_points_by_fft_are_the_harmonic_sum_at_each_point(case1):
    """The Floquet step arrays take lam, c, p at the Gauss points of a revolution from one inverse
    FFT per matrix and node (PeriodicSystem.on_grid) instead of the sum over 2H + 1 harmonics at
    each point (evaluate). Against that sum carried out in extended precision (x86 long double) at
    200 points, 10 modes, N1 = 64, 16384 steps: the FFT's error is 3e-16 of the largest value,
    the float64 harmonic sum's 1e-15 (its phases m phi round); tolerance 3e-14, 100 times the FFT's.
    The block path of at_step_nodes (over its memory budget) is the harmonic sum itself."""
    from fem_core.modal import modal_model
    from fem_core.stability import PeriodicSystem
    from fem_core.stability.magnus import GAUSS3

    system = PeriodicSystem.from_modal(modal_model(ReducedSystem(case1), 10), 64)
    n_steps, node = 16384, GAUSS3[0]
    picked = np.linspace(0, n_steps - 1, 200).astype(int)
    m = np.arange(-system.max_harmonic, system.max_harmonic + 1).astype(np.longdouble)
    two_pi = 2 * np.longdouble("3.14159265358979323846264338327950288")
    phi = (picked.astype(np.longdouble) + np.longdouble(node)) * two_pi / n_steps
    basis = np.exp(1j * np.outer(phi, m))
    for name, by_fft in zip(("lam", "c", "p"), system.on_grid(n_steps, node), strict=True):
        exact = np.einsum("pm,mij->pij", basis, system.coefficients(name).astype(np.clongdouble)).real
        scale = float(np.max(np.abs(exact)))
        assert float(np.max(np.abs(by_fft[picked] - exact))) <= 3e-14 * scale, name
    # a block of steps from the FFT grid (within budget) and from the harmonic sum (over it)
    grid = system.at_step_nodes(n_steps, GAUSS3, 4096, 256, ("p",), budget=1e9)[0]
    summed = system.at_step_nodes(n_steps, GAUSS3, 4096, 256, ("p",), budget=0)[0]
    assert grid.shape == summed.shape == (3 * 256, 10, 10)
    assert np.max(np.abs(grid - summed)) <= 3e-14 * np.max(np.abs(summed))


@pytest.mark.parametrize("n_samples, n_harmonics", [(8, None), (8, 2), (9, None), (16, 5)])
def test_the_fft_grid_folds_harmonics_and_handles_the_nyquist_term(n_samples, n_harmonics):
    """Small, odd and even grids (fewer points than harmonics: each harmonic folds onto the
    grid), the split Nyquist term of an even sampling, shifted offsets: on_grid against the
    harmonic sum at the same points. Random samples, so nothing is special; measured 1.5e-14
    absolute at most on values of order 1, tolerance 1e-12."""
    from fem_core.stability import PeriodicSystem

    rng = np.random.default_rng(7)
    system = PeriodicSystem(*(rng.standard_normal((n_samples, 2, 2)) for _ in range(3)), n_harmonics)
    for n_points in (1, 2, 3, 4, 5, 7, 16, 17):
        for offset in (0.0, 0.11, 0.5, -0.3):
            phi = (np.arange(n_points) + offset) * 2.0 * np.pi / n_points
            for by_fft, summed in zip(system.on_grid(n_points, offset), system.evaluate(phi), strict=True):
                assert np.max(np.abs(by_fft - summed)) <= 1e-12, (n_points, offset)


def test_step_nodes_outside_the_revolution_are_refused_and_each_thread_keeps_its_own():
    """at_step_nodes refuses steps past the revolution (its grid slice would have been cut
    short), and two threads on one system each keep their own cached grids, so neither clears
    the other's (whether a value came from the FFT or the sum would otherwise depend on timing)."""
    import threading

    from fem_core.stability import PeriodicSystem

    rng = np.random.default_rng(1)
    system = PeriodicSystem(*(rng.standard_normal((16, 3, 3)) for _ in range(3)), 5)
    with pytest.raises(ValueError, match="steps 60 .. 67: outside the revolution's 0 .. 63"):
        system.at_step_nodes(64, (0.5,), 60, 8, ("lam",), 1e9)
    barrier = threading.Barrier(2)

    def work(k):
        system.at_step_nodes(64 * (k + 1), (0.5,), 0, 8, ("lam",), 1e9)
        barrier.wait()  # both stores exist at once

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    stores = system.solver_cache["step nodes"]
    assert len(stores) == 2 and {n for s in stores.values() for n, _ in s} == {64, 128}
