"""Section 5: fem_core cross-checked against Exudyn. Frequencies (cases 1-4 at four crank
angles), growth rates of Exudyn's linear-stability mode at speeds chosen from fem_core's own
ranges and gaps against a converged Floquet reference and the paper's 2-mode setting, with the
Floquet curves; the Exudyn model's leading Floquet multipliers at the same speeds (type, moduli,
numerical damping and resolution; :mod:`.multipliers`); the material-damping check."""

from __future__ import annotations

from dataclasses import dataclass, field

from exudyn_models.growth import STABLE_GROWTH
from exudyn_models.records import SpeedRecord
from exudyn_models.tasks import SpeedTask

from ... import crosscheck, plots, reference_check
from ..plan import damping_tasks, reference_check_task, task_key
from ..rows import FrequencyCrosscheckRow, GrowthRow, MultiplierRow, ValidityRow
from . import multipliers, validity
from .multipliers import fmt

NUMBER = "5"
TITLE = "5 Exudyn cross-check"


# ---------------------------------------------------------------------- frequencies
def _frequency_rows(name, fc) -> list[FrequencyCrosscheckRow]:
    rows = []
    for i, phi in enumerate(fc["phi2_deg"]):
        for m in range(5):
            d8 = fc["exudyn"]["8"]["relative_difference"][i][m]
            d16 = fc["exudyn"]["16"]["relative_difference"][i][m]
            rows.append(
                FrequencyCrosscheckRow(
                    case=name,
                    phi2_deg=phi,
                    mode=m + 1,
                    fem_core_hz=fc["fem_core_hz"][i][m],
                    exudyn_8_hz=fc["exudyn"]["8"]["hz"][i][m],
                    exudyn_16_hz=fc["exudyn"]["16"]["hz"][i][m],
                    d8_pct=100 * d8,
                    d16_pct=100 * d16,
                )
            )
    return rows


def _frequency_markdown(rows, worst8, worst16) -> list[str]:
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
        if r.phi2_deg in (0.0, 90.0):
            md.append(
                f"| {r.case} | {r.phi2_deg:g} | {r.mode} | {r.fem_core_hz:.4f} | {r.exudyn_8_hz:.4f} | "
                f"{r.exudyn_16_hz:.4f} | {r.d8_pct:+.4f} | {r.d16_pct:+.4f} |"
            )
    md += ["", "All four angles: `frequency_crosscheck.csv`.", ""]
    return md


def frequencies(report, bar) -> None:
    rows, worst8, worst8_low, worst16 = [], 0.0, 0.0, 0.0
    for name in report.cases:
        fc = crosscheck.frequency_crosscheck(report.mechs[name])
        report.data.setdefault("frequency_crosscheck", {})[name] = fc
        for i in range(len(fc["phi2_deg"])):
            for m in range(5):
                d8 = abs(fc["exudyn"]["8"]["relative_difference"][i][m])
                worst8 = max(worst8, d8)
                worst16 = max(worst16, abs(fc["exudyn"]["16"]["relative_difference"][i][m]))
                if m < 2:
                    worst8_low = max(worst8_low, d8)
        rows += _frequency_rows(name, fc)
        bar.update(1)
    report.writer.write_csv("frequency_crosscheck.csv", FrequencyCrosscheckRow, rows)
    tol = crosscheck.FREQUENCY_TOLERANCE
    report.check(
        "Exudyn (8 ANCF per link) frequencies, modes 1-2, all cases, 4 angles",
        "0.1 %",
        f"max {100 * worst8_low:.3f} %",
        worst8_low <= tol,
        NUMBER,
    )
    report.check(
        "Exudyn (16 ANCF per link) frequencies, modes 1-5",
        "0.1 %",
        f"max {100 * worst16:.3f} %",
        worst16 <= tol,
        NUMBER,
    )
    report.info(
        "Exudyn (8 ANCF per link) frequencies, modes 1-5: higher bending modes of one link need 16",
        "informational",
        f"max {100 * worst8:.3f} %",
        NUMBER,
    )
    report.writer.add(TITLE, "\n".join(_frequency_markdown(rows, worst8, worst16)))


# ---------------------------------------------------------------------- growth
@dataclass
class GrowthTally:
    """What the growth checks count over every case's chosen speeds."""

    n_agree: int = 0
    n_total: int = 0
    n_conv: int = 0
    marginal: list = field(default_factory=list)  # (case, speed, reference growth, Exudyn growth)
    worst_rel: float = 0.0
    worst_case: str = ""
    n_stable: int = 0  # speeds both stable verdicts agree on: what the last two checks measure
    straight_defl: float = 0.0
    axial_dev: float = 0.0

    def add(self, name: str, c, rec: dict) -> None:
        self.n_total += 1
        self.n_agree += c.verdict_check == "agree"
        self.n_conv += c.exudyn_converged
        if c.verdict_check == "marginal":
            self.marginal.append((name, c.speed, c.reference_growth, c.exudyn_growth))
        rel = c.relative_difference
        if rel is not None and abs(rel) > abs(self.worst_rel):
            self.worst_rel, self.worst_case = rel, f"{name} at {c.speed:.1f} rad/s"
        if c.reference_verdict == "stable" and c.exudyn_verdict == "stable":
            self.n_stable += 1
            self.straight_defl = max(self.straight_defl, float(rec.peak_deflection_ratio or 0.0))
            self.axial_dev = max(self.axial_dev, float(rec.axial_force_deviation or 0.0))


def _growth_row(name, c) -> GrowthRow:
    rel = c.relative_difference
    return GrowthRow(
        case=name,
        speed_rad_s=c.speed,
        chosen_from=c.kind,
        fem_core_paper_setting=c.paper_method_growth,
        fem_core_reference=c.reference_growth,
        exudyn=c.exudyn_growth,
        exudyn_uncertainty=c.exudyn_uncertainty,
        exudyn_spread=c.exudyn_spread,
        exudyn_verdict=c.exudyn_verdict,
        reference_verdict=c.reference_verdict,
        verdict_check=c.verdict_check,
        converged=c.exudyn_converged,
        difference_pct=None if rel is None else 100 * rel,
        peak_deflection_m=c.peak_deflection,
        status=c.status,
        wall_time_s=c.wall_time,
    )


def _case_growth(report, name, p, by_task, tally, floquet) -> tuple[list[GrowthRow], list, tuple]:
    """One case's rows, its Exudyn figure points and its Floquet curves (``floquet``: what
    :func:`.multipliers.floquet_curves` read from the sweep's records)."""
    mech = report.mechs[name]
    reference, paper_method, _ = floquet
    # the figure's curves: speeds, the reference's growth, the paper setting's growth
    curves = (
        list(p.curve),
        [reference[float(w)] for w in p.curve],
        [paper_method[float(w)] for w in p.curve],
    )
    points, rows = [], []
    for sel in report.profile.growth_speeds(name, p.chosen):
        task = SpeedTask(mech, sel.speed, report.profile.growth_settings())
        rec = SpeedRecord.from_json(by_task[task_key(task)])
        c = crosscheck.compare_growth(sel, rec, float(reference[sel.speed]), float(paper_method[sel.speed]))
        tally.add(name, c, rec)
        points.append((c.speed, c.exudyn_growth, c.exudyn_spread))
        rows.append(_growth_row(name, c))
    return rows, points, curves


def _case_markdown(name, png, rows: list[GrowthRow]) -> list[str]:
    md = [
        f"#### {name}",
        "",
        f"![{name}]({png.name})",
        "",
    ]
    if not rows:
        return md + ["No Exudyn growth runs for this case in this profile: the multiplier table judges its speeds.", ""]
    md += [
        "| speed (rad/s) | chosen from | fem_core 2 modes | fem_core reference | Exudyn | Exudyn spread | "
        "verdict Exudyn / reference | difference | converged |",
        "|---:|---|---:|---:|---:|---:|---|---:|---|",
    ]
    for r in rows:
        diff = "-" if r.difference_pct is None else f"{r.difference_pct:+.1f} %"
        mark = " (marginal)" if r.verdict_check == "marginal" else ""
        md.append(
            f"| {r.speed_rad_s:.1f} | {r.chosen_from} | {r.fem_core_paper_setting:.4f} | {r.fem_core_reference:.4f} | "
            f"{fmt(r.exudyn)} | {fmt(r.exudyn_spread)} | {r.exudyn_verdict} / {r.reference_verdict}{mark} | "
            f"{diff} | {r.converged} |"
        )
    md.append("")
    return md


def _marginal_markdown(marginal) -> list[str]:
    if not marginal:
        return []
    listed = "; ".join(f"{c} at {w:.1f} rad/s (reference {gr:.4f}, Exudyn {fmt(ge)})" for c, w, gr, ge in marginal)
    return [
        f"Marginal: {listed}. The reference grows by less than {crosscheck.VERDICT_MARGIN:.3f} per "
        f"revolution more (or less) than the stability threshold {STABLE_GROWTH:g}: a weak tongue, "
        "where three standard errors of an Exudyn run and generalized-alpha's numerical damping of "
        "the higher modes involved are as large as the growth itself. Such verdicts are shown but "
        "not counted.",
        "",
    ]


def _growth_checks(report, t: GrowthTally) -> None:
    tol = crosscheck.GROWTH_TOLERANCE
    n_compared = t.n_total - len(t.marginal)
    note = f" (+ {len(t.marginal)} marginal: " + ", ".join(f"{c} at {w:.1f}" for c, w, _, _ in t.marginal) + ")"
    report.check(
        "Exudyn growth: same stable / unstable verdict as fem_core's reference",
        f"every speed whose reference growth is {crosscheck.VERDICT_MARGIN:g} per rev or more from the threshold",
        f"{t.n_agree} of {n_compared}" + (note if t.marginal else ""),
        t.n_agree == n_compared,
        NUMBER,
    )
    report.check(
        "Exudyn growth per revolution where max|mu| > 1.1",
        f"{100 * tol:.0f} %",
        f"max {100 * abs(t.worst_rel):.1f} % ({t.worst_case})" if t.worst_case else "none resolved",
        abs(t.worst_rel) <= tol,
        NUMBER,
    )
    report.check(
        "Exudyn growth converged (step halving, perturbation x 100)",
        "5 % or 0.01 per rev",
        f"{t.n_conv} of {t.n_total}",
        t.n_conv == t.n_total,
        NUMBER,
    )
    _stable_checks(report, t)


def _stable_checks(report, t: GrowthTally) -> None:
    """What only a growth run at a stable speed measures; a row that says so where no such run
    was made (``--quick``) or none of them was stable, rather than a check that cannot fail."""
    straight = "Linear-stability mode keeps the nominal straight at stable speeds"
    axial = "Exudyn axial force follows the rigid-body analysis (stable speeds)"
    if not t.n_stable:
        why = "not measured: " + (
            "no growth runs at stable speeds in this profile (the default profile makes them)"
            if not report.profile.stable_growth_runs
            else "no speed that both fem_core's reference and Exudyn find stable"
        )
        report.info(straight, "1e-4 of the link length", why, NUMBER)
        report.info(axial, "5 %", why, NUMBER)
        return
    report.check(straight, "1e-4 of the link length", f"max {t.straight_defl:.2e}", t.straight_defl <= 1e-4, NUMBER)
    report.check(axial, "5 %", f"max {100 * t.axial_dev:.2f} % at {t.n_stable} speed(s)", t.axial_dev <= 0.05, NUMBER)


GROWTH_INTRO = [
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


def _profile_note(profile, cases) -> list[str]:
    """What this profile's growth table leaves to the multiplier table (``--quick``)."""
    parts = []
    if not profile.stable_growth_runs:
        parts.append(
            "no growth runs at the stable speeds (each would be 3 runs of 40 revolutions, to resolve a growth "
            "near zero)"
        )
    if profile.growth_run_cases is not None or profile.unstable_growth_runs is not None:
        where = "" if profile.unstable_growth_runs is None else f"at the widest {profile.unstable_growth_runs} "
        where += "unstable range(s) " if where else ""
        if profile.growth_run_cases is None:
            parts.append(f"growth runs {where}of each case only")
        else:
            runs_for = [c for c in profile.growth_run_cases if c in cases]
            parts.append(f"growth runs {where}of {', '.join(runs_for) or 'no case of this report'} only")
    if not parts:
        return []
    return [
        f"This profile makes {' and '.join(parts)}: the multiplier table below judges every chosen speed, "
        "with the resolution each run measures. The default profile makes them all.",
        "",
    ]


def _growth_figure(report, name, curves, points, vrows):
    ranges = [(iv.lower, iv.upper) for iv in report.analyses[name].unstable_ranges]
    speeds, reference, paper_method = curves
    return plots.growth_and_validity(
        plots.GrowthFigure(
            speeds=speeds,
            reference=reference,
            paper_method=paper_method,
            reference_label=f"fem_core Floquet, {crosscheck.REFERENCE_MODES} modes, "
            f"N1 = {crosscheck.REFERENCE_COEF_HARMONICS}",
            ranges=ranges,
            exudyn=points,
            validity=validity.plot_points(vrows),
        ),
        report.writer.figure(f"growth_{name}.png"),
        f"{name}: growth of small disturbances, fem_core and Exudyn",
        formats=report.writer.figure_formats,
    )


def growth(report, plan, by_task) -> None:
    """Growth rows and figures for every planned case, their checks, and section 6 from the
    full-model records of the same sweep."""
    tally = GrowthTally()
    all_rows: list[GrowthRow] = []
    validity_rows: list[ValidityRow] = []
    md, multiplier_rows = [], []
    for name, p in plan.items():
        floquet = multipliers.floquet_curves(report, name, p, by_task)  # read once, used by both tables
        rows, points, curves = _case_growth(report, name, p, by_task, tally, floquet)
        all_rows += rows
        multiplier_rows += multipliers.multiplier_rows(report, name, p, by_task, floquet[2])
        vrows = validity.validity_rows(report, name, p.validity, by_task)
        validity_rows += vrows
        png = _growth_figure(report, name, curves, points, vrows)
        md += _case_markdown(name, png, rows)
    md += _marginal_markdown(tally.marginal)
    md += _reference_checks(report, plan, by_task)
    report.writer.write_csv("multipliers_crosscheck.csv", MultiplierRow, multiplier_rows)
    report.data["multipliers_crosscheck"] = [r.values() for r in multiplier_rows]
    report.writer.write_csv("growth_crosscheck.csv", GrowthRow, all_rows)
    report.writer.write_csv("validity.csv", ValidityRow, validity_rows)
    report.data["growth_crosscheck"] = [r.values() for r in all_rows]
    report.data["validity"] = [r.values() for r in validity_rows]
    if not (tally.n_total or multiplier_rows or validity_rows):
        return
    if tally.n_total:
        _growth_checks(report, tally)
    else:  # --quick without case 4: the multiplier runs judge every chosen speed
        report.info(
            "Exudyn growth (Benettin runs) against fem_core's reference",
            "-",
            "not measured: no growth runs for the cases of this report in this profile",
            NUMBER,
        )
    multipliers.multiplier_checks(report, multiplier_rows)
    validity.validity_section(report, validity_rows)
    quick = _profile_note(report.profile, report.cases)
    report.writer.add(TITLE, "\n".join(GROWTH_INTRO + quick + md + multipliers.multiplier_markdown(multiplier_rows)))


def _reference_checks(report, plan, by_task) -> list[str]:
    """Does the reference's truncation hold at each case's cross-check speeds? A check per case
    (its growth against 11 and 12 modes, or 9 and 8 where those cannot be tracked), the JSON
    ``reference_mode_check`` and the section's lines."""
    lines, data = [], {}
    for name, p in plan.items():
        task = reference_check_task(report.mechs[name], p)
        rec = by_task.get(task_key(task)) if task.speeds else None
        if rec is None or rec.get("status") != "ok":
            continue
        check = reference_check.ReferenceModeCheck.from_dict(rec["check"])
        data[name] = {**check.as_dict(), "agrees": check.agrees(), "describe": check.describe()}
        tolerance = (
            f"same verdicts, growth within {100 * reference_check.CHECK_GROWTH_RTOL:g} % or "
            f"{reference_check.CHECK_GROWTH_ATOL:g}/rev"
        )
        label = f"{name}: the reference's {crosscheck.REFERENCE_MODES} modes against other modal truncations"
        if check.compared():
            report.check(label, tolerance, check.describe(), check.agrees(), NUMBER)
        else:
            report.info(label, tolerance, check.describe(), NUMBER)
        lines.append(f"- {name}: {check.describe()}.")
    report.data["reference_mode_check"] = data
    if not lines:
        return []
    return [
        "**Is the reference converged in modes?** At each case's cross-check speeds its growth against models "
        "with one and two more modes (where a veering pair cannot be tracked 2 pi-periodically beyond 10 modes, "
        "against one and two fewer: the sequence has then stopped moving at 10):",
        "",
        *lines,
        "",
    ]


# ---------------------------------------------------------------------- damping
def damping_check(report, by_task) -> None:
    prof = report.profile
    a, b = damping_tasks(prof, report.mechs["case4"])
    ra, rb = (SpeedRecord.from_json(by_task[task_key(t)]) for t in (a, b))
    ref0 = crosscheck.reference_growth(report.mechs["case4"], [prof.damping_speed])
    ref1 = crosscheck.reference_growth(report.mechs["case4"], [prof.damping_speed], prof.damping_beta)
    drop_fem = float(ref0.growth_per_revolution[0] - ref1.growth_per_revolution[0])
    ga, gb = ra.growth_per_revolution, rb.growth_per_revolution
    drop_exu = (ga - gb) if ga is not None and gb is not None else float("nan")
    rel = drop_exu / drop_fem - 1 if drop_fem else float("nan")
    report.check(
        f"Material damping beta = {prof.damping_beta:g} s, case 4 at {prof.damping_speed:g} rad/s: "
        "drop in growth, Exudyn against Floquet",
        "3 %",
        f"{drop_exu:.4f} vs {drop_fem:.4f} per rev ({100 * rel:+.2f} %)",
        abs(rel) <= 0.03,
        NUMBER,
    )
