"""The report's sections, one module each: :data:`SECTIONS` in the order the report prints
them, :data:`RUNS` what each computes and in which stage. Each module has ``NUMBER`` (what its
checks cite) and ``TITLE`` (its heading). A new section is its module and its lines here."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from . import (
    chart,
    critical_speeds,
    damping,
    designer,
    exudyn_crosscheck,
    frequencies,
    mode_shapes,
    paper_computed,
    thick_links,
    validity,
)

#: the report's sections in print order (not sorted by title: this tuple is the order)
SECTIONS = (
    frequencies,
    mode_shapes,
    critical_speeds,
    chart,
    exudyn_crosscheck,
    validity,
    paper_computed,
    damping,
    designer,
    thick_links,
)
SECTION_TITLES = tuple(s.TITLE for s in SECTIONS)

#: The report's stages, in the order they run (compare/report/core.py): the paper's tables (after
#: the analyses), the paper fit and damping (beside the background sweep), Exudyn's frequencies,
#: the sections read from the sweep's records, the designer's.
STAGES = ("paper", "paper-fit", "exudyn-frequencies", "sweep", "designer")


@dataclass(frozen=True)
class Run:
    """One piece of a section: its stage, what it does (``run(report, context)``, the context a
    :class:`compare.report.core.StageContext`), and the cases it needs in the report."""

    stage: str
    run: Callable
    needs: tuple = ()


#: What runs when, in run order within each stage (the checks table keeps this order).
RUNS = (
    Run("paper", lambda report, ctx: frequencies.table3(report, ctx.tables), ("case1",)),
    Run("paper", lambda report, ctx: frequencies.table4(report, ctx.tables), ("case1",)),
    Run("paper", lambda report, ctx: frequencies.fig5(report)),
    Run("paper", lambda report, ctx: mode_shapes.fig7(report), ("case3",)),
    Run("paper", lambda report, ctx: critical_speeds.table5(report), ("case2",)),
    Run("paper", lambda report, ctx: chart.fig6(report), ("case2",)),
    Run("paper", lambda report, ctx: critical_speeds.table7(report), ("case4",)),
    Run("paper-fit", lambda report, ctx: paper_computed.what_the_paper_computed(report), ("case2", "case3", "case4")),
    Run("paper-fit", lambda report, ctx: damping.survival(report)),
    Run("exudyn-frequencies", lambda report, ctx: exudyn_crosscheck.frequencies(report, ctx.bar)),
    Run("exudyn-frequencies", lambda report, ctx: thick_links.comparison(report)),
    Run("sweep", lambda report, ctx: exudyn_crosscheck.growth(report, ctx.sweep.plan, ctx.by_task)),
    Run("sweep", lambda report, ctx: exudyn_crosscheck.damping_check(report, ctx.by_task), ("case4",)),
    Run(
        "designer",
        lambda report, ctx: designer.forced_response_check(
            report, ctx.started["forced-response"], ctx.started["forced-response-fem-core"]
        ),
    ),
    Run("designer", lambda report, ctx: designer.design_map(report, ctx.started["design-map"])),
    Run("designer", lambda report, ctx: designer.surviving_ranges(report)),
)
assert all(r.stage in STAGES for r in RUNS)


#: Work that needs nothing of the stages, started on the report's executor before stage 1 (in
#: this order; each ``start(report, stop)`` in a background thread), so that its runs fill the
#: cores while stage 1 computes in this process; the runs above read it by name.
STARTED = (
    ("forced-response-fem-core", designer.response_models),
    ("forced-response", designer.response_runs),
    ("design-map", designer.map_runs),
)


def runs_of(stage: str) -> tuple:
    """The runs of ``stage``, in order."""
    return tuple(r for r in RUNS if r.stage == stage)
