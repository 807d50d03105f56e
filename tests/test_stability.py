"""Stability pipeline: Table 5, and harmonic balance cross-checked by Floquet (and Hill, and the
nodal route) for every paper case."""

import re

import numpy as np
import pytest

from compare.paper import table5_comparison
from fem_core.assembly import ReducedSystem
from fem_core.errors import FourbarInputError
from fem_core.mechanism import BUILTIN_CASES, load_mechanism
from fem_core.modal import modal_model
from fem_core.settings import PAPER, ModelSettings, StabilitySettings
from fem_core.stability import Floquet, HarmonicBalance, PeriodicSystem
from fem_core.stability.analysis import stability_analysis
from fem_core.stability.nodal import NodalFloquet


@pytest.fixture(scope="module")
def analyses():
    return {name: stability_analysis(ReducedSystem(load_mechanism(name)), PAPER) for name in BUILTIN_CASES}


def test_table5_critical_speeds(analyses):
    t5 = table5_comparison(analyses["case2"])
    # The goals: every printed value within 0.6 % (paper) and 0.15 % (Cleghorn et al.).
    # Measured: 0.53 % and 0.074 % (a uniform +0.07 % against Cleghorn et al.).
    assert t5.max_diff_paper_percent < 0.6
    assert t5.max_diff_cleghorn_percent < 0.15
    diffs = np.array([r.diff_cleghorn_percent for r in t5.rows])
    # one systematic offset, not scatter: the twenty differences spread over less than a fifth
    # of the 0.15 % tolerance
    assert np.ptp(diffs) < 0.03
    # all twenty are bounds of 2 pi periodic solutions of even order 12..22
    assert {r.period for r in t5.rows} == {"2pi"}
    assert sorted({r.order for r in t5.rows}) == [12, 14, 16, 18, 20, 22]


@pytest.mark.parametrize("name", BUILTIN_CASES)
def test_every_interval_is_confirmed_by_an_independent_floquet_integration(analyses, name):
    # The classification integrates in canonical coordinates; recompute every midpoint in the
    # (f, f') form (a different generator, not exactly symplectic) to 1e-12.
    an = analyses[name]
    mids = np.array([iv.midpoint for iv in an.intervals])
    unstable = np.array([iv.unstable for iv in an.intervals])
    reported = np.array([iv.midpoint_multiplier for iv in an.intervals])
    check = Floquet(canonical=False, rtol=1e-12).stability(an.system, mids).max_multiplier
    assert unstable.any() and (~unstable).any()
    assert np.all(check[~unstable] <= 1.0 + 1e-6)
    assert np.all(check[unstable] > 1.0)
    # and the growth per revolution agrees (1e-3 relative; measured 1e-3 at worst, case 1)
    np.testing.assert_allclose(np.log(check[unstable]), np.log(reported[unstable]), rtol=2e-3)


# HB convergence limits how close the critical speeds sit to the Floquet boundaries: the
# coefficients of cases 2 and 4 are nearly band-limited (HB converges to 1e-14), those of cases 1
# and 3 are rich in harmonics (1e-5 relative changes between N2 = 29 and 33), and at a boundary
# the double multiplier moves like the square root of the speed error.
BOUNDARY_TOLERANCE = {"case1": 5e-2, "case2": 1e-4, "case3": 3e-3, "case4": 1e-4}


@pytest.mark.parametrize("name", BUILTIN_CASES)
def test_harmonic_balance_bounds_are_floquet_boundaries(analyses, name):
    an = analyses[name]
    speeds, labels, orders, _ = an.critical.merged()
    sel = orders <= 12
    mu = Floquet(rtol=1e-13).multipliers(an.system, speeds[sel])
    target = np.where(labels[sel] == "2pi", 1.0, -1.0)
    distance = np.min(np.abs(mu - target[:, None]), axis=1)
    assert sel.sum() >= 40
    assert distance.max() < BOUNDARY_TOLERANCE[name]


@pytest.mark.parametrize("name", ["case2", "case3", "case4"])
def test_hill_growth_agrees_with_floquet(analyses, name):
    an = analyses[name]
    speeds = [iv.midpoint for iv in an.unstable_ranges if iv.midpoint_multiplier > 1.05][:5]
    hill = HarmonicBalance(40, 16).stability(an.system, speeds)
    flo = Floquet().stability(an.system, speeds)
    np.testing.assert_allclose(hill.growth_per_revolution, flo.growth_per_revolution, rtol=1e-6)


def test_nodal_and_modal_floquet_agree():
    # Coupler-only case 4 with truly rigid crank and rocker, a coarse coupler mesh so that the
    # nodal route (every DOF, exact matrices at every step) costs about a second per speed.
    mech = load_mechanism("case4").replace_link("crank", rigid=True).replace_link("rocker", rigid=True)
    system = ReducedSystem(mech.with_mesh((1, 2, 1)))
    speeds = [60.0, 95.0, 120.0]
    nodal = NodalFloquet(system).stability(speeds)
    growth = {}
    for modes in (2, 6):
        mm = modal_model(system, modes)
        # 32 coefficient harmonics: case 4's coefficients are below 1e-6 beyond 24; the rest of
        # the spectrum is the mode derivatives' round-off, which only costs integration steps
        periodic = PeriodicSystem(mm.lam, mm.c, mm.p, 32)
        growth[modes] = Floquet().stability(periodic, speeds).growth_per_revolution
    # 95 rad/s stable in both; the unstable speeds agree, and better with more modes
    assert nodal.stable[1] and growth[2][1] < 1e-9
    ref = nodal.growth_per_revolution[[0, 2]]
    err2 = np.abs(growth[2][[0, 2]] / ref - 1)
    err6 = np.abs(growth[6][[0, 2]] / ref - 1)
    assert err2.max() < 5e-3  # measured 2.4e-4 and 3.4e-3 (modal truncation)
    assert np.all(err6 < err2) and err6.max() < 1e-4


def test_stiff_links_through_the_modal_route_match_rigid_ones():
    stiff = load_mechanism("case4")
    rigid = stiff.replace_link("crank", rigid=True).replace_link("rocker", rigid=True)
    speeds = [110.0, 120.0, 130.0]
    out = []
    for mech in (stiff, rigid):
        mm = modal_model(ReducedSystem(mech), 2)
        out.append(Floquet().stability(PeriodicSystem(mm.lam, mm.c, mm.p, 16), speeds).growth_rate_per_s)
    np.testing.assert_allclose(out[0], out[1], rtol=1e-2)
    assert np.all(out[0] > 10.0)


def test_material_damping_modal_and_nodal_agree():
    # Stiffness-proportional damping D = beta K through two routes: the modal equations gain
    # (beta / w)(Psi^T K Psi f' + Psi^T K Psi' f), the nodal ones (beta / w)(K_r q' + T^T K T' q).
    # Measured at 120 rad/s, beta = 2e-4 s: 2.036092 (6 modes) and 2.036026 (nodal), and the
    # stable 95 rad/s decays at -0.0614 per revolution in both.
    mech = load_mechanism("case4").replace_link("crank", rigid=True).replace_link("rocker", rigid=True)
    system = ReducedSystem(mech.with_mesh((1, 2, 1)))
    mm = modal_model(system, 6)
    np.testing.assert_allclose(mm.damping_c, mm.lam, atol=1e-9 * np.abs(mm.lam).max())  # K-orthogonal modes
    beta, speeds = 2e-4, [95.0, 120.0]
    modal = Floquet().stability(PeriodicSystem.from_modal(mm, 32), speeds, damping=beta)
    undamped = Floquet().stability(PeriodicSystem.from_modal(mm, 32), speeds)
    nodal = NodalFloquet(system, damping=beta).stability([120.0])
    assert modal.growth_per_revolution[1] == pytest.approx(nodal.growth_per_revolution[0], rel=1e-4)
    assert modal.growth_per_revolution[0] < -0.05 and modal.stable[0]
    assert undamped.growth_per_revolution[1] - modal.growth_per_revolution[1] > 0.04


def test_damping_needs_damping_matrices():
    periodic = PeriodicSystem(np.ones(8), np.zeros(8), np.zeros(8))
    with pytest.raises(FourbarInputError, match="no damping matrices"):
        Floquet().stability(periodic, [1.0], damping=1e-3)


def test_floquet_in_bounded_blocks_gives_the_whole_revolution_result(monkeypatch):
    # Long revolutions are integrated in blocks of steps so that memory stays bounded (10 modes
    # at 16384 steps needed 2.5 GB in one piece). Forcing blocks of 8 steps on a 6-mode system,
    # with a step count that is not a multiple of the block, must reproduce the monodromy
    # matrices of the one-piece integration to round-off of the product (1e-10 relative).
    import fem_core.stability.floquet as floquet_module

    system = PeriodicSystem.from_modal(modal_model(ReducedSystem(load_mechanism("case4")), 6), 16)
    speeds = np.array([60.7, 120.0, 250.0])
    whole = Floquet().monodromy(system, speeds, n_steps=1000)
    monkeypatch.setattr(floquet_module, "_CACHE_NUMBERS", 0.0)
    monkeypatch.setattr(floquet_module, "_BATCH_NUMBERS", 8 * 4 * 3 * 12 * 12 + 1.0)
    blocked = Floquet().monodromy(system, speeds, n_steps=1000)
    scale = np.max(np.abs(whole), axis=(1, 2))[:, None, None]
    assert np.max(np.abs(blocked - whole) / scale) < 1e-10


def test_a_stable_gap_has_no_peak_and_an_unstable_range_has_one_inside_it(analyses):
    # In a stable gap every scanned max|mu| is 1 within the tolerance (case 4: 1 + 2.6e-13 at
    # most), so the largest of them says nothing and its place moved with the last bit of the
    # step arrays; the record gives none. An unstable range's peak is a scanned speed inside it,
    # where max|mu| exceeds the tolerance.
    from fem_core.stability.analysis import classify_intervals

    stable = unstable = 0
    an = analyses["case4"]  # before the scan: the midpoints alone
    for iv in classify_intervals(an.system, an.critical, an.modal.link_energy_share):
        assert np.isnan(iv.peak_speed) if not iv.unstable else iv.peak_speed == iv.midpoint
    for an in analyses.values():
        for gap in (g for g in an.stable_gaps if np.isfinite(g.max_multiplier)):
            assert gap.max_multiplier <= 1.0 + gap.tolerance and np.isnan(gap.peak_speed)
            stable += 1
        for r in (r for r in an.unstable_ranges if np.isfinite(r.max_multiplier)):
            top = r.upper if r.upper is not None else r.scanned_to
            assert r.max_multiplier > 1.0 + r.tolerance and r.lower <= r.peak_speed <= top
            unstable += 1
    assert stable > 10 and unstable > 10


@pytest.mark.parametrize(
    "build, field",
    [
        (lambda: ModelSettings(modes=None), "modes = None"),
        (lambda: ModelSettings(modes=2.5), "modes = 2.5"),
        (lambda: ModelSettings(n_fft=2), "nfft = 2"),
        (lambda: ModelSettings(derivative="central"), "derivative = 'central'"),
        (lambda: StabilitySettings(coef_harmonics=0), "coef-harmonics = 0"),
        (lambda: StabilitySettings(scan=False), "scan = False"),  # the old API's "no scan"
        (lambda: StabilitySettings(e=float("nan")), "e = nan"),
    ],
)
def test_settings_refuse_bad_values_by_name(build, field):
    with pytest.raises(FourbarInputError, match=re.escape(field)):
        build()


def test_the_charts_steps_give_the_states_of_eight_times_as_many():
    # The chart integrates each interval's midpoint with CHART_STEP_FACTOR (1) times the first
    # guess of the steps. Over the four paper cases x 101 values of e the states equal those with
    # 8 times the steps in all 29 001 intervals and an unstable midpoint's |mu| moves by at most
    # 4.0e-5 (measured); here case 2 at 11 values of e, |mu| held to 4e-3, 100 times that.
    from fem_core.stability.chart import CHART_STEP_FACTOR, default_window, stability_chart

    periodic = PeriodicSystem.from_modal(modal_model(ReducedSystem(load_mechanism("case2")), 2), 16)
    window, e = default_window(periodic.lam), np.linspace(0.0, 1.0, 11)
    coarse = stability_chart(periodic, window, e, step_factor=CHART_STEP_FACTOR)
    fine = stability_chart(periodic, window, e, step_factor=8)
    unstable = 0
    for a, b in zip(coarse.intervals, fine.intervals, strict=True):
        np.testing.assert_array_equal(a[:, :2], b[:, :2])  # the same critical speeds (harmonic balance)
        np.testing.assert_array_equal(a[:, 3], b[:, 3])  # the same states (NaN: not checked in both)
        on = b[:, 3] == 1.0
        np.testing.assert_allclose(a[on, 2], b[on, 2], rtol=4e-3)
        unstable += int(on.sum())
    assert unstable > 50  # the chart has unstable regions to compare
