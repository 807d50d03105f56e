"""How the report chooses its Exudyn cross-check speeds from fem_core's own analysis."""

from types import SimpleNamespace

from compare.crosscheck import select_speeds
from fem_core.stability.analysis import SpeedInterval


def test_the_cross_check_asks_the_reference_only_until_enough_gaps_are_verified():
    # Six stable gaps, widest first: the reference calls the widest unstable (a weak tongue of a
    # higher mode), the next two stable. Asking gap by gap must stop after three questions and pick
    # the gaps that asking about all six picked.
    def gap(lo, hi):
        return SpeedInterval(lo, hi, "2pi", "2pi", 2, "coupler", None, 0.5 * (lo + hi), 1.0)

    gaps = [gap(100.0, 100.0 + w) for w in (9.0, 8.0, 7.0, 6.0, 5.0, 4.0)]
    analysis = SimpleNamespace(unstable_ranges=[], stable_gaps=gaps)
    asked = []

    def reference(speeds):
        asked.extend(speeds)
        return [0.08 if abs(w - 104.5) < 1e-9 else 0.0 for w in speeds]

    chosen = select_speeds(analysis, n_unstable=0, n_stable=2, lowest=0.0, reference=reference)
    assert asked == [104.5, 104.0, 103.5]
    assert [s.speed for s in chosen] == [103.5, 104.0]
