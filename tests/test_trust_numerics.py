"""No silent wrong answers: the numerical limits of Floquet (low, absurd speeds), the stiffness
ratio of the links, memory, the nodal route's cost, non-finite inputs. Each limit is either a
correct answer or a FourbarInputError naming the field and the value."""

from pathlib import Path

import numpy as np
import pytest

from fem_core.assembly import ReducedSystem
from fem_core.eigen import eigen_sweep, natural_frequencies
from fem_core.errors import FourbarInputError, IllConditionedError, ResourceLimitError
from fem_core.mechanism import load_mechanism
from fem_core.modal import modal_model
from fem_core.resources import MEMORY_LIMIT_ENV, assembly_memory_bytes, memory_limit, sweep_memory_bytes
from fem_core.stability import Floquet, PeriodicSystem
from fem_core.stability.nodal import NodalFloquet

STEEL = Path(__file__).parent / "data" / "steel.toml"


@pytest.fixture(scope="module")
def steel():
    return load_mechanism(STEEL)


@pytest.fixture(scope="module")
def steel_periodic(steel):
    return PeriodicSystem.from_modal(modal_model(ReducedSystem(steel), 2, 256), 16)


# ---------------------------------------------------------------- A: Floquet at low speed
@pytest.mark.parametrize("speed", [1e-7, 1e-5, 1e-4, 1.0])
def test_floquet_refuses_speeds_below_min_speed(steel_periodic, speed):
    # Before: 1e-5 gave UNSTABLE, max|mu| = 3.26; 1e-4 a LinAlgError traceback.
    floquet = Floquet()
    low = floquet.min_speed(steel_periodic)
    assert 1.0 < low < 10.0  # 4.1 rad/s at 32768 steps, rtol 1e-10
    with pytest.raises(FourbarInputError, match=rf"speed = {speed:g} rad/s: below the lowest speed") as info:
        floquet.stability(steel_periodic, [50.0, speed])
    assert f"{low:.3g} rad/s at 32768 steps per revolution" in str(info.value)


def test_floquet_just_above_min_speed_is_converged_and_quasi_static(steel_periodic):
    # A small step budget puts min_speed where the test is fast; just above it the adaptive
    # answer is the doubled-budget one and the quasi-static expectation (a slowly varying stable
    # oscillator: |mu| = 1), just below it is refused.
    floquet = Floquet(max_steps=4096)
    low = floquet.min_speed(steel_periodic)
    assert 15.0 < low < 40.0  # 25.0
    speed = 1.02 * low
    mono = floquet.monodromy(steel_periodic, speed)[0]
    assert floquet.last_steps[0] <= 4096 and floquet.last_change[0] <= 63 * floquet.rtol
    doubled = Floquet(max_steps=8192).monodromy(steel_periodic, speed, n_steps=8192)[0]
    assert np.max(np.abs(mono - doubled)) <= 63 * floquet.rtol * np.max(np.abs(doubled))
    mu = np.abs(np.linalg.eigvals(mono))
    assert np.max(np.abs(mu - 1.0)) < 1e-6
    assert floquet.stability(steel_periodic, speed).stable[0]
    with pytest.raises(FourbarInputError, match=r"speed = 24\.\d+ rad/s: below the lowest speed"):
        floquet.stability(steel_periodic, 0.98 * low)


def test_floquet_adaptation_that_hits_max_steps_unconverged_raises(steel_periodic, monkeypatch):
    # Below the real limit with the a-priori check switched off: the adaptation reaches
    # max_steps still changing by ~1e-6 and must not return a verdict.
    floquet = Floquet(max_steps=4096)
    speed = 0.25 * floquet.min_speed(steel_periodic)
    monkeypatch.setattr(Floquet, "min_speed", lambda self, *args, **kwargs: 0.0)
    with pytest.raises(FourbarInputError, match=r"speed = 6\.\d+ rad/s: the Floquet integration did not converge"):
        floquet.stability(steel_periodic, speed)


@pytest.mark.parametrize(
    "speed, message",
    [
        (np.nan, r"speed = nan rad/s: must be a finite positive number"),
        (np.inf, r"speed = inf rad/s: must be a finite positive number"),
        (-3.0, r"speed = -3.0 rad/s: must be a finite positive number"),
        (0.0, r"speed = 0.0 rad/s: must be a finite positive number"),
        (1e300, r"speed = 1e\+300 rad/s: above the highest speed"),
    ],
)
def test_floquet_refuses_non_finite_and_absurd_speeds(steel_periodic, speed, message):
    with pytest.raises(FourbarInputError, match=message):
        Floquet().stability(steel_periodic, [speed])
    with pytest.raises(FourbarInputError, match=message):
        Floquet().monodromy(steel_periodic, [speed], n_steps=64)


def test_floquet_max_speed_is_where_stiffness_is_lost(steel_periodic):
    top = Floquet.max_speed(steel_periodic)
    assert 1e9 < top < 1e11  # 1.3e10: lam_min / w^2 at eps of the motion terms
    lam_min = np.min(np.linalg.eigvalsh(steel_periodic.lam))
    assert 1e-17 < lam_min / top**2 < 1e-14


# ---------------------------------------------------------------- B: stiffness ratio
def test_extreme_crank_stiffness_is_refused_and_names_the_link(steel):
    # Before: E = 1e25 gave 0.000 Hz for modes 1 and 2.
    mech = steel.replace_link("crank", youngs_modulus=1e25)
    with pytest.raises(IllConditionedError, match=r"crank\.youngs_modulus = 1e\+25 Pa: .*rigid = true for the crank"):
        ReducedSystem(mech)


def test_nearly_rigid_links_of_the_paper_pass_and_match_rigid(steel):
    for case in ("case2", "case4"):
        ReducedSystem(load_mechanism(case))
    # The paper's 'nearly rigid' E = 68900 GPa and 1e16 stay allowed; their frequencies converge
    # to the rigid crank's (measured 74.95302 at 68900 GPa, 74.953235 at 1e16, rigid 74.953235 Hz).
    rigid = natural_frequencies(ReducedSystem(steel.replace_link("crank", rigid=True)), [0.0], 2)[0]
    stiff = natural_frequencies(ReducedSystem(steel.replace_link("crank", youngs_modulus=1e16)), [0.0], 2)[0]
    np.testing.assert_allclose(stiff, rigid, rtol=1e-6)  # measured 4.4e-7
    paper = natural_frequencies(ReducedSystem(steel.replace_link("crank", youngs_modulus=68900e9)), [0.0], 2)[0]
    np.testing.assert_allclose(paper, rigid, rtol=3e-2)
    assert np.all(paper > 0.9 * rigid)


# ---------------------------------------------------------------- C: nodal route
@pytest.fixture(scope="module")
def coupler_only():
    mech = load_mechanism("case4").replace_link("crank", rigid=True).replace_link("rocker", rigid=True)
    return ReducedSystem(mech.with_mesh((1, 2, 1)))


def test_nodal_cost_is_stated_and_budget_refused(coupler_only):
    nodal = NodalFloquet(coupler_only)
    cost = nodal.cost(120.0)
    assert cost.steps == 4096 and cost.dofs == coupler_only.n
    assert cost.seconds == pytest.approx(4096 * 6e-8 * (2 * coupler_only.n) ** 3)
    assert 0 < cost.bytes < 2**30
    # Steps grow like w_max / w: at 1 rad/s about 4e5 steps, refused before integrating.
    with pytest.raises(ResourceLimitError, match=r"speed = 1 rad/s: the nodal Floquet route needs 524288 steps"):
        nodal.stability([120.0, 1.0])
    small = NodalFloquet(coupler_only, max_steps=1024, max_seconds=None)
    assert small.min_speed() == pytest.approx(2 * np.pi * small.w_max / (2.0 * 1024))
    with pytest.raises(ResourceLimitError, match=r"max_steps = 1024"):
        small.stability([0.99 * small.min_speed()])
    with pytest.raises(FourbarInputError, match=r"speed = nan rad/s"):
        nodal.stability([np.nan])


def test_nodal_case1_200_rad_s_is_refused_with_estimate():
    # Before: did not finish in 60 s (about 1 GB).
    nodal = NodalFloquet(ReducedSystem(load_mechanism("case1")))
    with pytest.raises(ResourceLimitError, match=r"speed = 200 rad/s: .*16384 steps per revolution x 60 DOF.*600"):
        nodal.stability([200.0])


def test_nodal_progress_callback_counts_every_step(coupler_only):
    calls = []
    nodal = NodalFloquet(coupler_only, progress=lambda done, total: calls.append((done, total)))
    plain = NodalFloquet(coupler_only).monodromy(300.0, n_steps=512)
    mono = nodal.monodromy(300.0, n_steps=512)
    np.testing.assert_array_equal(mono, plain)
    assert calls[-1] == (512, 512) and all(b == 512 for _, b in calls)


# ---------------------------------------------------------------- D: memory
def test_huge_meshes_are_refused_before_allocating(steel, monkeypatch):
    monkeypatch.delenv(MEMORY_LIMIT_ENV, raising=False)
    # Before: 1000/1000/1000 reached 7.5 GB and died with a MemoryError.
    for mesh in ((1000, 1000, 1000), (10000, 4, 4)):
        with pytest.raises(ResourceLimitError, match=rf"mesh = {'/'.join(map(str, mesh))} elements: .* GiB"):
            ReducedSystem(steel.with_mesh(mesh))
    assert assembly_memory_bytes(steel.with_mesh((1000, 1000, 1000))) == pytest.approx(7.25 * 2**30, rel=1e-2)
    # the limit moves with the argument and the environment variable
    ReducedSystem(steel.with_mesh((200, 4, 4)))
    with pytest.raises(ResourceLimitError, match=r"above the limit of 0.000977 GiB"):
        ReducedSystem(steel.with_mesh((200, 4, 4)), memory_limit=2**20)
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "0.001")
    assert memory_limit() == pytest.approx(0.001 * 2**30)
    with pytest.raises(ResourceLimitError):
        ReducedSystem(steel.with_mesh((200, 4, 4)))
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "lots")
    with pytest.raises(FourbarInputError, match=rf"{MEMORY_LIMIT_ENV} = 'lots'"):
        memory_limit()


def test_sweep_memory_is_checked_and_paper_meshes_pass(steel, monkeypatch):
    monkeypatch.delenv(MEMORY_LIMIT_ENV, raising=False)
    for mesh in ((10, 10, 10), (8, 16, 16)):
        system = ReducedSystem(steel.with_mesh(mesh))
        assert sweep_memory_bytes(system, 1024, 10) < 0.25 * 2**30  # 0.11 GiB for 8/16/16
    system = ReducedSystem(steel.with_mesh((300, 300, 300)))
    with pytest.raises(ResourceLimitError, match=r"mesh = 300/300/300 elements \(5409 DOF\), nfft = 1024"):
        eigen_sweep(system, 1024, 2)
    with pytest.raises(ResourceLimitError):
        modal_model(system, 2, 1024)


# ---------------------------------------------------------------- E: crank angles
@pytest.mark.parametrize("value, text", [(np.nan, "nan"), (np.inf, "inf")])
def test_non_finite_crank_angles_are_refused(steel, value, text):
    system = ReducedSystem(steel)
    for method in ("dense", "substructure"):
        with pytest.raises(FourbarInputError, match=rf"phi2 = {text}: must be a finite crank angle"):
            natural_frequencies(system, [0.0, value], 2, method=method)
