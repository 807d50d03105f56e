"""The report run: three stages (fem_core against the paper, Exudyn frequencies, the Exudyn
growth sweep) that fill the sections, then ``report.md``, ``summary.json`` and ``report.json``."""

from __future__ import annotations

import platform
import time
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from fem_core.assembly import ReducedSystem
from fem_core.mechanism import BUILTIN_CASES, load_mechanism
from fem_core.settings import PAPER
from fem_core.stability.analysis import stability_analysis

from ..figures import PNG, FigureFormats
from ..reference import paper_tables
from ..sweep import Executor, SerialExecutor
from ..versions import installed_version
from . import plan as growth_plan
from .background import Background
from .checks import Check
from .profile import PROFILES, Profile
from .sections import SECTION_TITLES, STARTED, runs_of
from .writer import ReportWriter, dumps

#: The stages behind stage 1's progress bar (with one step per case's analysis).
STAGE1 = ("paper", "paper-fit")


@dataclass
class StageContext:
    """What a stage hands its runs besides the report: stage 1's progress bar (or stage 2's,
    which its run moves per case), the paper's tables, the sweep and its records by task key."""

    bar: object = None
    tables: dict | None = None
    sweep: growth_plan.GrowthSweep | None = None
    by_task: dict | None = None
    started: dict | None = None  # the Backgrounds of sections.STARTED, by name


@dataclass
class Report:
    """What the sections read (profile, cases, mechanisms, analyses) and fill (checks, data, the
    writer's files and Markdown)."""

    out: Path
    profile: Profile
    cases: tuple
    executor: Executor
    fresh: bool = False
    figure_formats: FigureFormats = PNG  # besides PNG, which the Markdown shows
    checks: list = field(default_factory=list)
    data: dict = field(default_factory=dict)  # report.json beside the summary: written, never read back
    #: Section 8's thresholds of every case's unstable ranges (None until it runs); section 9 reads them.
    suppression_rows: list | None = None
    #: The growth sweep of stage 3 (None until it ran): its task counts go into the summary.
    growth_sweep: growth_plan.GrowthSweep | None = None

    def __post_init__(self):
        self.writer = ReportWriter(self.out, SECTION_TITLES, self.fresh)
        self.writer.figure_formats = self.figure_formats.with_png()
        self.mechs = {name: load_mechanism(name) for name in self.cases}
        self.analyses = {}
        self._table7 = None
        self.started: dict[str, Background] = {}

    def table7(self):
        """Table 7 against case 4's analysis (:func:`compare.paper.table7_comparison`), computed
        once: section 3 shows it and the sweep's plan takes speeds from its stable gaps, in
        whichever order they ask."""
        if self._table7 is None:
            from ..paper import table7_comparison

            self._table7 = table7_comparison(self.analyses["case4"])
        return self._table7

    @property
    def files(self) -> list[str]:
        return self.writer.files

    # ------------------------------------------------------------------ summary rows
    def check(self, name, tolerance, measured, passed, section) -> None:
        """A pass / fail check."""
        self.checks.append(Check.measured_check(name, tolerance, measured, passed, section))

    def info(self, name, tolerance, measured, section) -> None:
        """A measured figure: a row that cannot fail."""
        self.checks.append(Check.info(name, tolerance, measured, section))

    def paper_difference(self, name, tolerance, measured, section) -> None:
        """An explained difference from the paper: a row that cannot fail."""
        self.checks.append(Check.paper_difference(name, tolerance, measured, section))

    # ------------------------------------------------------------------ stages
    def run_stage(self, stage: str, context: StageContext) -> None:
        """The sections' runs of ``stage`` (:data:`compare.report.sections.RUNS`), each where the
        cases it needs are in the report; ``context.bar`` (stage 1's) moves once per run."""
        for run in runs_of(stage):
            if set(run.needs) <= set(self.cases):
                run.run(self, context)
            if context.bar is not None and stage in STAGE1:
                context.bar.update(1)

    @property
    def parallel(self) -> bool:
        """Whether the executor has workers of its own (then its work runs in background threads)."""
        return not isinstance(self.executor, SerialExecutor)

    def start_independent_runs(self) -> None:
        """Start the executor's workers and :data:`~compare.report.sections.STARTED`'s work in
        background threads (with a serial executor: each at once, here)."""
        if self.parallel:
            self.executor.start()  # fork the workers now, before any other thread runs
        for name, start in STARTED:
            self.started[name] = Background(lambda stop, start=start: start(self, stop), self.parallel)

    def cancel_independent_runs(self) -> None:
        for background in self.started.values():
            background.cancel()

    def paper_tables(self, bar) -> None:
        """Stage 1, first part: the analyses, Tables 3-5 and 7, Figs. 5-7 (sections 1-4)."""
        for name in self.cases:
            self.analyses[name] = stability_analysis(ReducedSystem(self.mechs[name]), PAPER)
            bar.update(1)
        self.run_stage("paper", StageContext(bar=bar, tables=paper_tables()))

    def paper_fit_and_damping(self, bar) -> None:
        """Stage 1, second part: what the paper computed (section 7), damping survival (8)."""
        self.run_stage("paper-fit", StageContext(bar=bar))

    def start_growth_sweep(self, progress: bool) -> Background:
        """Stage 3's plan, here; its sweep in the background where the executor has workers of
        its own (started by :meth:`start_independent_runs`), so that the rest of stages 1 and 2
        run beside it."""
        sweep = growth_plan.plan_growth_sweep(self)
        return Background(lambda stop: growth_plan.run_growth_sweep(self, sweep, progress, stop), self.parallel)

    def exudyn_frequencies(self, bar) -> None:
        """Stage 2: Exudyn's frequencies against fem_core's (section 5)."""
        self.run_stage("exudyn-frequencies", StageContext(bar=bar))

    def exudyn_growth(self, sweep: growth_plan.GrowthSweep) -> None:
        """Stage 3's sections from the sweep's records: growth rates (section 5), validity (6)."""
        self.growth_sweep = sweep
        self.data.setdefault("timings_s", {})["sweep"] = sweep.wall_time_s
        self.data["sweep_tasks"] = len(sweep.items)
        self.data["sweep_tasks_reused"] = sweep.records.reused
        self.data["sweep_tasks_stale"] = sweep.records.stale
        self.run_stage("sweep", StageContext(sweep=sweep, by_task=sweep.by_task()))

    def designer(self) -> None:
        """Stage 4: for the designer (section 9): the forced response against the full model, a
        design map, the ranges that survive damping."""
        self.run_stage("designer", StageContext(started=self.started))

    # ------------------------------------------------------------------ output
    def _reuse_note(self) -> str:
        sweep = self.growth_sweep
        if sweep is None:
            return ""
        reused, total, stale = sweep.records.reused, len(sweep.items), sweep.records.stale
        note = f", {reused} of {total} sweep tasks reused from an earlier run in this folder" if reused else ""
        if stale:
            note += f", {stale} earlier records recomputed because their mechanism or settings differ"
        return note

    def _summary_markdown(self, wall_time: float) -> list[str]:
        import exudyn

        failed = [c for c in self.checks if c.passed is False]
        lines = [
            "# Flexible four-bar: validation report",
            "",
            f"Generated {datetime.now(UTC).strftime('%Y-%m-%d %H:%M UTC')} by `fourbar report "
            f"--{self.profile.name}` in {wall_time:.0f} s on {platform.machine()} ({self.executor.workers} "
            f"worker(s)){self._reuse_note()}; flexible-fourbar {installed_version()}, numpy {np.__version__}, "
            f"Exudyn {exudyn.__version__}; "
            f"cases {', '.join(self.cases)}.",
            "",
            "fem_core implements Yu & Cleghorn (2002); exudyn_models builds the same mechanisms in Exudyn with "
            "ANCF cable elements. Tables reproduce the paper where it is right and say where and why it is not.",
            "",
            "## Summary",
            "",
            f"**{sum(c.passed is True for c in self.checks)} checks pass, {len(failed)} fail; "
            f"{sum(c.passed is None for c in self.checks)} rows are measured figures or explained differences "
            "from the paper.**",
            "",
            "| check | tolerance | measured | status | section |",
            "|---|---|---|---|---|",
        ]
        for c in self.checks:
            lines.append(f"| {c.name} | {c.tolerance} | {c.measured} | {c.status} | {c.section} |")
        lines.append("")
        left_out = self.profile.left_out(self.cases)
        if left_out:
            lines += [f"`--{self.profile.name}` leaves out what the default profile computes:", ""]
            lines += [f"- {item}." for item in left_out] + [""]
        return lines

    def write(self, wall_time: float) -> Path:
        """``report.md`` (summary, sections in order, files), ``summary.json``, ``report.json``."""
        lines = self._summary_markdown(wall_time) + self.writer.sections_markdown() + self.writer.files_markdown()
        path = self.out / "report.md"
        path.write_text("\n".join(lines))
        summary = {
            "profile": self.profile.name,
            "cases": list(self.cases),
            "wall_time_s": wall_time,
            "workers": self.executor.workers,
            "checks": [{**asdict(c), "status": c.status} for c in self.checks],
            "failed": sum(c.passed is False for c in self.checks),
        }
        (self.out / "summary.json").write_text(dumps(summary))
        (self.out / "report.json").write_text(dumps({"summary": summary, **self.data}))
        return path


def run_report(
    out: Path,
    profile: str = "default",
    cases=BUILTIN_CASES,
    executor: Executor | None = None,
    fresh: bool = False,
    progress: bool = True,
    figure_formats: FigureFormats = PNG,
) -> Report:
    """Compute everything and write ``out/report.md``; returns the report (its ``checks``)."""
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    report = Report(out, PROFILES[profile], tuple(cases), executor or SerialExecutor(), fresh, figure_formats)
    timings = report.data.setdefault("timings_s", {})
    hidden = None if progress else True  # tqdm's None: shown on a terminal only, not in a log file
    try:
        report.start_independent_runs()
        # with a serial executor they ran here, at once: their time is not stage 1's
        timings["independent_runs_started"] = time.perf_counter() - t0
        _stages(report, timings, progress, hidden, t0)
    except BaseException:
        report.cancel_independent_runs()  # before the caller terminates the executor
        raise
    report.write(time.perf_counter() - t0)
    return report


def _stages(report: Report, timings: dict, progress: bool, hidden, t0: float) -> None:
    from tqdm import tqdm

    with tqdm(
        total=len(report.cases) + sum(len(runs_of(s)) for s in STAGE1),
        desc="fem_core: paper tables and figures",
        disable=hidden,
        leave=False,
    ) as bar:
        report.paper_tables(bar)
        t1 = time.perf_counter()
        sweep = report.start_growth_sweep(progress)
        timings["planning"] = time.perf_counter() - t1
        try:
            report.paper_fit_and_damping(bar)
            timings["paper_reproduction"] = (
                time.perf_counter() - t0 - timings["planning"] - timings["independent_runs_started"]
            )
            t1 = time.perf_counter()
            with tqdm(total=len(report.cases), desc="Exudyn: frequencies", disable=hidden, leave=False) as bar2:
                report.exudyn_frequencies(bar2)
            timings["exudyn_frequencies"] = time.perf_counter() - t1
            t1 = time.perf_counter()
            done = sweep.result()
        except BaseException:
            sweep.cancel()  # before the caller terminates the executor: keep no cancelled run
            raise
    timings["waiting_for_the_sweep"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    report.exudyn_growth(done)
    timings["growth_sections"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    report.designer()
    timings["designer"] = time.perf_counter() - t1
