"""Section 7: what the paper computed. The force-analysis-scale fit of Table 7, Tables 5 and 7 at
S = 1 and at the fitted S, the case-3 prediction, Smith & Maunder's column and the Euler speeds
(docs/formulation.md section 20)."""

from __future__ import annotations

import numpy as np

from ...paper_fit import STANDARD_GRAVITY
from ...paper_study import EXPERIMENT_RPM, RPM, paper_fit
from ..rows import Case3PredictionRow, Table7FitRow

NUMBER = "7"
TITLE = "7 What the paper computed"


def _span(lo, hi, spec=".3f") -> str:
    if lo is None:
        return "-"
    return f"{lo:{spec}} - " + ("unbounded" if hi is None else f"{hi:{spec}}")


def _fit_rows(result, rule: str) -> list[Table7FitRow]:
    fitted, physical = result.fits[rule].match.rows(), result.physical[rule].rows()
    rows = []
    for f, p in zip(fitted, physical, strict=True):
        of, op = f["ours"] or {}, p["ours"] or {}
        rows.append(
            Table7FitRow(
                rule=rule,
                paper_order=f["paper_order"],
                paper_lower_rad_s=f["paper_lower_rad_s"],
                paper_upper_rad_s=f["paper_upper_rad_s"],
                ours_s1_lower_rad_s=op.get("lower_rad_s"),
                ours_s1_upper_rad_s=op.get("upper_rad_s"),
                ours_fit_lower_rad_s=of.get("lower_rad_s"),
                ours_fit_upper_rad_s=of.get("upper_rad_s"),
                ours_fit_period=of.get("lower_period"),
                ours_fit_order=of.get("lower_order"),
                fit_lower_residual_pct=f["lower_residual_percent"],
                fit_upper_residual_pct=f["upper_residual_percent"],
            )
        )
    return rows


def _fit_markdown(result) -> list[str]:
    md = [
        "### The force-analysis scale fitted to Table 7",
        "",
        "Hypothesis: the rigid-body force analysis entered the paper's equations g times too small. "
        "`--force-analysis-scale S` (a research knob, not the physics) scales only its two products in "
        "the axial force N(x), the joint force P_o at the link's first node and the axial-acceleration term "
        "rho A a_ox x; the centrifugal part of N(x), the mass and the gyroscopic terms stay as derived "
        "(`--axial-force-scale` scales all of N(x), so no value of it reproduces the paper's unbounded range). "
        "Fitted to Table 7's eleven bounds with the paper's settings (case 4, 2 modes, N_FFT 1024, N1 16, "
        "N2 33), least squares in log speed; interval: the 95 % profile interval "
        "RSS(S) <= RSS_min (1 + F(1, 10) / 10). Two rules form ranges from the critical speeds: the paper's "
        "(the critical speeds of each period, in turn, pair up into unstable ranges) and ours (Floquet at "
        "every interval's midpoint, neighbouring unstable intervals merged).",
        "",
        f"| rule | S | 95 % interval | 1/g = {1 / STANDARD_GRAVITY:.4f} | rms residual | separate scales "
        "P_o, a_ox | F-test S_P = S_a |",
        "|---|---:|---|---|---:|---|---|",
    ]
    for rule, fit in result.fits.items():
        two = result.two_scale.get(rule)
        edge = fit.interval_at_grid_edge
        lo = f"<= {fit.interval[0]:.4f}" if edge[0] else f"{fit.interval[0]:.4f}"
        hi = f">= {fit.interval[1]:.4f}" if edge[1] else f"{fit.interval[1]:.4f}"
        rms = 100.0 * np.sqrt(fit.rss / fit.match.residuals.size)
        sep = "-" if two is None else f"{two.joint_force_scale:.4f}, {two.acceleration_scale:.4f}"
        ftest = "-" if two is None else f"F = {two.f_statistic:.3g}, p = {two.p_value:.2g}"
        inside = "inside" if fit.contains_one_over_g else "outside"
        md.append(f"| {rule} | {fit.scale:.4f} | {lo} to {hi} | {inside} | {rms:.2f} % | {sep} | {ftest} |")
    md += [
        "",
        "The residual is piecewise smooth in S (the assignment of our ranges to the table's rows can switch), "
        "so the interval is that of a jagged profile: read it as a range of plausible S, not a Gaussian error.",
        "",
    ]
    return md


def _table7_markdown(result) -> list[str]:
    md = [
        "### Table 7 at S = 1 and at the fitted S (the paper's rule)",
        "",
        "| paper's order | paper (rad/s) | ours, S = 1 | ours, fitted S | type, our order | residual lower / upper % |",
        "|---:|---|---|---|---|---|",
    ]
    for r in _fit_rows(result, "paper"):
        up = "-" if r.fit_upper_residual_pct is None else f"{r.fit_upper_residual_pct:+.2f}"
        md.append(
            f"| {r.paper_order} | {_span(r.paper_lower_rad_s, r.paper_upper_rad_s)} | "
            f"{_span(r.ours_s1_lower_rad_s, r.ours_s1_upper_rad_s)} | "
            f"{_span(r.ours_fit_lower_rad_s, r.ours_fit_upper_rad_s)} | {r.ours_fit_period}, {r.ours_fit_order} | "
            f"{r.fit_lower_residual_pct:+.2f} / {up} |"
        )
    offsets = sorted(
        {r.paper_order - r.ours_fit_order for r in _fit_rows(result, "paper") if r.ours_fit_order is not None}
    )
    md += [
        "",
        "The paper numbers its ranges 1-6 by position; our order is the dominant half-harmonic of the periodic "
        "solution at the lower bound (the number of half-waves per revolution). The paper's row number minus our "
        f"order is {', '.join(str(o) for o in offsets)} over the six rows"
        + (f": the paper's row k is our order k - {offsets[0]}." if len(offsets) == 1 else "."),
        "",
    ]
    return md


def _table5_markdown(result) -> list[str]:
    md = [
        "### Table 5 (case 2) at S = 1 and at the fitted S",
        "",
        "| S | vs the paper | vs Cleghorn et al. |",
        "|---:|---|---|",
    ]
    for t5 in result.table5.values():
        lo, hi = t5["diff_paper_percent_range"]
        clo, chi = t5["diff_cleghorn_percent_range"]
        md.append(
            f"| {t5['force_analysis_scale']:.4g} | max {t5['max_diff_paper_percent']:.3f} % ({lo:+.3f} to {hi:+.3f}) | "
            f"max {t5['max_diff_cleghorn_percent']:.3f} % ({clo:+.3f} to {chi:+.3f}) |"
        )
    md += [
        "",
        "Case 2's narrow high-order tongues hardly depend on the excitation's strength, so Table 5 cannot "
        "tell the two scales apart.",
        "",
    ]
    return md


def _case3_markdown(result, rows: list[Case3PredictionRow]) -> list[str]:
    c3 = result.case3
    near = c3["near_412_rpm"]
    wide = [r for r in rows if r.width_rpm is None or r.width_rpm > 1.0]
    md = [
        f"### Case 3 predicted at the fitted S = {c3['force_analysis_scale']:.4f} (out of sample)",
        "",
        "S was fitted to case 4 only and is not adjusted to case 3; its Table 6 is not available to this "
        f"project. Checked: {c3['checked']}. All {len(rows)} unstable ranges are in `case3_prediction.csv`; "
        "those wider than 1 rpm:",
        "",
        "| lower rpm | upper rpm | bounds | type | order | width rpm | max abs(mu) |",
        "|---:|---:|---|---|---:|---:|---:|",
    ]
    for r in wide:
        hi = "unbounded" if r.upper_rpm is None else f"{r.upper_rpm:.2f}"
        width = "-" if r.width_rpm is None else f"{r.width_rpm:.2f}"
        md.append(
            f"| {r.lower_rpm:.2f} | {hi} | {r.lower_period}/{r.upper_period} | {r.type} | {r.order} | {width} | "
            f"{r.max_multiplier_scanned:.4g} |"
        )
    probes = ", ".join(f"{w:.0f} rpm: {m:.4g}" for w, m in zip(near["probe_rpm"], near["max_multiplier"], strict=True))
    nearest = "; ".join(
        f"{_span(r['lower_rad_s'] * RPM, None if r['upper_rad_s'] is None else r['upper_rad_s'] * RPM, '.2f')} rpm "
        f"({r['type']}, order {r['order']})"
        for r in near["nearest_ranges"]
    )
    md += [
        "",
        f"Near Alexander & Lawrence's {EXPERIMENT_RPM:.0f} rpm: max abs(mu) {probes}; the nearest ranges {nearest}. "
        + (
            f"The first range wider than 1 rpm starts at {wide[0].lower_rpm:.0f} rpm: at this S the model does not "
            f"predict the unbounded growth the experiment saw above {EXPERIMENT_RPM:.0f} rpm."
            if wide and wide[0].lower_rpm > 1.05 * EXPERIMENT_RPM
            else ""
        ),
        "",
    ]
    return md


def _others_markdown(result) -> list[str]:
    md = ["### Smith & Maunder's column, tongue widths and the Euler load", ""]
    md += [
        "| paper's order | paper | Smith & Maunder (one sine mode) | ours, one mode | ours, two modes (Floquet) |",
        "|---:|---|---|---|---|",
    ]
    for r in result.smith_maunder:

        def span(pair):
            return "-" if pair is None else _span(pair[0], pair[1], ".2f")

        sm_lo, sm_hi = r["smith_maunder_rad_s"]
        sm = f"{sm_lo:.2f} - (not given)" if sm_hi is None else _span(sm_lo, sm_hi, ".2f")
        md.append(
            f"| {r['paper_order']} | {span(r['paper_rad_s'])} | {sm} | "
            f"{span(r['ours_one_mode_rad_s'])} | {span(r['ours_two_modes_floquet_rad_s'])} |"
        )
    md.append("")
    for knob, rows in result.widths.items():
        found = [r for r in rows if r["times_weaker"] is not None]
        text = ", ".join(f"order {r['paper_order']} {r['times_weaker']:.2f}" for r in found)
        missing = [str(r["paper_order"]) for r in rows if r["times_weaker"] is None]
        md.append(
            f"- Tongue by tongue, with `--{knob.replace('_', '-')}`: the scale at which our range matched to each "
            f"row has the paper's width, as a factor 'times weaker': {text or 'none found'}"
            + (f" (no crossing below S = 1 for order {', '.join(missing)})" if missing else "")
            + "."
        )
    e = result.euler
    md += [
        f"- The coupler's peak compression {e['pointwise']['peak_compression_per_w2_N_s2']:.5g} w2^2 N s^2 "
        f"(pointwise, at its pinned end) reaches the Euler load {e['pointwise']['euler_load_N']:.4g} N at "
        f"{e['pointwise']['euler_speed_rad_s']:.1f} rad/s; weighted by the first sine mode "
        f"({e['first-sine-mode']['peak_compression_per_w2_N_s2']:.3g} w2^2 N s^2), which is what buckles that "
        f"mode, at {e['first-sine-mode']['euler_speed_rad_s']:.1f} rad/s.",
        "",
    ]
    return md


def _explained_markdown(result) -> list[str]:
    fit = result.fits["paper"]
    rows = fit.match.rows()

    def error(r):
        return max(abs(r["lower_residual_percent"]), abs(r["upper_residual_percent"] or 0.0))

    worst = max(rows, key=error)
    narrow_err = max(error(r) for r in rows if r["paper_order"] >= 4)
    shown = {id(m) for m in fit.match.matched if m is not None}
    omitted = [r for r in fit.match.ranges if r.upper is not None and r.upper - r.lower > 1.0 and id(r) not in shown]
    two = result.two_scale.get("paper")
    row2 = next(r for r in rows if r["paper_order"] == 2)
    paper_width = row2["paper_upper_rad_s"] - row2["paper_lower_rad_s"]
    ours2 = row2["ours"]
    our_width = None if ours2 is None or ours2["upper_rad_s"] is None else ours2["upper_rad_s"] - ours2["lower_rad_s"]
    width_text = (
        f"the paper's row 2 spans {paper_width:.1f} rad/s, ours at the fitted S {our_width:.1f} rad/s"
        if our_width is not None
        else "the paper's row 2 has no bounded counterpart at the fitted S"
    )
    ours_fit = result.fits["ours"]
    ours_rms = 100.0 * np.sqrt(ours_fit.rss / ours_fit.match.residuals.size)
    md = [
        "### What is and is not explained",
        "",
        f"- Explained: with S = {fit.scale:.4f} the paper's rule reproduces the narrow tongues of orders 4-6 "
        f"within {narrow_err:.2f} % and every bound within {error(worst):.2f} % "
        f"(worst: the paper's row {worst['paper_order']}), and the unbounded top range that no `--axial-force-scale` "
        "gives. 1/g lies "
        + ("inside" if fit.contains_one_over_g else "outside")
        + f" the 95 % interval {fit.interval[0]:.4f} to {fit.interval[1]:.4f}"
        + (
            f"; separate scales on P_o and a_ox come out {two.joint_force_scale:.4f} and "
            f"{two.acceleration_scale:.4f} (F-test of equal scales p = {two.p_value:.2g})"
            if two is not None
            else ""
        )
        + ". So the data favour a force analysis 1/S = "
        + f"{1 / fit.scale:.2f} times too weak, "
        + ("consistent with" if fit.contains_one_over_g else "close to, but not exactly,")
        + " one slip by g.",
        f"- Not explained: the widths of the wide ranges ({width_text}); the ranges our model finds that the "
        "paper, listing 'the first six', omits"
        + (
            ": " + ", ".join(f"{r.lower:.1f}-{r.upper:.1f} rad/s ({r.lower_period})" for r in omitted[:6])
            if omitted
            else ""
        )
        + "; and the combination resonances that the pairing rule cannot see at all (section 3 lists them at S = 1; "
        "`fourbar critical-speeds case4 --force-analysis-scale S` at the fitted S).",
        f"- Under our rule (Floquet at every interval) the best S = {ours_fit.scale:.4f} leaves an rms residual of "
        f"{ours_rms:.1f} %, against {100 * np.sqrt(fit.rss / fit.match.residuals.size):.2f} % under the paper's: "
        "the paper's table is what its pairing rule computes from these critical speeds, not what the "
        "equations' multipliers say between them.",
        "",
    ]
    return md


def what_the_paper_computed(report) -> None:
    prof = report.profile
    grid = np.geomspace(0.02, 1.5, prof.paper_fit_grid_points)
    result = paper_fit(grid, two_scale_rules=prof.paper_fit_two_scale_rules)
    report.data["paper_fit"] = result.as_dict()
    for rule in result.fits:
        report.writer.write_csv(f"table7_fit_{rule}.csv", Table7FitRow, _fit_rows(result, rule))
    c3_rows = [
        Case3PredictionRow(
            lower_rpm=r["lower_rad_s"] * RPM,
            upper_rpm=None if r["upper_rad_s"] is None else r["upper_rad_s"] * RPM,
            lower_period=r["lower_period"],
            upper_period=r["upper_period"],
            type=r["type"],
            order=r["order"],
            width_rpm=None if r["width_rad_s"] is None else r["width_rad_s"] * RPM,
            max_multiplier_scanned=r["max_multiplier_scanned"],
        )
        for r in result.case3["unstable_ranges"]
    ]
    report.writer.write_csv("case3_prediction.csv", Case3PredictionRow, c3_rows)
    report.writer.write_json("paper_fit.json", result.as_dict())
    fit = result.fits["paper"]
    report.info(
        "Table 7 fit: force-analysis scale (paper's rule)",
        "95 % profile interval",
        f"S = {fit.scale:.4f} ({fit.interval[0]:.4f} to {fit.interval[1]:.4f}); 1/g "
        + ("inside" if fit.contains_one_over_g else "outside"),
        NUMBER,
    )
    report.paper_difference(
        "Table 7 at S = 1 vs fitted S (paper's rule)",
        "rms residual of 11 bounds",
        f"{100 * np.sqrt(result.physical['paper'].rss / 11):.1f} % vs {100 * np.sqrt(fit.rss / 11):.2f} %",
        NUMBER,
    )
    md = (
        _fit_markdown(result)
        + _table7_markdown(result)
        + _table5_markdown(result)
        + _case3_markdown(result, c3_rows)
        + _others_markdown(result)
        + _explained_markdown(result)
    )
    report.writer.add(TITLE, "\n".join(md))
