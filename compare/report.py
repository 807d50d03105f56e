"""``fourbar report``: the paper reproduced and fem_core cross-checked against Exudyn, as a
Markdown report with its figures (PNG) and tables (CSV, JSON), headed by a table of checks.

Stages (each with a progress bar on stderr):

1. fem_core against the paper: Table 3 (both element formulations, Exudyn, ANSYS), Table 4
   (the sine column's shift shown), Fig. 5 (frequencies over the cycle, Exudyn markers), Fig. 7
   (mode shapes of case 3), Tables 5 and 7 (critical running speeds, Floquet-classified ranges,
   the discrepancy analysis of case 4), Fig. 6 (the stability chart of case 2).
2. Exudyn frequencies against fem_core's mesh-converged ones, cases 1-4 at four crank angles.
3. Exudyn growth rates (linear-stability mode) at speeds chosen from fem_core's own ranges and
   gaps, against a converged Floquet reference and the paper's 2-mode setting; Floquet curves;
   the full model's validity map. All Exudyn runs and Floquet curve chunks go through one
   executor (process pool or Dask) and are written to JSONL files as they finish, so an
   interrupted report resumes (``--fresh`` starts over).

Profiles: ``quick`` (the test suite runs it: a few Exudyn speeds per case), ``default`` and
``full`` (denser curves and more speeds, for publication figures).
"""

from __future__ import annotations

import json
import math
import platform
import time
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from exudyn_models.growth import STABLE_GROWTH, RunSettings
from exudyn_models.tasks import RECORD_FORMAT, SpeedTask, run_task, settings_fingerprint
from fem_core.assembly import ReducedSystem
from fem_core.eigen import eigen_sweep, natural_frequencies
from fem_core.mechanism import BUILTIN_CASES, Mechanism, load_mechanism
from fem_core.stability.analysis import stability_analysis

from . import crosscheck, paper, plots
from .reference import paper_tables
from .sweep import Executor, SerialExecutor, jsonable, key_text, run_sweep

GROWTH_CASES = ("case1", "case3", "case4")


@dataclass(frozen=True)
class Profile:
    """How much each stage computes."""

    name: str
    unstable_speeds: int  # Exudyn growth speeds per case inside fem_core's unstable ranges
    stable_speeds: int  # ... and in its stable gaps
    paper_gap_speeds: int  # case 4: speeds in the paper's stable gaps that fem_core finds unstable
    validity_speeds: int  # full-model speeds per case
    validity_revolutions: int
    curve_speeds: int  # Floquet curve points per case
    chart_e_steps: int
    marker_angles: int  # Exudyn frequency markers over the cycle

    def validity_settings(self) -> RunSettings:
        """The full model's run settings, one place for the sweep and the record lookup."""
        return RunSettings(
            linear_stability=False,
            revolutions=self.validity_revolutions,
            max_revolutions=self.validity_revolutions,
            transient=2,
        )


PROFILES = {
    "quick": Profile("quick", 2, 1, 0, 3, 4, 20, 26, 8),
    "default": Profile("default", 5, 3, 2, 8, 8, 48, 101, 12),
    "full": Profile("full", 8, 4, 3, 16, 12, 96, 201, 24),
}


@dataclass
class Check:
    """One line of the summary. ``passed`` None: not a pass / fail check, either a documented
    difference from the paper (``kind`` "paper") or a measured figure (``kind`` "info")."""

    name: str
    tolerance: str
    measured: str
    passed: bool | None
    section: str
    kind: str = "check"

    @property
    def status(self) -> str:
        if self.passed is None:
            return "differs from the paper (explained)" if self.kind == "paper" else "info"
        return "pass" if self.passed else "FAIL"


@dataclass
class FloquetCurveTask:
    """fem_core's converged-reference and paper-setting growth at a chunk of speeds."""

    mechanism: Mechanism
    speeds: tuple

    def key(self) -> dict:
        """Readable fields and the fingerprint of everything that determines the result (the
        whole mechanism, both Floquet settings, the record format)."""
        settings = {
            "reference": [crosscheck.REFERENCE_MODES, crosscheck.REFERENCE_COEF_HARMONICS],
            "paper_method": [2, 16],
        }
        return {
            "case": self.mechanism.name,
            "model": "floquet-curve",
            "speeds_rad_s": list(self.speeds),
            "mechanism_sha256": self.mechanism.fingerprint(),
            "settings_sha256": settings_fingerprint(settings),
            "record_format": RECORD_FORMAT,
        }


def _run_item(item) -> dict:
    if isinstance(item, FloquetCurveTask):
        from fem_core.modal import modal_model
        from fem_core.stability import Floquet

        t0 = time.perf_counter()
        ref = crosscheck.reference_growth(item.mechanism, item.speeds)
        paper_setting = modal_model(ReducedSystem(item.mechanism), 2).periodic_system(16)
        pm = Floquet().stability(paper_setting, np.asarray(item.speeds)).growth_per_revolution
        return {
            "reference": ref.growth_per_revolution.tolist(),
            "paper_method": pm.tolist(),
            "status": "ok",
            "wall_time_s": time.perf_counter() - t0,
        }
    return run_task(item)


def _item_key(item) -> dict:
    return item.key()


@dataclass
class Report:
    out: Path
    profile: Profile
    cases: tuple
    executor: Executor
    fresh: bool = False
    checks: list = field(default_factory=list)
    sections: list = field(default_factory=list)  # (title, markdown)
    data: dict = field(default_factory=dict)
    files: list = field(default_factory=list)

    # ------------------------------------------------------------------ helpers
    def path(self, name: str) -> Path:
        p = self.out / name
        self.files.append(p.name)
        return p

    def write_csv(self, name: str, header, rows) -> Path:
        import csv

        p = self.path(name)
        with open(p, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for row in rows:
                w.writerow(["" if v is None else (f"{v:.10g}" if isinstance(v, float) else v) for v in row])
        return p

    def check(self, name, tolerance, measured, passed, section, kind="check"):
        passed = None if passed is None else bool(passed)
        self.checks.append(Check(name, tolerance, measured, passed, section, kind if passed is None else "check"))

    def results_file(self, name: str) -> Path:
        p = self.out / name
        if self.fresh and p.exists() and name not in self._fresh_done:
            p.unlink()
        self._fresh_done.add(name)
        return p

    def __post_init__(self):
        self._fresh_done = set()
        self.mechs = {name: load_mechanism(name) for name in self.cases}
        self.analyses = {}

    # ------------------------------------------------------------------ stage 1
    def paper_reproduction(self, bar) -> None:
        tables = paper_tables()
        for name in self.cases:
            self.analyses[name] = stability_analysis(ReducedSystem(self.mechs[name]))
            bar.update(1)
        if "case1" in self.cases:
            self._table3(tables)
            bar.update(1)
            self._table4(tables)
            bar.update(1)
        self._fig5()
        bar.update(1)
        if "case3" in self.cases:
            self._fig7()
        bar.update(1)
        if "case2" in self.cases:
            self._table5()
            self._fig6()
        bar.update(1)
        if "case4" in self.cases:
            self._table7()
        bar.update(1)

    def _table3(self, tables) -> None:
        from exudyn_models.frequencies import exudyn_frequencies

        case1 = self.mechs["case1"]
        angles = np.radians([0.0, 90.0])
        cols = {}
        for label, mesh, element in (
            ("ours_mesh1", (1, 2, 2), "yu-cleghorn-3node"),
            ("ours_mesh2", (2, 4, 4), "yu-cleghorn-3node"),
            ("hermite_mesh1", (1, 2, 2), "hermite-2node"),
            ("hermite_mesh2", (2, 4, 4), "hermite-2node"),
            ("ours_10_10_10", (10, 10, 10), "yu-cleghorn-3node"),
        ):
            omega, _ = natural_frequencies(ReducedSystem(case1.with_mesh(mesh), element), angles, 10)
            cols[label] = omega / (2 * np.pi)
        cols["exudyn_8"] = exudyn_frequencies(case1, angles, 10, 8)
        rows, max_dev = [], {"mesh1": 0.0, "mesh2": 0.0}
        max_ansys = 0.0
        for i, key in enumerate(("phi2_deg_0", "phi2_deg_90")):
            t = tables["table3"][key]
            for m in range(10):
                p1, p2, an = t["mesh1"][m], t["mesh2"][m], t["ansys"][m]
                o1, o2 = cols["ours_mesh1"][i, m], cols["ours_mesh2"][i, m]
                max_dev["mesh1"] = max(max_dev["mesh1"], abs(o1 - p1))
                max_dev["mesh2"] = max(max_dev["mesh2"], abs(o2 - p2))
                max_ansys = max(max_ansys, abs(cols["ours_10_10_10"][i, m] / an - 1))
                rows.append(
                    [
                        int(key.split("_")[-1]),
                        m + 1,
                        p1,
                        o1,
                        p2,
                        o2,
                        cols["hermite_mesh1"][i, m],
                        cols["hermite_mesh2"][i, m],
                        an,
                        cols["ours_10_10_10"][i, m],
                        cols["exudyn_8"][i, m],
                        100 * (o2 / p2 - 1),
                        100 * (cols["hermite_mesh2"][i, m] / p2 - 1),
                        100 * (cols["ours_10_10_10"][i, m] / an - 1),
                        100 * (cols["exudyn_8"][i, m] / cols["ours_10_10_10"][i, m] - 1),
                    ]
                )
        header = [
            "phi2_deg",
            "mode",
            "paper_mesh1",
            "ours_mesh1",
            "paper_mesh2",
            "ours_mesh2",
            "hermite_mesh1",
            "hermite_mesh2",
            "ansys",
            "ours_10_10_10",
            "exudyn_8",
            "d_ours_mesh2_pct",
            "d_hermite_mesh2_pct",
            "d_ours10_ansys_pct",
            "d_exudyn_ours10_pct",
        ]
        self.write_csv("table3.csv", header, rows)
        herm = max(abs(r[12]) for r in rows)
        self.check(
            "Table 3, mesh 1 and mesh 2 (20 values each)",
            "printed digit, 0.0005 Hz",
            f"max {max(max_dev.values()):.4f} Hz",
            max(max_dev.values()) <= 0.0005 + 1e-9,
            "1",
        )
        self.check(
            "Table 3 against ANSYS (10/10/10 elements)",
            "1 % (different element)",
            f"max {100 * max_ansys:.2f} %",
            max_ansys <= 0.01,
            "1",
        )
        md = [
            "### Table 3: natural frequencies of case 1 (Hz)",
            "",
            "fem_core with the paper's element on the paper's meshes reproduces every printed value; the "
            "two-node Hermite element on the same meshes shows what the quintic element buys (up to "
            f"{herm:.1f} % at mesh 2); Exudyn (8 ANCF elements per link) is compared with fem_core on 10/10/10.",
            "",
            "| phi2 | mode | paper mesh 2 | ours mesh 2 | Hermite mesh 2 | ANSYS | ours 10/10/10 | Exudyn 8 | "
            "ours-paper % | Hermite-paper % | ours10-ANSYS % | Exudyn-ours10 % |",
            "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for r in rows:
            md.append(
                f"| {r[0]} | {r[1]} | {r[4]:.3f} | {r[5]:.3f} | {r[7]:.3f} | {r[8]:.3f} | {r[9]:.3f} | {r[10]:.3f} | "
                f"{r[11]:+.4f} | {r[12]:+.3f} | {r[13]:+.3f} | {r[14]:+.4f} |"
            )
        md += ["", "Mesh 1 columns and everything else: `table3.csv`.", ""]
        self.sections.append(("1 Natural frequencies", "\n".join(md)))

    def _table4(self, tables) -> None:
        t4 = tables["table4"]
        sweep = eigen_sweep(ReducedSystem(self.mechs["case1"]), 1024, 2)
        cos, sin = sweep.harmonics_hz(34)
        rows = []
        for m in range(33):
            row = [m]
            for j, key in enumerate(("f1", "f2")):
                row += [t4[f"{key}_cos"][m], abs(cos[m, j]), t4[f"{key}_sin"][m], abs(sin[m, j]), abs(sin[m + 1, j])]
            rows.append(row)
        header = ["order"]
        for key in ("f1", "f2"):
            header += [
                f"{key}_cos_paper",
                f"{key}_cos_ours",
                f"{key}_sin_paper",
                f"{key}_sin_ours_same_order",
                f"{key}_sin_ours_next_order",
            ]
        self.write_csv("table4.csv", header, rows)
        cos_dev = max(abs(r[1 + 5 * j] - r[2 + 5 * j]) for r in rows[1:] for j in range(2))
        mean_dev = max(abs(rows[0][1 + 5 * j] - rows[0][2 + 5 * j]) for j in range(2))
        shifted = max(abs(r[3 + 5 * j] - r[5 + 5 * j]) for r in rows[1:] for j in range(2))
        same = max(abs(r[3 + 5 * j] - r[4 + 5 * j]) for r in rows[1:] for j in range(2))
        self.check(
            "Table 4 cosine harmonics, orders 1-32",
            "0.006 Hz (printed 3 decimals)",
            f"max {cos_dev:.4f} Hz",
            cos_dev <= 0.006,
            "1",
        )
        self.check(
            "Table 4 means (order 0)", "0.03 Hz (printed to 0.1 Hz)", f"max {mean_dev:.3f} Hz", mean_dev <= 0.03, "1"
        )
        self.check(
            "Table 4 sine column = our next order (shifted by one)",
            "0.0035 Hz",
            f"max {shifted:.4f} Hz (same order: {same:.2f} Hz off)",
            shifted <= 0.0035 and same > 0.9,
            "1",
        )
        md = [
            "### Table 4: harmonics of the first two frequencies over the cycle (case 1, Hz)",
            "",
            f"The cosine column matches order by order (max {cos_dev:.4f} Hz). The printed sine column is shifted "
            f"by one order: the paper's row m is our order m + 1 (max {shifted:.4f} Hz), and our first sine "
            f"harmonics, {abs(sin[1, 0]):.3f} Hz (f1) and {abs(sin[1, 1]):.3f} Hz (f2), are missing from it.",
            "",
            "| order | f1 cos paper | f1 cos ours | f1 sin paper | f1 sin ours, same order | f1 sin ours, next order |",
            "|---:|---:|---:|---:|---:|---:|",
        ]
        for r in rows[:11]:
            md.append(f"| {r[0]} | {r[1]:.3f} | {r[2]:.3f} | {r[3]:.3f} | {r[4]:.3f} | {r[5]:.3f} |")
        md += ["", "Orders 0-32 for both frequencies: `table4.csv`.", ""]
        self._append("1 Natural frequencies", "\n".join(md))

    def _fig5(self) -> None:
        md = ["### Fig. 5 analogue: natural frequencies over the crank cycle", ""]
        for name in self.cases:
            curves = crosscheck.frequency_curves(self.mechs[name], 3, 128, self.profile.marker_angles)
            png = plots.frequencies_over_cycle(
                np.array(curves["phi2_deg"]),
                np.array(curves["fem_core_hz"]),
                self.path(f"fig5_{name}.png"),
                f"{name}: fem_core (lines, 8 elements per link) and Exudyn (markers, 8 ANCF per link)",
                markers=(np.array(curves["exudyn_phi2_deg"]), np.array(curves["exudyn_hz"]), "Exudyn"),
            )
            self.data.setdefault("frequency_curves", {})[name] = curves
            md.append(f"![{name}]({png.name})")
        md.append("")
        self._append("1 Natural frequencies", "\n".join(md))

    def _fig7(self) -> None:
        from fem_core.shapes import mode_shape_geometry

        system = ReducedSystem(self.mechs["case3"])
        omega, modes = natural_frequencies(system, [0.0], 4)
        scale = 0.15 * self.mechs["case3"].coupler.length
        shapes = [mode_shape_geometry(system, 0.0, modes[0, :, k], scale) for k in range(4)]
        png = plots.mode_shapes(
            shapes,
            omega[0] / (2 * np.pi),
            self.path("fig7_case3_modes.png"),
            "case 3, phi2 = 0: first four mode shapes (dashed: undeformed)",
        )
        md = ["### Fig. 7 analogue: mode shapes of case 3 at phi2 = 0", "", f"![mode shapes]({png.name})", ""]
        self.sections.append(("2 Mode shapes", "\n".join(md)))

    def _table5(self) -> None:
        an = self.analyses["case2"]
        t5 = paper.table5_comparison(an)
        rows = [
            [
                r["paper_rad_s"],
                r["cleghorn_rad_s"],
                r["ours_rad_s"],
                r["period"],
                r["order"],
                r["paper_link"],
                r["diff_paper_percent"],
                r["diff_cleghorn_percent"],
            ]
            for r in t5["rows"]
        ]
        self.write_csv(
            "table5.csv",
            [
                "paper_rad_s",
                "cleghorn_rad_s",
                "ours_rad_s",
                "period",
                "order",
                "paper_link",
                "d_paper_pct",
                "d_cleghorn_pct",
            ],
            rows,
        )
        self.write_json("table5.json", t5)
        self.check(
            "Table 5 (case 2), 20 critical speeds",
            "0.6 %",
            f"max {t5['max_diff_paper_percent']:.2f} %",
            t5["max_diff_paper_percent"] <= 0.6,
            "3",
        )
        self.check(
            "Table 5, Cleghorn et al.'s column",
            "0.15 %",
            f"max {t5['max_diff_cleghorn_percent']:.3f} %",
            t5["max_diff_cleghorn_percent"] <= 0.15,
            "3",
        )
        counts = {}
        for o in t5["others_in_window"]:
            counts[o["period"]] = counts.get(o["period"], 0) + 1
        md = [
            "### Table 5: critical running speeds of case 2 (rad/s)",
            "",
            f"All 20 of the paper's values are matched one to one within {t5['max_diff_paper_percent']:.2f} % "
            f"(Cleghorn et al.'s column within {t5['max_diff_cleghorn_percent']:.3f} %). All are of period 2 pi; "
            f"in the same window we find {len(t5['others_in_window'])} more critical speeds that the table does "
            f"not list ({', '.join(f'{k} of period {p}' for p, k in sorted(counts.items()))}).",
            "",
            "| paper | Cleghorn et al. | ours | period | order | link (paper) | d paper % | d Cleghorn % |",
            "|---:|---:|---:|---|---:|---|---:|---:|",
        ]
        for r in rows:
            md.append(
                f"| {r[0]:.4f} | {r[1]:.4f} | {r[2]:.5f} | {r[3]} | {r[4]} | {r[5]} | {r[6]:+.3f} | {r[7]:+.3f} |"
            )
        md += [
            "",
            "Stable and unstable bands with their bounds, bound types, orders, predominant links and "
            "multipliers, for every case: " + ", ".join(f"`critical_speeds_{c}.csv`" for c in self.cases) + ". "
            f"Checked: {an.describe_check()} (case 2; the same resolution for every case). Bands that "
            "harmonic balance cannot see (combination resonances, a complex pair of multipliers leaving the "
            "unit circle) are ranges of their own, type `combination`:",
            "",
            "| case | combination bands (rad/s, max\\|mu\\|) |",
            "|---|---|",
        ]
        for name in self.cases:
            comb = self.analyses[name].combination_ranges
            listed = ", ".join(f"{iv.lower:.3f}-{iv.upper:.3f} ({iv.max_multiplier:.4g})" for iv in comb) or "none"
            md.append(f"| {name} | {listed} |")
        md.append("")
        for name in self.cases:
            self._ranges_csv(name)
        self.sections.append(("3 Critical running speeds", "\n".join(md)))

    def _ranges_csv(self, name: str) -> None:
        an = self.analyses[name]
        rows = [
            [
                iv.order,
                iv.lower,
                iv.upper,
                iv.lower_period,
                iv.upper_period,
                iv.width,
                iv.predominant_link,
                iv.midpoint,
                iv.midpoint_multiplier,
                "unstable" if iv.unstable else "stable",
                iv.kind,
                iv.max_multiplier,
                iv.peak_speed,
            ]
            for iv in an.intervals
        ]
        self.write_csv(
            f"critical_speeds_{name}.csv",
            [
                "order",
                "lower_rad_s",
                "upper_rad_s",
                "lower_period",
                "upper_period",
                "width_rad_s",
                "predominant_link",
                "midpoint_rad_s",
                "midpoint_multiplier",
                "state",
                "type",
                "max_multiplier_scanned",
                "peak_rad_s",
            ],
            rows,
        )

    def _table7(self) -> None:
        from fem_core.stability.diagnostics import axial_force_margin, mathieu_parameters

        an = self.analyses["case4"]
        if "case2" not in self.cases:
            self._ranges_csv("case4")
        t7 = paper.table7_comparison(an)
        self.write_json("table7.json", t7)
        margin = axial_force_margin(self.mechs["case4"])
        probe = np.array([40.0, 60.0, 90.0, 120.0, 200.0])
        a, q = mathieu_parameters(an.modal, probe)
        gaps = t7["stable_gaps"]
        unstable_share = [g["fraction_unstable_ours"] for g in gaps]
        self.data["case4_paper_gaps"] = gaps
        self.check(
            "Table 7 (case 4): the paper's stable gaps",
            "reproduced?",
            "unstable fractions " + ", ".join(f"{100 * s:.0f} %" for s in unstable_share),
            None,
            "3",
            "paper",
        )
        md = [
            "### Table 7: unstable ranges of case 4, and why ours differ",
            "",
            "| order | paper lower | paper upper | our max abs(mu) at the paper's midpoint | our nearest bounds |",
            "|---:|---:|---:|---:|---|",
        ]
        for r in t7["ranges"]:
            hi = "unbounded" if r["paper_upper_rad_s"] is None else f"{r['paper_upper_rad_s']:.3f}"
            near_hi = "-" if r["our_nearest_to_upper_rad_s"] is None else f"{r['our_nearest_to_upper_rad_s']:.3f}"
            md.append(
                f"| {r['order']} | {r['paper_lower_rad_s']:.3f} | {hi} | {r['our_multiplier_at_paper_midpoint']:.4g} | "
                f"{r['our_nearest_to_lower_rad_s']:.3f} / {near_hi} |"
            )
        md += ["", "The paper's stable gaps as our Floquet analysis sees them:", ""]
        for g in gaps:
            lo, hi = g["paper_stable_gap_rad_s"]
            md.append(
                f"- {lo:.2f} to {hi:.2f} rad/s: {100 * g['fraction_unstable_ours']:.0f} % of the gap unstable, "
                f"max abs(mu) {g['max_multiplier_ours']:.4g}"
            )
        md += [
            "",
            "Why: the coupler's rigid-body axial force. Its peak compression is "
            f"{margin.peak_compression_per_w2:.5g} N s^2 times w2^2, which reaches the Euler load "
            f"({margin.euler_load:.4g} N) at w2 = {margin.euler_speed:.1f} rad/s. The one-mode Mathieu parameters "
            "of the first coupler mode (tongue near a = 1, instability for |q| > |a - 1| roughly) are "
            + ", ".join(f"a = {ai:.3g}, q = {qi:.3g} at {w:g} rad/s" for w, ai, qi in zip(probe, a, q, strict=True))
            + ": q does not fall with speed, so the tongues widen into each other instead of leaving the wide "
            "stable gaps the paper reports. The paper's gaps would need an axial force about ten times "
            "smaller. Exudyn, an independent nonlinear model, finds the same instability inside those gaps "
            "(section 5).",
            "",
        ]
        self._append("3 Critical running speeds", "\n".join(md))

    def _fig6(self) -> None:
        from fem_core.stability.chart import default_window, stability_chart

        system = self.analyses["case2"].system
        e = np.linspace(0.0, 1.0, self.profile.chart_e_steps)
        chart = stability_chart(system, default_window(system.lam), e)
        png = plots.stability_chart(
            chart, self.path("fig6_case2_chart.png"), "case 2: critical speeds against e (shaded: Floquet-unstable)"
        )
        md = ["### Fig. 6 analogue: stability chart of case 2", "", f"![chart]({png.name})", ""]
        self.sections.append(("4 Stability chart", "\n".join(md)))

    # ------------------------------------------------------------------ stage 2
    def exudyn_frequencies(self, bar) -> None:
        rows, worst8, worst8_low, worst16 = [], 0.0, 0.0, 0.0
        for name in self.cases:
            fc = crosscheck.frequency_crosscheck(self.mechs[name])
            self.data.setdefault("frequency_crosscheck", {})[name] = fc
            for i, phi in enumerate(fc["phi2_deg"]):
                for m in range(5):
                    d8 = fc["exudyn"]["8"]["relative_difference"][i][m]
                    d16 = fc["exudyn"]["16"]["relative_difference"][i][m]
                    worst8 = max(worst8, abs(d8))
                    worst16 = max(worst16, abs(d16))
                    if m < 2:
                        worst8_low = max(worst8_low, abs(d8))
                    rows.append(
                        [
                            name,
                            phi,
                            m + 1,
                            fc["fem_core_hz"][i][m],
                            fc["exudyn"]["8"]["hz"][i][m],
                            fc["exudyn"]["16"]["hz"][i][m],
                            100 * d8,
                            100 * d16,
                        ]
                    )
            bar.update(1)
        self.write_csv(
            "frequency_crosscheck.csv",
            ["case", "phi2_deg", "mode", "fem_core_hz", "exudyn_8_hz", "exudyn_16_hz", "d8_pct", "d16_pct"],
            rows,
        )
        tol = crosscheck.FREQUENCY_TOLERANCE
        self.check(
            "Exudyn (8 ANCF per link) frequencies, modes 1-2, all cases, 4 angles",
            "0.1 %",
            f"max {100 * worst8_low:.3f} %",
            worst8_low <= tol,
            "5",
        )
        self.check(
            "Exudyn (16 ANCF per link) frequencies, modes 1-5",
            "0.1 %",
            f"max {100 * worst16:.3f} %",
            worst16 <= tol,
            "5",
        )
        self.check(
            "Exudyn (8 ANCF per link) frequencies, modes 1-5: higher bending modes of one link need 16",
            "informational",
            f"max {100 * worst8:.3f} %",
            None,
            "5",
            "info",
        )
        md = [
            "### Frequencies: Exudyn against fem_core",
            "",
            "fem_core on 8 paper elements per link (converged to 1e-6) against Exudyn's constrained eigenvalues "
            "(ComputeODE2Eigenvalues with the constraints projected out), modes 1-5 at phi2 = 0, 90, 180, 270 deg. "
            f"With 8 ANCF elements per link the largest difference is {100 * worst8:.3f} %: with a stiff crank "
            "(cases 2 and 4) modes 3-5 are higher bending modes of the coupler or rocker, up to five "
            f"half-waves on one link, and need more cubic elements; with 16 the largest is {100 * worst16:.3f} %.",
            "",
            "| case | phi2 | mode | fem_core (Hz) | Exudyn 8 (Hz) | Exudyn 16 (Hz) | d8 % | d16 % |",
            "|---|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for r in rows:
            if r[1] in (0.0, 90.0):
                md.append(
                    f"| {r[0]} | {r[1]:g} | {r[2]} | {r[3]:.4f} | {r[4]:.4f} | {r[5]:.4f} | {r[6]:+.4f} | {r[7]:+.4f} |"
                )
        md += ["", "All four angles: `frequency_crosscheck.csv`.", ""]
        self.sections.append(("5 Exudyn cross-check", "\n".join(md)))

    # ------------------------------------------------------------------ stage 3
    def exudyn_growth(self, progress: bool) -> None:
        prof = self.profile
        plan = {}
        items = []
        for name in (c for c in GROWTH_CASES if c in self.cases):
            mech, an = self.mechs[name], self.analyses[name]
            w1 = float(np.mean(np.sqrt(an.modal.lam[:, 0, 0])))
            resolved = 1.02 * crosscheck.reference_min_speed(mech)  # the reference resolves speeds above it
            chosen = crosscheck.select_speeds(
                an,
                prof.unstable_speeds,
                prof.stable_speeds,
                lowest=max(w1 / 6.0, resolved),
                reference=lambda w, m=mech: crosscheck.reference_growth_where_resolved(m, w),
            )
            if name == "case4" and prof.paper_gap_speeds:
                chosen += self._paper_gap_speeds(mech, prof.paper_gap_speeds)
            chosen.sort(key=lambda s: s.speed)
            values = [s.speed for s in chosen]
            # from a quarter of the mean first natural frequency (below it the tongues are of
            # order 8 and higher, narrow and weak) to past the fastest chosen speed; the
            # reference's Floquet curve only where its integration resolves the monodromy
            lo, hi = min(w1 / 4.0, 0.8 * min(values)), 1.1 * max(values)
            curve = np.geomspace(max(lo, resolved), hi, prof.curve_speeds)
            valid = np.geomspace(lo, hi, prof.validity_speeds)
            plan[name] = {"chosen": chosen, "curve": curve, "validity": valid}
            items += [SpeedTask(mech, s.speed, RunSettings()) for s in chosen]
            items += [SpeedTask(mech, float(w), prof.validity_settings()) for w in valid]
            items += self._curve_tasks(mech, self._floquet_speeds(plan[name]))
        if "case4" in self.cases:
            items += self._damping_items()
        t_sweep = time.perf_counter()
        records = run_sweep(
            _run_item,
            items,
            _item_key,
            self.results_file("sweep.jsonl"),
            self.executor,
            progress="Exudyn runs and Floquet curves" if progress else None,
        )
        self.data.setdefault("timings_s", {})["sweep"] = time.perf_counter() - t_sweep
        self.data["sweep_tasks"] = len(items)
        self.data["sweep_tasks_reused"] = records.reused
        self.data["sweep_tasks_stale"] = records.stale
        by_task = {key_text(it.key()): rec for it, rec in zip(items, records, strict=True)}
        self._growth_sections(plan, by_task)
        if "case4" in self.cases:
            self._damping_check(by_task)

    def _paper_gap_speeds(self, mech, count):
        """Midpoints of the paper's case-4 stable gaps that fem_core's reference finds unstable."""
        out = []
        for g in self.data.get("case4_paper_gaps", []):
            lo, hi = g["paper_stable_gap_rad_s"]
            mid = 0.5 * (lo + hi)
            if g["fraction_unstable_ours"] > 0.5 and len(out) < count:
                out.append(crosscheck.SelectedSpeed(mid, "paper's stable gap", lo, hi, 0, g["max_multiplier_ours"]))
        return out

    DAMPING_SPEED, DAMPING_BETA = 120.0, 2e-4

    def _damping_items(self):
        mech = self.mechs["case4"]
        short = RunSettings(revolutions=6, max_revolutions=6)
        return [
            SpeedTask(mech, self.DAMPING_SPEED, short, check_convergence=False),
            SpeedTask(
                mech,
                self.DAMPING_SPEED,
                RunSettings(revolutions=6, max_revolutions=6, damping=self.DAMPING_BETA),
                check_convergence=False,
            ),
        ]

    def _damping_check(self, by_task) -> None:
        a, b = self._damping_items()
        ra = by_task[key_text(a.key())]
        rb = by_task[key_text(b.key())]
        ref0 = crosscheck.reference_growth(self.mechs["case4"], [self.DAMPING_SPEED])
        ref1 = crosscheck.reference_growth(self.mechs["case4"], [self.DAMPING_SPEED], self.DAMPING_BETA)
        drop_fem = float(ref0.growth_per_revolution[0] - ref1.growth_per_revolution[0])
        ga, gb = ra.get("growth_per_revolution"), rb.get("growth_per_revolution")
        drop_exu = (ga - gb) if ga is not None and gb is not None else float("nan")
        rel = drop_exu / drop_fem - 1 if drop_fem else float("nan")
        self.check(
            f"Material damping beta = {self.DAMPING_BETA:g} s, case 4 at {self.DAMPING_SPEED:g} rad/s: "
            "drop in growth, Exudyn against Floquet",
            "3 %",
            f"{drop_exu:.4f} vs {drop_fem:.4f} per rev ({100 * rel:+.2f} %)",
            abs(rel) <= 0.03,
            "5",
        )

    def _growth_sections(self, plan, by_task) -> None:
        tol = crosscheck.GROWTH_TOLERANCE
        all_rows, md = [], []
        n_agree = n_total = n_conv = 0
        marginal = []  # (case, speed, reference growth, Exudyn growth)
        worst_rel, worst_case = 0.0, ""
        straight_defl, axial_dev = 0.0, 0.0
        validity_rows = []
        key = lambda it: key_text(it.key())  # noqa: E731
        for name, p in plan.items():
            mech = self.mechs[name]
            an = self.analyses[name]
            reference, paper_method = {}, {}
            for t in self._curve_tasks(mech, self._floquet_speeds(p)):
                rec = by_task[key(t)]
                nan = [float("nan")] * len(t.speeds)
                reference.update(zip(t.speeds, rec.get("reference") or nan, strict=True))
                paper_method.update(zip(t.speeds, rec.get("paper_method") or nan, strict=True))
            ref_curve = [reference[float(w)] for w in p["curve"]]
            pm_curve = [paper_method[float(w)] for w in p["curve"]]
            ref_at = [reference[s.speed] for s in p["chosen"]]
            pm_at = [paper_method[s.speed] for s in p["chosen"]]
            points, rows = [], []
            for sel, g_ref, g_pm in zip(p["chosen"], ref_at, pm_at, strict=True):
                rec = by_task[key(SpeedTask(mech, sel.speed, RunSettings()))]
                c = crosscheck.compare_growth(sel, rec, float(g_ref), float(g_pm))
                n_total += 1
                n_agree += c.verdict_check == "agree"
                n_conv += c.exudyn_converged
                if c.verdict_check == "marginal":
                    marginal.append((name, c.speed, c.reference_growth, c.exudyn_growth))
                rel = c.relative_difference
                if rel is not None and abs(rel) > abs(worst_rel):
                    worst_rel, worst_case = rel, f"{name} at {c.speed:.1f} rad/s"
                if c.reference_verdict == "stable" and c.exudyn_verdict == "stable":
                    straight_defl = max(straight_defl, float(rec.get("peak_deflection_ratio") or 0.0))
                    axial_dev = max(axial_dev, float(rec.get("axial_force_deviation") or 0.0))
                points.append((c.speed, c.exudyn_growth, c.exudyn_spread))
                row = [
                    name,
                    c.speed,
                    c.kind,
                    c.paper_method_growth,
                    c.reference_growth,
                    c.exudyn_growth,
                    c.exudyn_uncertainty,
                    c.exudyn_spread,
                    c.exudyn_verdict,
                    c.reference_verdict,
                    c.verdict_check,
                    c.exudyn_converged,
                    None if rel is None else 100 * rel,
                    c.peak_deflection,
                    c.status,
                    c.wall_time,
                ]
                rows.append(row)
            all_rows += rows
            vpoints = []
            for w in p["validity"]:
                rec = by_task[key(SpeedTask(mech, float(w), self.profile.validity_settings()))]
                vpoints.append(
                    (
                        float(w),
                        _nan(rec.get("peak_deflection_ratio")),
                        _nan(rec.get("peak_compression_ratio")),
                        _state_code(rec),
                    )
                )
                validity_rows.append(
                    [
                        name,
                        float(w),
                        rec.get("peak_deflection_m"),
                        rec.get("peak_deflection_ratio"),
                        rec.get("peak_compression_ratio"),
                        rec.get("bounded"),
                        rec.get("small"),
                        rec.get("growth_per_revolution"),
                        rec.get("status"),
                    ]
                )
            ranges = [(iv.lower, iv.upper) for iv in an.unstable_ranges]
            png = plots.growth_and_validity(
                {
                    "speeds": list(p["curve"]),
                    "reference": ref_curve,
                    "paper_method": pm_curve,
                    "ranges": ranges,
                    "exudyn": points,
                    "validity": vpoints,
                    "reference_label": f"fem_core Floquet, {crosscheck.REFERENCE_MODES} modes, "
                    f"N1 = {crosscheck.REFERENCE_COEF_HARMONICS}",
                },
                self.path(f"growth_{name}.png"),
                f"{name}: growth of small disturbances, fem_core and Exudyn",
            )
            md += [
                f"#### {name}",
                "",
                f"![{name}]({png.name})",
                "",
                "| speed (rad/s) | chosen from | fem_core 2 modes | fem_core reference | Exudyn | Exudyn spread | "
                "verdict Exudyn / reference | difference | converged |",
                "|---:|---|---:|---:|---:|---:|---|---:|---|",
            ]
            for r in rows:
                diff = "-" if r[12] is None else f"{r[12]:+.1f} %"
                mark = " (marginal)" if r[10] == "marginal" else ""
                md.append(
                    f"| {r[1]:.1f} | {r[2]} | {r[3]:.4f} | {r[4]:.4f} | {_fmt(r[5])} | {_fmt(r[7])} | "
                    f"{r[8]} / {r[9]}{mark} | {diff} | {r[11]} |"
                )
            md.append("")
        if marginal:
            listed = "; ".join(
                f"{c} at {w:.1f} rad/s (reference {gr:.4f}, Exudyn {_fmt(ge)})" for c, w, gr, ge in marginal
            )
            md += [
                f"Marginal: {listed}. The reference grows by less than {crosscheck.VERDICT_MARGIN:.3f} per "
                f"revolution more (or less) than the stability threshold {STABLE_GROWTH:g}: a weak tongue, "
                "where three standard errors of an Exudyn run and generalized-alpha's numerical damping of "
                "the higher modes involved are as large as the growth itself. Such verdicts are shown but "
                "not counted.",
                "",
            ]
        self.write_csv(
            "growth_crosscheck.csv",
            [
                "case",
                "speed_rad_s",
                "chosen_from",
                "fem_core_paper_setting",
                "fem_core_reference",
                "exudyn",
                "exudyn_uncertainty",
                "exudyn_spread",
                "exudyn_verdict",
                "reference_verdict",
                "verdict_check",
                "converged",
                "difference_pct",
                "peak_deflection_m",
                "status",
                "wall_time_s",
            ],
            all_rows,
        )
        self.write_csv(
            "validity.csv",
            [
                "case",
                "speed_rad_s",
                "peak_deflection_m",
                "peak_deflection_ratio",
                "peak_compression_ratio",
                "bounded",
                "small",
                "growth_per_revolution",
                "status",
            ],
            validity_rows,
        )
        self.data["growth_crosscheck"] = all_rows
        self.data["validity"] = validity_rows
        if not n_total:
            return
        n_compared = n_total - len(marginal)
        note = f" (+ {len(marginal)} marginal: " + ", ".join(f"{c} at {w:.1f}" for c, w, _, _ in marginal) + ")"
        self.check(
            "Exudyn growth: same stable / unstable verdict as fem_core's reference",
            f"every speed whose reference growth is {crosscheck.VERDICT_MARGIN:g} per rev or more from the threshold",
            f"{n_agree} of {n_compared}" + (note if marginal else ""),
            n_agree == n_compared,
            "5",
        )
        self.check(
            "Exudyn growth per revolution where max|mu| > 1.1",
            f"{100 * tol:.0f} %",
            f"max {100 * abs(worst_rel):.1f} % ({worst_case})" if worst_case else "none resolved",
            abs(worst_rel) <= tol,
            "5",
        )
        self.check(
            "Exudyn growth converged (step halving, perturbation x 100)",
            "5 % or 0.01 per rev",
            f"{n_conv} of {n_total}",
            n_conv == n_total,
            "5",
        )
        self.check(
            "Linear-stability mode keeps the nominal straight at stable speeds",
            "1e-4 of the link length",
            f"max {straight_defl:.2e}",
            straight_defl <= 1e-4,
            "5",
        )
        self.check(
            "Exudyn axial force follows the rigid-body analysis (stable speeds)",
            "5 %",
            f"max {100 * axial_dev:.2f} %",
            axial_dev <= 0.05,
            "5",
        )
        small = sum(1 for r in validity_rows if r[6])
        bounded = sum(1 for r in validity_rows if r[5])
        failed = sum(1 for r in validity_rows if r[8] != "ok" or r[5] is None)
        self.check(
            "Full model: speeds with bounded motion below 1 % deflection (validity map)",
            "informational",
            f"{small} of {len(validity_rows)} ({bounded} bounded, {failed} solver failures without a verdict)",
            None,
            "6",
            "info",
        )
        intro = [
            "### Growth rates: Exudyn's linear-stability mode against fem_core's Floquet multipliers",
            "",
            "Speeds are the midpoints of the widest unstable ranges (midpoint multiplier above 1.1) and stable "
            "gaps of fem_core's paper-setting analysis (2 modes, N1 = 16), plus for case 4 the midpoints of the "
            "paper's stable gaps. The reference is fem_core's modal Floquet method with "
            f"{crosscheck.REFERENCE_MODES} modes and {crosscheck.REFERENCE_COEF_HARMONICS} coefficient harmonics, "
            "since Exudyn integrates every mode: where the paper's 2-mode setting and the reference differ, "
            "modal truncation is the reason, and Exudyn sides with the reference. Exudyn: 8 ANCF elements per "
            "link, generalized-alpha (spectral radius 0.95), Benettin renormalisation; its spread is what "
            "halving the step and a 100 times larger perturbation move the figure by.",
            "",
        ]
        self._append("5 Exudyn cross-check", "\n".join(intro + md))
        vmd = [
            "The full Exudyn model (no cancellation loads), ramped up from rest over three revolutions and "
            "settled for two, at evenly spaced speeds (lower panels of the figures above): peak bending "
            "deflection over link length, peak axial compression over the Euler load, and whether the motion "
            "stayed bounded. Where the deflection reaches a percent of a link's length, or the solver fails as "
            "the deflection runs away, the linear stability prediction is outside its range: near the wide "
            "resonances these mechanisms deflect by centimetres.",
            "",
            "| case | speed (rad/s) | peak deflection (mm) | deflection / L | compression / Euler | state | status |",
            "|---|---:|---:|---:|---:|---|---|",
        ]
        for r in validity_rows:
            vmd.append(
                f"| {r[0]} | {r[1]:.1f} | {1e3 * _nan(r[2]):.3g} | {_nan(r[3]):.4f} | {_nan(r[4]):.3g} | "
                f"{_validity_state(r[5], r[8])} | {r[8]} |"
            )
        vmd.append("")
        self.sections.append(("6 Validity of the linear theory (full model)", "\n".join(vmd)))

    @staticmethod
    def _floquet_speeds(plan_entry) -> np.ndarray:
        """The Floquet curve's speeds and the Exudyn speeds, in one sorted array."""
        speeds = [float(w) for w in plan_entry["curve"]] + [s.speed for s in plan_entry["chosen"]]
        return np.array(sorted(set(speeds)))

    def _curve_tasks(self, mech, curve):
        # four chunks per case: enough to keep the workers busy, few model rebuilds
        chunk = max(1, int(math.ceil(curve.size / 4)))
        return [
            FloquetCurveTask(mech, tuple(float(w) for w in curve[i : i + chunk])) for i in range(0, curve.size, chunk)
        ]

    # ------------------------------------------------------------------ output
    def _append(self, title: str, text: str) -> None:
        for i, (t, body) in enumerate(self.sections):
            if t == title:
                self.sections[i] = (t, body + "\n" + text)
                return
        self.sections.append((title, text))

    def write_json(self, name: str, obj) -> Path:
        p = self.path(name)
        p.write_text(json.dumps(jsonable(obj), indent=1))
        return p

    def _reuse_note(self) -> str:
        reused, total = self.data.get("sweep_tasks_reused", 0), self.data.get("sweep_tasks", 0)
        stale = self.data.get("sweep_tasks_stale", 0)
        note = f", {reused} of {total} sweep tasks reused from an earlier run in this folder" if reused else ""
        if stale:
            note += f", {stale} earlier records recomputed because their mechanism or settings differ"
        return note

    def write(self, wall_time: float) -> Path:
        import exudyn

        failed = [c for c in self.checks if c.passed is False]
        lines = [
            "# Flexible four-bar: validation report",
            "",
            f"Generated {datetime.now(UTC).strftime('%Y-%m-%d %H:%M UTC')} by `fourbar report "
            f"--{self.profile.name}` in {wall_time:.0f} s on {platform.machine()} ({self.executor.workers} "
            f"worker(s)){self._reuse_note()}; numpy {np.__version__}, Exudyn {exudyn.__version__}; "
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
        order = sorted(self.sections, key=lambda s: s[0])
        for title, body in order:
            lines += [f"## {title}", "", body, ""]
        lines += ["## Files", "", ", ".join(f"`{f}`" for f in sorted(set(self.files))), ""]
        path = self.out / "report.md"
        path.write_text("\n".join(lines))
        summary = {
            "profile": self.profile.name,
            "cases": list(self.cases),
            "wall_time_s": wall_time,
            "workers": self.executor.workers,
            "checks": [{**asdict(c), "status": c.status} for c in self.checks],
            "failed": len(failed),
        }
        (self.out / "summary.json").write_text(json.dumps(jsonable(summary), indent=1))
        (self.out / "report.json").write_text(json.dumps(jsonable({"summary": summary, **self.data}), indent=1))
        return path


def run_report(
    out: Path,
    profile: str = "default",
    cases=BUILTIN_CASES,
    executor: Executor | None = None,
    fresh: bool = False,
    progress: bool = True,
) -> Report:
    """Compute everything and write ``out/report.md``; returns the report (its ``checks``)."""
    from tqdm import tqdm

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    report = Report(out, PROFILES[profile], tuple(cases), executor or SerialExecutor(), fresh)
    timings = report.data.setdefault("timings_s", {})
    with tqdm(
        total=len(report.cases) + 6, desc="fem_core: paper tables and figures", disable=not progress, leave=False
    ) as bar:
        report.paper_reproduction(bar)
    timings["paper_reproduction"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    with tqdm(total=len(report.cases), desc="Exudyn: frequencies", disable=not progress, leave=False) as bar:
        report.exudyn_frequencies(bar)
    timings["exudyn_frequencies"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    report.exudyn_growth(progress)
    timings["sweep_and_growth_sections"] = time.perf_counter() - t1
    report.write(time.perf_counter() - t0)
    return report


def _validity_state(bounded, status) -> str:
    if status != "ok" or bounded is None:
        return "failed (no verdict)"
    return "bounded" if bounded else "unbounded"


def _state_code(record: dict) -> float:
    """1 bounded, 0 unbounded, NaN for a run that failed (no physical verdict)."""
    if record.get("status") != "ok" or record.get("bounded") is None:
        return float("nan")
    return float(bool(record["bounded"]))


def _nan(value) -> float:
    return float("nan") if value is None else float(value)


def _fmt(value, spec: str = ".4f") -> str:
    return "-" if value is None or (isinstance(value, float) and not math.isfinite(value)) else format(value, spec)
