"""Section 3: critical running speeds. Table 5 (case 2), every case's Floquet-classified bands
(``critical_speeds_<case>.csv``) and Table 7 (case 4) with the analysis of why ours differ."""

from __future__ import annotations

import numpy as np

from ... import paper
from ..rows import CriticalSpeedRow, Table5Row

NUMBER = "3"
TITLE = "3 Critical running speeds"

#: speeds (rad/s) at which Table 7's discussion quotes the one-mode Mathieu parameters
MATHIEU_PROBE_SPEEDS = (40.0, 60.0, 90.0, 120.0, 200.0)


def _table5_markdown(report, t5, rows, an) -> list[str]:
    counts = {}
    for o in t5.others_in_window:
        counts[o.period] = counts.get(o.period, 0) + 1
    md = [
        "### Table 5: critical running speeds of case 2 (rad/s)",
        "",
        f"All 20 of the paper's values are matched one to one within {t5.max_diff_paper_percent:.2f} % "
        f"(Cleghorn et al.'s column within {t5.max_diff_cleghorn_percent:.3f} %). All are of period 2 pi; "
        f"in the same window we find {len(t5.others_in_window)} more critical speeds that the table does "
        f"not list ({', '.join(f'{k} of period {p}' for p, k in sorted(counts.items()))}).",
        "",
        "| paper | Cleghorn et al. | ours | period | order | link (paper) | d paper % | d Cleghorn % |",
        "|---:|---:|---:|---|---:|---|---:|---:|",
    ]
    for r in rows:
        md.append(
            f"| {r.paper_rad_s:.4f} | {r.cleghorn_rad_s:.4f} | {r.ours_rad_s:.5f} | {r.period} | {r.order} | "
            f"{r.paper_link} | {r.d_paper_pct:+.3f} | {r.d_cleghorn_pct:+.3f} |"
        )
    md += [
        "",
        "Stable and unstable bands with their bounds, bound types, orders, predominant links and "
        "multipliers, for every case: " + ", ".join(f"`critical_speeds_{c}.csv`" for c in report.cases) + ". "
        f"Checked: {an.describe_check()} (case 2; the same resolution for every case). Bands that "
        "harmonic balance cannot see (combination resonances, a complex pair of multipliers leaving the "
        "unit circle) are ranges of their own, type `combination`:",
        "",
        "| case | combination bands (rad/s, max\\|mu\\|) |",
        "|---|---|",
    ]
    for name in report.cases:
        comb = report.analyses[name].combination_ranges
        listed = ", ".join(f"{iv.lower:.3f}-{iv.upper:.3f} ({iv.max_multiplier:.4g})" for iv in comb) or "none"
        md.append(f"| {name} | {listed} |")
    md.append("")
    return md


def table5(report) -> None:
    an = report.analyses["case2"]
    t5 = paper.table5_comparison(an)
    rows = [
        Table5Row(
            paper_rad_s=r.paper_rad_s,
            cleghorn_rad_s=r.cleghorn_rad_s,
            ours_rad_s=r.ours_rad_s,
            period=r.period,
            order=r.order,
            paper_link=r.paper_link,
            d_paper_pct=r.diff_paper_percent,
            d_cleghorn_pct=r.diff_cleghorn_percent,
        )
        for r in t5.rows
    ]
    report.writer.write_csv("table5.csv", Table5Row, rows)
    report.writer.write_json("table5.json", t5.as_dict())
    report.check(
        "Table 5 (case 2), 20 critical speeds",
        "0.6 %",
        f"max {t5.max_diff_paper_percent:.2f} %",
        t5.max_diff_paper_percent <= 0.6,
        NUMBER,
    )
    report.check(
        "Table 5, Cleghorn et al.'s column",
        "0.15 %",
        f"max {t5.max_diff_cleghorn_percent:.3f} %",
        t5.max_diff_cleghorn_percent <= 0.15,
        NUMBER,
    )
    md = _table5_markdown(report, t5, rows, an)
    for name in report.cases:
        ranges_csv(report, name)
    report.writer.add(TITLE, "\n".join(md))


def ranges_csv(report, name: str) -> None:
    """``critical_speeds_<name>.csv``: every stable and unstable band of the case."""
    rows = [
        CriticalSpeedRow(
            order=iv.order,
            lower_rad_s=iv.lower,
            upper_rad_s=iv.upper,
            lower_period=iv.lower_period,
            upper_period=iv.upper_period,
            width_rad_s=iv.width,
            predominant_link=iv.predominant_link,
            midpoint_rad_s=iv.midpoint,
            midpoint_multiplier=iv.midpoint_multiplier,
            state="unstable" if iv.unstable else "stable",
            type=iv.kind,
            max_multiplier_scanned=iv.max_multiplier,
            peak_speed_rad_s=iv.peak_speed,
        )
        for iv in report.analyses[name].intervals
    ]
    report.writer.write_csv(f"critical_speeds_{name}.csv", CriticalSpeedRow, rows)


def _table7_markdown(t7, margin, a, q) -> list[str]:
    md = [
        "### Table 7: unstable ranges of case 4, and why ours differ",
        "",
        "| order | paper lower | paper upper | our max abs(mu) at the paper's midpoint | our nearest bounds |",
        "|---:|---:|---:|---:|---|",
    ]
    for r in t7.ranges:
        hi = "unbounded" if r.paper_upper_rad_s is None else f"{r.paper_upper_rad_s:.3f}"
        near_hi = "-" if r.our_nearest_to_upper_rad_s is None else f"{r.our_nearest_to_upper_rad_s:.3f}"
        md.append(
            f"| {r.order} | {r.paper_lower_rad_s:.3f} | {hi} | {r.our_multiplier_at_paper_midpoint:.4g} | "
            f"{r.our_nearest_to_lower_rad_s:.3f} / {near_hi} |"
        )
    md += ["", "The paper's stable gaps as our Floquet analysis sees them:", ""]
    for g in t7.stable_gaps:
        lo, hi = g.paper_stable_gap_rad_s
        md.append(
            f"- {lo:.2f} to {hi:.2f} rad/s: {100 * g.fraction_unstable_ours:.0f} % of the gap unstable, "
            f"max abs(mu) {g.max_multiplier_ours:.4g}"
        )
    probe = MATHIEU_PROBE_SPEEDS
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
    return md


def table7(report) -> None:
    from fem_core.stability.diagnostics import axial_force_margin, mathieu_parameters

    an = report.analyses["case4"]
    if "case2" not in report.cases:
        ranges_csv(report, "case4")
    t7 = report.table7()
    report.writer.write_json("table7.json", t7.as_dict())
    margin = axial_force_margin(report.mechs["case4"])
    a, q = mathieu_parameters(an.modal, np.array(MATHIEU_PROBE_SPEEDS))
    report.paper_difference(
        "Table 7 (case 4): the paper's stable gaps",
        "reproduced?",
        "unstable fractions " + ", ".join(f"{100 * g.fraction_unstable_ours:.0f} %" for g in t7.stable_gaps),
        NUMBER,
    )
    report.writer.add(TITLE, "\n".join(_table7_markdown(t7, margin, a, q)))
