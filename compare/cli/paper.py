"""``fourbar paper-fit``: what the paper computed (docs/formulation.md section 20)."""

from __future__ import annotations

import numpy as np

from .args import add_command, checked
from .output import fmt, print_json, print_table


def register(sub) -> None:
    p = add_command(
        sub,
        "paper-fit",
        "research: fit the force-analysis scale S to the paper's Table 7 (was its force analysis g times too small?)",
        ["fourbar paper-fit", "fourbar paper-fit --json"],
    )
    p.add_argument(
        "--grid-points",
        type=checked("grid-points", int, 8),
        default=45,
        metavar="N",
        help="scales S on the fit's log grid from 0.02 to 1.5 (refined locally after)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_paper_fit)


def cmd_paper_fit(args) -> int:
    from compare.paper_fit import STANDARD_GRAVITY
    from compare.paper_study import paper_fit
    from fem_core.settings import PAPER

    result = paper_fit(np.geomspace(0.02, 1.5, args.grid_points))
    if args.json:
        print_json(result.as_dict())
        return 0
    print(
        f"Table 7 (case 4) fitted with the paper's settings ({PAPER.modes} modes, N_FFT {PAPER.model.n_fft}, "
        f"N1 {PAPER.coef_harmonics}, N2 {PAPER.harmonics}): S scales the force analysis' P_o and a_ox only (a "
        "research knob, not the physics)"
    )
    print(f"1/g = {1.0 / STANDARD_GRAVITY:.5f}\n")
    for rule, fit in result.fits.items():
        _print_fit(rule, fit, result.two_scale.get(rule))
    for knob, rows in result.widths.items():
        text = ", ".join(
            f"order {r['paper_order']}: {fmt(r['times_weaker'], '.2f')}" for r in rows if r["times_weaker"] is not None
        )
        print(f"tongue widths: the paper's excitation is weaker by (--{knob.replace('_', '-')}) {text}")
    for key, t5 in result.table5.items():
        print(
            f"Table 5 (case 2) at S = {float(key):.4g}: within {t5['max_diff_paper_percent']:.3f} % of the paper, "
            f"{t5['max_diff_cleghorn_percent']:.3f} % of Cleghorn et al."
        )
    print(
        "\ncase 3 at the fitted S (an out-of-sample prediction): "
        "`fourbar critical-speeds case3 --force-analysis-scale "
        f"{result.fits['paper'].scale:.4f} --units rpm`"
    )
    return 0


def _print_fit(rule: str, fit, two) -> None:
    """One rule's fit of S: the scale, its interval, each of Table 7's ranges against ours, and the
    two-scale fit where made (``two``, else None)."""
    lo, hi = fit.interval
    inside = "inside" if fit.contains_one_over_g else "outside"
    rms = 100.0 * np.sqrt(fit.rss / fit.match.residuals.size)
    print(
        f"rule '{rule}': S = {fit.scale:.4f}, {100 * 0.95:.0f} % profile interval {lo:.4f} - {hi:.4f} "
        f"(1/g {inside}); rms residual {rms:.2f} % of speed"
    )
    rows = [
        {
            "order": r["paper_order"],
            "paper": f"{r['paper_lower_rad_s']:.3f} - {fmt(r['paper_upper_rad_s'], '.3f')}",
            "ours": "-"
            if r["ours"] is None
            else f"{r['ours']['lower_rad_s']:.3f} - {fmt(r['ours']['upper_rad_s'], '.3f')}",
            "type": "-" if r["ours"] is None else r["ours"]["lower_period"],
            "our_order": None if r["ours"] is None else r["ours"]["lower_order"],
            "lower_%": r["lower_residual_percent"],
            "upper_%": r["upper_residual_percent"],
        }
        for r in fit.match.rows()
    ]
    print_table(
        [
            ("order", "d", 5),
            ("paper", "s", 22),
            ("ours", "s", 22),
            ("type", "s", 5),
            ("our_order", "d", 9),
            ("lower_%", "+.3f", 8),
            ("upper_%", "+.3f", 8),
        ],
        rows,
    )
    if two is not None:
        print(
            f"  separate scales: P_o x {two.joint_force_scale:.4f}, a_ox x {two.acceleration_scale:.4f}; "
            f"F-test of equal scales: F = {two.f_statistic:.3g}, p = {two.p_value:.3g}"
        )
    print()


# ------------------------------------------------------------------ the paper's tables in critical-speeds
def is_paper_case(mech, name: str) -> bool:
    from fem_core.mechanism import load_mechanism

    case = load_mechanism(name)
    return mech.with_mesh(case.mesh) == case


def print_table5(t5) -> None:
    print(
        f"\nTable 5 (case 2): all 20 values matched within {t5.max_diff_paper_percent:.2f} % (paper) and "
        f"{t5.max_diff_cleghorn_percent:.3f} % (Cleghorn et al.)"
    )
    print(f"{'paper':>9} {'Cleghorn':>9} {'ours':>10} {'period':>6} {'order':>5} {'d paper %':>9} {'d Clegh. %':>10}")
    for r in t5.rows:
        print(
            f"{r.paper_rad_s:9.4f} {r.cleghorn_rad_s:9.4f} {r.ours_rad_s:10.5f} {r.period:>6} "
            f"{r.order:5d} {r.diff_paper_percent:9.3f} {r.diff_cleghorn_percent:10.3f}"
        )
    counts = {}
    for o in t5.others_in_window:
        counts[o.period] = counts.get(o.period, 0) + 1
    detail = ", ".join(f"{k} of period {p}" for p, k in sorted(counts.items()))
    print(f"also in that window, not in the table: {len(t5.others_in_window)} critical speeds ({detail})")


def print_table7(t7) -> None:
    print("\nTable 7 (case 4), the paper's unstable ranges and our Floquet multiplier at their midpoints:")
    print(f"{'order':>5} {'paper lower':>11} {'paper upper':>11} {'our max|mu|':>12} {'our nearest bounds':>24}")
    for r in t7.ranges:
        hi = "unbounded" if r.paper_upper_rad_s is None else f"{r.paper_upper_rad_s:11.3f}"
        near_hi = fmt(r.our_nearest_to_upper_rad_s, ".3f")
        print(
            f"{r.order:5d} {r.paper_lower_rad_s:11.3f} {hi:>11} {r.our_multiplier_at_paper_midpoint:12.5g} "
            f"{r.our_nearest_to_lower_rad_s:11.3f} / {near_hi:>10}"
        )
    print("the paper's stable gaps, as our Floquet analysis sees them:")
    for g in t7.stable_gaps:
        lo, hi = g.paper_stable_gap_rad_s
        print(
            f"  {lo:8.3f} - {hi:8.3f} rad/s: {100 * g.fraction_unstable_ours:5.1f} % unstable, "
            f"max|mu| {g.max_multiplier_ours:.4g}"
        )
