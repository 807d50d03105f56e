"""Section 8: damping as designers set it. For every unstable range of each case, the modal
damping ratio that suppresses it, and the ranges that survive 0.5 %, 1 % and 2 %; the damped
Mathieu equation's closed form as the check of the threshold search (docs/formulation.md
section 22)."""

from __future__ import annotations

import numpy as np

from fem_core.settings import PAPER

from ..rows import SuppressionRow

NUMBER = "8"
TITLE = "8 Damping: the unstable ranges that survive"

#: the damping ratios a designer asks about
RATIOS = (0.005, 0.01, 0.02)
#: the Mathieu check's excitation amplitudes (relative error O(mu^2), so halving mu quarters it)
MATHIEU_MU = (0.1, 0.05)


def damped_mathieu(mu: float, n_samples: int = 64):
    """The one-mode system of x'' + 2 zeta w0 x' + w0^2 (1 + 2 mu cos(W t)) x = 0 in phi = W t
    (w0 = 1, the speed is W; modal damping 2 zeta lam^(1/2) follows the modulated frequency) and
    its first tongue's closed-form bounds in W: with tau = phi / 2 the undamped equation is
    Mathieu's y'' + (a - 2 q cos 2 tau) y = 0 with a = 4 / W^2 and |q| = 4 mu / W^2, unstable
    between b_1(q) and a_1(q). Returns (PeriodicSystem, (W_lower, W_upper))."""
    import scipy.optimize
    import scipy.special

    from fem_core.stability import PeriodicSystem

    phi = 2.0 * np.pi * np.arange(n_samples) / n_samples
    zeros = np.zeros(n_samples)
    system = PeriodicSystem(1.0 + 2.0 * mu * np.cos(phi), zeros, zeros)

    def edge(char):
        return scipy.optimize.brentq(lambda w: 4.0 / w**2 - char(1, 4.0 * mu / w**2), 1.0, 3.0, xtol=1e-14)

    return system, (edge(scipy.special.mathieu_a), edge(scipy.special.mathieu_b))


def mathieu_check(report) -> None:
    """zeta_min of the first tongue against mu / 2 (first order in mu)."""
    from fem_core.stability.damping import SuppressionSettings, suppression_thresholds

    settings = SuppressionSettings(rtol=1e-7, refine_rounds=12)
    errors = []
    for mu in MATHIEU_MU:
        system, tongue = damped_mathieu(mu)
        (threshold,) = suppression_thresholds(system, [tongue], settings=settings)
        errors.append(threshold.damping_ratio / (0.5 * mu) - 1.0)
    report.data["damped_mathieu"] = {"mu": list(MATHIEU_MU), "relative_error": errors}
    ok = all(abs(err) <= mu**2 for err, mu in zip(errors, MATHIEU_MU, strict=True))
    report.check(
        "damped Mathieu, first tongue: smallest damping ratio that suppresses it",
        "mu/2 within mu^2 (first order)",
        ", ".join(f"mu = {mu:g}: {100 * err:+.3f} %" for mu, err in zip(MATHIEU_MU, errors, strict=True)),
        ok,
        NUMBER,
    )


def survival(report) -> None:
    """The thresholds of every case's unstable ranges: CSV, JSON, the section's tables."""
    from fem_core.stability.damping import SuppressionSettings, suppression_thresholds

    mathieu_check(report)
    rows, md = [], []
    for name in report.cases:
        an = report.analyses[name]
        thresholds = suppression_thresholds(an.system, an.unstable_ranges, an.settings.e)
        case_rows = [
            SuppressionRow(
                case=name,
                lower_rad_s=iv.lower,
                upper_rad_s=iv.upper,
                type=iv.kind,
                max_multiplier=iv.max_multiplier,
                suppression_damping_ratio=th.damping_ratio,
                suppression_speed_rad_s=th.speed,
                survives_0_5_pct=th.survives(RATIOS[0]),
                survives_1_pct=th.survives(RATIOS[1]),
                survives_2_pct=th.survives(RATIOS[2]),
            )
            for iv, th in zip(an.unstable_ranges, thresholds, strict=True)
        ]
        rows += case_rows
        counts = [sum(th.survives(z) for th in thresholds) for z in RATIOS]
        report.info(
            f"{name}: unstable ranges that survive modal damping of 0.5 / 1 / 2 %",
            "-",
            f"{' / '.join(map(str, counts))} of {len(thresholds)}",
            NUMBER,
        )
        md += _case_markdown(name, case_rows, thresholds, counts, report.mechs[name])
    report.writer.write_csv("damping_thresholds.csv", SuppressionRow, rows)
    report.suppression_rows = rows
    report.data["damping_thresholds"] = [r.values() for r in rows]
    max_ratio = f"{100 * SuppressionSettings().max_ratio:g} %"
    intro = [
        "For every unstable range of each case, the modal damping ratio zeta (of every retained mode) that "
        "suppresses it: the smallest zeta with max|mu| <= 1 at every speed of the range (Floquet over the whole "
        "range, bisected on zeta; `fourbar critical-speeds CASE --suppression`). The critical speeds of harmonic "
        "balance are undamped boundaries; with damping the ranges shrink towards the speed listed, where the "
        f"instability survives longest. 'none': not suppressed by any zeta up to {max_ratio}. Such ranges lie far "
        "above the speed at which the coupler's peak rigid-body compression reaches its Euler load: the coupler "
        "is then buckled for part of every revolution, and while it is, a disturbance grows whatever the damping "
        "(x'' + c x' - k x = 0 with k > 0 has a growing solution for every c). Every range with its threshold: "
        "`damping_thresholds.csv`. Listed below: the ranges that survive 0.5 % (those that survive more are among "
        "them).",
        "",
        f"Model: the paper's setting ({PAPER.modes} modes, N1 = {PAPER.coef_harmonics}), the ranges of Tables 5 "
        "and 7, not a converged one: where higher modes take part these ranges miss bands (case 1 at 114.7 and "
        "195.7 rad/s is stable with 2 modes and grows by about 0.85 and 2.8 per revolution with 10, as in "
        "Exudyn), and each threshold is that of the 2-mode band. For a window of your own, "
        "`fourbar critical-speeds CASE --damping-ratio Z` chooses its modes by convergence and gives the parts "
        "that survive.",
        "",
    ]
    report.writer.add(TITLE, "\n".join(intro + md))


def _case_markdown(name, rows, thresholds, counts, mech) -> list[str]:
    from fem_core.stability.diagnostics import axial_force_margin

    euler = axial_force_margin(mech).euler_speed
    never = [th.lower for th in thresholds if th.damping_ratio is None]
    where = (
        f" The {len(never)} not suppressed start at {min(never):.1f} rad/s and above, {min(never) / euler:.1f} times "
        f"the speed at which the coupler's peak compression reaches its Euler load ({euler:.1f} rad/s)."
        if never
        else ""
    )
    md = [
        f"### {name}: {len(rows)} unstable ranges; {counts[0]}, {counts[1]} and {counts[2]} survive zeta = 0.5, 1 "
        "and 2 %",
        "",
        where.strip(),
        "",
        "| range (rad/s) | type | max\\|mu\\| | zeta that suppresses it | where (rad/s) | survives 0.5 / 1 / 2 % |",
        "|---|---|---:|---:|---:|---|",
    ]
    for r, th in zip(rows, thresholds, strict=True):
        if not r.survives_0_5_pct:
            continue
        upper = "unbounded" if r.upper_rad_s is None else f"{r.upper_rad_s:.2f}"
        zeta = "none" if th.damping_ratio is None else f"{100 * th.damping_ratio:.3g} %"
        marks = " / ".join("yes" if s else "no" for s in (r.survives_0_5_pct, r.survives_1_pct, r.survives_2_pct))
        md.append(
            f"| {r.lower_rad_s:.2f} - {upper} | {r.type} | {r.max_multiplier:.4g} | {zeta} | "
            f"{r.suppression_speed_rad_s:.2f} | {marks} |"
        )
    md.append("")
    return md
