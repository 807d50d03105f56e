"""Modal convergence (docs/formulation.md sections 12.1-12.2): the default model is chosen by
convergence, and a given model is checked against it, on a mechanism where 2 modes miss unstable
ranges (case 1 at 114.7 and 195.7 rad/s grow by 0.854 and 2.79 per revolution with 10 modes;
Exudyn: 0.8545 and 2.798)."""

import json

import numpy as np
import pytest

from compare.cli import main
from fem_core.assembly import ReducedSystem
from fem_core.errors import ModeTrackingError
from fem_core.mechanism import load_mechanism
from fem_core.settings import PAPER
from fem_core.stability import Floquet
from fem_core.stability.analysis import stability_analysis
from fem_core.stability.convergence import modal_check
from fem_core.stability.modal_convergence import (
    ConvergenceTolerance,
    ModelFamily,
    ModelVerdicts,
    compare_models,
    converge_modes,
)

WINDOW = (110.0, 120.0)  # holds 114.7 rad/s: stable with 2 modes, 0.854 per revolution with 10


def run(argv, capsys):
    rc = main(argv)
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


@pytest.fixture(scope="module")
def case1():
    system = ReducedSystem(load_mechanism("case1"))
    convergence, built = converge_modes(ModelFamily(system), WINDOW)
    paper = stability_analysis(system, PAPER, speed_range=WINDOW)
    return system, convergence, built, paper


def test_the_sequence_converges_beyond_two_modes_and_catches_114_7(case1):
    _, convergence, built, _ = case1
    assert convergence.converged and convergence.modes >= 4
    # three models in a row agree, the first of them is the answer
    assert [c.agrees for c in convergence.changes[-2:]] == [True, True]
    assert not convergence.changes[0].agrees  # 2 -> 4 modes: bands appear
    k = int(np.argmin(np.abs(convergence.speeds - 114.7)))
    assert convergence.chosen.unstable[k] and not convergence.models[0].unstable[k]
    # the chosen model's fixed-step growth there is its adaptive growth (rtol 1e-10): measured
    # 1e-11 relative at 10 modes; 1e-8 is 1000 times that
    _, periodic = built[convergence.modes]
    adaptive = Floquet().stability(periodic, [convergence.speeds[k]]).growth_per_revolution[0]
    assert convergence.chosen.growth[k] == pytest.approx(adaptive, rel=1e-8)
    # and it is the 10-mode (and Exudyn) growth at 114.7 within the sequence's 5 % tolerance
    assert Floquet().stability(periodic, [114.7]).growth_per_revolution[0] == pytest.approx(0.8545, rel=0.05)


def test_the_paper_setting_is_checked_and_the_band_says_how_many_modes_it_needs(case1):
    _, convergence, _, paper = case1
    iv = next(iv for iv in paper.intervals if iv.lower <= 114.7 < (iv.upper or np.inf))
    assert not iv.unstable  # 2 modes, N1 = 16: a stable gap
    check = modal_check(paper, convergence)
    assert check.holds is False and check.check_modes == convergence.modes
    band = next(b for b in check.bands if b.lower <= 114.7 <= b.upper)
    assert band.change == "appears" and band.needs_modes is not None and 2 < band.needs_modes <= convergence.modes
    assert f"needs {band.needs_modes} modes" in check.describe()


def _verdicts(modes, unstable, growth):
    unstable = np.array(unstable, dtype=bool)
    return ModelVerdicts(modes, 64, np.ones(unstable.size, bool), unstable, np.array(growth, float), 0.0)


def test_a_moved_bound_agrees_and_a_new_band_does_not():
    speeds = np.arange(10.0)
    base = _verdicts(2, [0, 0, 1, 1, 1, 0, 0, 0, 0, 0], [0, 0, 0.1, 0.2, 0.1, 0, 0, 0, 0, 0])
    moved = _verdicts(4, [0, 1, 1, 1, 1, 0, 0, 0, 0, 0], [0, 0.05, 0.1, 0.2, 0.1, 0, 0, 0, 0, 0])
    new = _verdicts(4, [0, 0, 1, 1, 1, 0, 0, 1, 0, 0], [0, 0, 0.1, 0.2, 0.1, 0, 0, 0.05, 0, 0])
    tol = ConvergenceTolerance(measure=0.2)
    assert compare_models(base, moved, speeds, tol).agrees
    change = compare_models(base, new, speeds, tol)
    assert not change.agrees and change.appearing == ((7.0, 7.0),)
    # a peak growth 6 % higher is beyond the 5 % tolerance
    higher = _verdicts(4, base.unstable, base.growth * 1.06)
    assert not compare_models(base, higher, speeds, ConvergenceTolerance(growth_atol=0.0)).agrees


class _Untrackable(ModelFamily):
    def build(self, modes, coef_harmonics=None):
        if modes >= 6:
            raise ModeTrackingError(f"modes = {modes}: tracked mode returns with its sign flipped")
        return super().build(modes, coef_harmonics)


def test_modes_that_do_not_track_end_the_sequence_and_say_so(case1):
    system = case1[0]
    convergence, _ = converge_modes(_Untrackable(system), WINDOW)
    assert [m.modes for m in convergence.models] == [2, 4] and not convergence.converged
    assert convergence.modes == 4 and "6 modes cannot be used" in convergence.notes[0]
    assert "NOT converged within 4 modes" in convergence.describe()


def test_critical_speeds_default_is_converged_and_the_paper_setting_warns(capsys):
    rc, out, err = run(["critical-speeds", "case1", "--speed-range", "112:118", "--json"], capsys)
    data = json.loads(out)
    assert rc == 0 and data["model"]["chosen"] == "converged" and data["model"]["modes"] >= 4
    assert data["modal_convergence"]["converged"] is True
    assert any(r["lower_rad_s"] <= 114.7 <= r["upper_rad_s"] for r in data["unstable_ranges"])
    rc, text, err = run(["critical-speeds", "case1", "--speed-range", "112:118", "--paper"], capsys)
    assert rc == 0 and "model: 2 modes, N1 = 16 (the paper's setting, --paper)" in text
    assert "The verdicts change" in text and "needs" in text and "warning: 2 modes are not enough here" in err


def test_growth_default_and_a_given_model_that_more_modes_change(capsys):
    rc, out, _ = run(["growth", "case1", "--speeds", "114.7", "195.7", "--json"], capsys)
    data = json.loads(out)
    # Exudyn's growth there: 0.8545 and 2.798 per revolution; the sequence's tolerance is 5 %
    assert rc == 0 and data["model"]["chosen"] == "converged"
    np.testing.assert_allclose(data["growth_per_revolution"], [0.8545, 2.798], rtol=0.05)
    rc, out, err = run(["growth", "case1", "--speeds", "114.7", "195.7", "--modes", "2", "--json"], capsys)
    check = json.loads(out)["modal_check"]
    assert check["changed_speeds_rad_s"] == [114.7, 195.7] and check["stable"] == [False, False]
    # the check's model is the default's: the same growth (fixed step against adaptive, 1e-8)
    np.testing.assert_allclose(check["growth_per_revolution"], data["growth_per_revolution"], rtol=1e-8)


def test_bad_choices_are_refused(capsys):
    for argv, expected in (
        (["critical-speeds", "case1", "--paper", "--modes", "4"], "--modes 4: not used with --paper"),
        (["growth", "case1", "--speeds", "120", "--check-modes", "0"], "check-modes = 0"),
        (["growth", "case1", "--speeds", "120", "--method", "floquet-nodal", "--paper"], "--paper"),
    ):
        rc, _, err = run(argv, capsys)
        assert rc == 2 and expected in err and err.count("\n") == 1, err


def test_a_scan_over_its_time_budget_is_refused_before_it_starts(capsys):
    # The steel linkage, 10 modes over 160-260 rad/s at the default 0.05 % grid: 972 speeds,
    # estimated at about 8 s from the measured cost of a Magnus step (the whole command takes
    # about 28 s); a 1 s budget refuses it with the estimate, before any integration.
    argv = ["critical-speeds", "steel-crank-rocker", "--modes", "10", "--check-modes", "0"]
    argv += ["--speed-range", "160:260", "--max-seconds", "1"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "max-seconds = 1: the Floquet scan of up to 972 speeds with 10 modes" in err
    assert "Traceback" not in err


def test_where_the_sequence_ends_does_not_depend_on_the_clock(monkeypatch):
    # The budget counts estimated costs: a machine 1000 times slower (every clock reading 1000 s
    # after the last) ends the sequence at the same model. Before, the measured time counted, and a
    # loaded machine ended case 1's modal check at 12 modes instead of 14.
    import time

    from fem_core.stability import modal_convergence as mc

    system = ReducedSystem(load_mechanism("case1"))
    # estimates over 150-151 rad/s (compiled kernel): 2 modes 2.5e-4 s, 4 modes 2.0e-3, 6 modes
    # 6.6e-3, 8 modes 1.6e-2: a 0.01 s budget admits 2, 4 and 6 (8.8e-3 s), not 8
    settings = mc.ConvergenceSettings(budget_s=0.01, tolerance=ConvergenceTolerance(measure=0.0, growth_atol=0.0))
    quick, _ = converge_modes(ModelFamily(system), (150.0, 151.0), settings)
    clock = iter(range(0, 10**9, 1000))
    monkeypatch.setattr(time, "perf_counter", lambda: float(next(clock)))
    slow, _ = converge_modes(ModelFamily(system), (150.0, 151.0), settings)
    assert [m.modes for m in quick.models] == [m.modes for m in slow.models] == [2, 4, 6]
    assert any("over the 0.01 s budget; the sequence ends at 6" in n for n in slow.notes)


def test_a_check_that_cannot_build_more_modes_says_it_is_not_known(capsys):
    # tests/data/veering.toml: its mode 3 is 4 pi-periodic, so the check's sequence ends at the
    # given 2 modes. It said "the verdicts hold with more modes" (holds: true) while it had compared
    # 2 modes with themselves; now the answer is "not known", with a warning
    data = "tests/data/veering.toml"
    rc, out, err = run(["critical-speeds", data, "--modes", "2", "--speed-range", "150:200", "--json"], capsys)
    check = json.loads(out)["modal_check"]
    assert rc == 0 and check["holds"] is None and check["compared_modes"] == [2]
    assert "4 modes cannot be used" in " ".join(check["notes"])
    assert "whether more than 2 modes change these verdicts is not known" in err
    rc, out, err = run(["growth", data, "--modes", "2", "--speeds", "166.43", "--json"], capsys)
    assert rc == 0 and json.loads(out)["modal_check"]["holds"] is None
    assert "not known" in err
