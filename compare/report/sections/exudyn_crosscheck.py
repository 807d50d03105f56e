"""Section 5: fem_core cross-checked against Exudyn. Frequencies (cases 1-4 at four crank
angles), growth rates of Exudyn's linear-stability mode at speeds chosen from fem_core's own
ranges and gaps against a converged Floquet reference and the paper's 2-mode setting, with the
Floquet curves; the Exudyn model's leading Floquet multipliers at the same speeds (their type,
moduli, numerical damping and resolution); the material-damping check."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from exudyn_models.growth import STABLE_GROWTH
from exudyn_models.multipliers import RESOLUTION_FLOOR
from exudyn_models.records import SpeedRecord
from exudyn_models.tasks import MultiplierTask, SpeedTask

from ... import crosscheck, plots
from ..plan import curve_tasks, damping_tasks, task_key
from ..rows import FrequencyCrosscheckRow, GrowthRow, MultiplierRow, ValidityRow
from . import validity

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
            self.straight_defl = max(self.straight_defl, float(rec.peak_deflection_ratio or 0.0))
            self.axial_dev = max(self.axial_dev, float(rec.axial_force_deviation or 0.0))


def _floquet_curves(report, name, p, by_task) -> tuple[dict, dict, dict]:
    """fem_core's reference and paper-setting growth by speed, and the reference's multipliers
    (complex, largest modulus first; NaN where the chunk failed), from the curve chunks' records."""
    reference, paper_method, multipliers = {}, {}, {}
    for t in curve_tasks(report.profile, report.mechs[name], p.floquet_speeds()):
        rec = by_task[task_key(t)]
        nan = [float("nan")] * len(t.speeds)
        reference.update(zip(t.speeds, rec.get("reference") or nan, strict=True))
        paper_method.update(zip(t.speeds, rec.get("paper_method") or nan, strict=True))
        rows = rec.get("reference_multipliers") or [[[math.nan, 0.0]]] * len(t.speeds)
        multipliers.update((w, np.array([complex(*m) for m in row])) for w, row in zip(t.speeds, rows, strict=True))
    return reference, paper_method, multipliers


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


def _case_growth(report, name, p, by_task, tally) -> tuple[list[GrowthRow], list, dict]:
    """One case's rows, its Exudyn figure points and its Floquet curves."""
    mech = report.mechs[name]
    reference, paper_method, _ = _floquet_curves(report, name, p, by_task)
    curves = {
        "speeds": list(p.curve),
        "reference": [reference[float(w)] for w in p.curve],
        "paper_method": [paper_method[float(w)] for w in p.curve],
    }
    points, rows = [], []
    for sel in p.chosen:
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
        "| speed (rad/s) | chosen from | fem_core 2 modes | fem_core reference | Exudyn | Exudyn spread | "
        "verdict Exudyn / reference | difference | converged |",
        "|---:|---|---:|---:|---:|---:|---|---:|---|",
    ]
    for r in rows:
        diff = "-" if r.difference_pct is None else f"{r.difference_pct:+.1f} %"
        mark = " (marginal)" if r.verdict_check == "marginal" else ""
        md.append(
            f"| {r.speed_rad_s:.1f} | {r.chosen_from} | {r.fem_core_paper_setting:.4f} | {r.fem_core_reference:.4f} | "
            f"{_fmt(r.exudyn)} | {_fmt(r.exudyn_spread)} | {r.exudyn_verdict} / {r.reference_verdict}{mark} | "
            f"{diff} | {r.converged} |"
        )
    md.append("")
    return md


def _marginal_markdown(marginal) -> list[str]:
    if not marginal:
        return []
    listed = "; ".join(f"{c} at {w:.1f} rad/s (reference {gr:.4f}, Exudyn {_fmt(ge)})" for c, w, gr, ge in marginal)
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
    report.check(
        "Linear-stability mode keeps the nominal straight at stable speeds",
        "1e-4 of the link length",
        f"max {t.straight_defl:.2e}",
        t.straight_defl <= 1e-4,
        NUMBER,
    )
    report.check(
        "Exudyn axial force follows the rigid-body analysis (stable speeds)",
        "5 %",
        f"max {100 * t.axial_dev:.2f} %",
        t.axial_dev <= 0.05,
        NUMBER,
    )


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


def _growth_figure(report, name, curves, points, vrows):
    ranges = [(iv.lower, iv.upper) for iv in report.analyses[name].unstable_ranges]
    return plots.growth_and_validity(
        {
            **curves,
            "ranges": ranges,
            "exudyn": points,
            "validity": validity.plot_points(vrows),
            "reference_label": f"fem_core Floquet, {crosscheck.REFERENCE_MODES} modes, "
            f"N1 = {crosscheck.REFERENCE_COEF_HARMONICS}",
        },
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
    md = []
    for name, p in plan.items():
        rows, points, curves = _case_growth(report, name, p, by_task, tally)
        all_rows += rows
        vrows = validity.validity_rows(report, name, p.validity, by_task)
        validity_rows += vrows
        png = _growth_figure(report, name, curves, points, vrows)
        md += _case_markdown(name, png, rows)
    md += _marginal_markdown(tally.marginal)
    multiplier_rows = [row for name, p in plan.items() for row in _multiplier_rows(report, name, p, by_task)]
    report.writer.write_csv("multipliers_crosscheck.csv", MultiplierRow, multiplier_rows)
    report.data["multipliers_crosscheck"] = [r.values() for r in multiplier_rows]
    report.writer.write_csv("growth_crosscheck.csv", GrowthRow, all_rows)
    report.writer.write_csv("validity.csv", ValidityRow, validity_rows)
    report.data["growth_crosscheck"] = [r.values() for r in all_rows]
    report.data["validity"] = [r.values() for r in validity_rows]
    if not tally.n_total:
        return
    _growth_checks(report, tally)
    _multiplier_checks(report, multiplier_rows)
    validity.validity_section(report, validity_rows)
    report.writer.add(TITLE, "\n".join(GROWTH_INTRO + md + _multiplier_markdown(multiplier_rows)))


# ---------------------------------------------------------------------- multipliers
def _moduli(values) -> str:
    return "; ".join(f"{abs(m):.5g}" for m in values)


def _multiplier_rows(report, name, p, by_task) -> list[MultiplierRow]:
    """One case's multiplier rows: each chosen speed's Exudyn multiplier record against the
    reference's multipliers there, with the cost against the growth run at the same speed."""
    mech, prof = report.mechs[name], report.profile
    reference = _floquet_curves(report, name, p, by_task)[2]
    rows = []
    for sel in p.chosen:
        ref = reference[sel.speed]
        rec = SpeedRecord.from_json(by_task[task_key(MultiplierTask(mech, sel.speed, prof.multiplier_settings()))])
        growth = SpeedRecord.from_json(by_task[task_key(SpeedTask(mech, sel.speed, prof.growth_settings()))])
        c = crosscheck.compare_multipliers(rec, ref)
        cost = c.wall_time / growth.wall_time_s if growth.wall_time_s else None
        rows.append(
            MultiplierRow(
                case=name,
                speed_rad_s=sel.speed,
                chosen_from=sel.kind,
                fem_core_state=c.reference_state,
                exudyn_state=c.exudyn_state,
                type_check=c.type_check,
                fem_core_max_multiplier=abs(c.reference[0]) if c.reference else None,
                exudyn_max_multiplier=abs(c.exudyn[0]) if c.exudyn else None,
                modulus_deviation_pct=None if c.modulus_deviation is None else 100 * c.modulus_deviation,
                fem_core_leading_moduli=_moduli(c.reference),
                exudyn_leading_moduli=_moduli(c.exudyn),
                numerical_damping=c.numerical_damping,
                resolution_per_rev=c.resolution,
                wall_time_s=c.wall_time,
                growth_wall_time_s=growth.wall_time_s,
                cost_ratio=cost,
                status=c.status,
            )
        )
    return rows


def _multiplier_checks(report, rows: list[MultiplierRow]) -> None:
    marginal = [r for r in rows if r.type_check == "marginal"]
    compared = [r for r in rows if r.type_check in ("agree", "disagree", "failed", "no estimate")]
    agree = sum(r.type_check == "agree" for r in compared)
    note = (" (+ " + ", ".join(f"{r.case} at {r.speed_rad_s:.1f} marginal" for r in marginal) + ")") if marginal else ""
    report.check(
        "Exudyn multipliers: the leading one's type (2pi / 4pi / combination) or stability as fem_core's reference",
        "every speed; a stable / unstable difference within the run's measured resolution is marginal",
        f"{agree} of {len(compared)}{note}",
        agree == len(compared),
        NUMBER,
    )
    resolved = [r for r in rows if r.modulus_deviation_pct is not None]
    if resolved:
        worst = max(resolved, key=lambda r: abs(r.modulus_deviation_pct))
        within = sum(abs(r.modulus_deviation_pct) <= 100 * crosscheck.MODULUS_TOLERANCE for r in resolved)
        report.info(
            "Exudyn multipliers: leading modulus against fem_core's where fem_core's exceeds 1.1",
            f"goal {100 * crosscheck.MODULUS_TOLERANCE:.0f} %",
            f"within it at {within} of {len(resolved)}; max {worst.modulus_deviation_pct:+.1f} % "
            f"({worst.case} at {worst.speed_rad_s:.1f} rad/s)",
            NUMBER,
        )
    stable = [r for r in rows if r.numerical_damping is not None]
    if stable:
        # where the step halving moved ln max|mu| by more than the floor, a multiplier appeared or
        # vanished with the step: listed apart, with the resolution it leaves
        settled = [r for r in stable if r.resolution_per_rev <= 2.0 * RESOLUTION_FLOOR]
        moved = [r for r in stable if r not in settled]
        damping = [r.numerical_damping for r in settled]
        text = f"{min(damping):+.1e} to {max(damping):+.1e} at {len(settled)} of {len(stable)}" if settled else "-"
        if moved:
            text += "; where the halved step moved it: " + ", ".join(
                f"{r.case} at {r.speed_rad_s:.1f} ({r.numerical_damping:+.1e}, resolution {r.resolution_per_rev:.1e})"
                for r in moved
            )
        report.info(
            "Exudyn multipliers at stable speeds: 1 - largest modulus (generalized-alpha, rho = 0.95)",
            "measured per speed",
            text,
            NUMBER,
        )
    costs = sorted(r.cost_ratio for r in rows if r.cost_ratio is not None)
    if costs:
        worst = max((r for r in rows if r.cost_ratio is not None), key=lambda r: r.cost_ratio)
        report.info(
            "Exudyn multiplier run against the growth run at the same speed: wall time",
            "goal 3 x",
            f"median {costs[len(costs) // 2]:.2f} x, max {worst.cost_ratio:.2f} x ({worst.case} at "
            f"{worst.speed_rad_s:.1f} rad/s)",
            NUMBER,
        )


def _multiplier_markdown(rows: list[MultiplierRow]) -> list[str]:
    if not rows:
        return []
    md = [
        "### Floquet multipliers: the Exudyn model's against fem_core's",
        "",
        "At the same speeds, the Exudyn model's leading Floquet multipliers per revolution "
        "(`exudyn_models/multipliers.py`): 2 x 4 perturbed copies along the first constrained modes, "
        "2 revolutions (up to 5 while the leading estimate has not converged), the Rayleigh-Ritz eigenvalues "
        "of the monodromy on the block Krylov space they span; "
        "repeated with the step halved, and what that moves ln max|mu| by (+ 0.001) is the growth the run "
        "resolves at that speed, its per-speed verdict margin (in place of the Benettin runs' fixed threshold "
        f"{STABLE_GROWTH:g} and margin {crosscheck.VERDICT_MARGIN:g}). A state is 'stable' or the leading "
        "multiplier's type: 2pi (real positive), 4pi (real negative), combination (a complex pair). At stable "
        "speeds 1 - max|mu| is how far inside the unit circle the integration puts the multipliers of an "
        "undamped model. Leading moduli: the four largest, largest first. Cost: the run's wall time over the "
        "growth run's at the same speed.",
        "",
        "| case | speed (rad/s) | fem_core | Exudyn | type | fem_core leading \\|mu\\| | Exudyn leading \\|mu\\| | "
        "deviation | 1 - max\\|mu\\| | resolution / rev | cost |",
        "|---|---:|---|---|---|---|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        dev = "-" if r.modulus_deviation_pct is None else f"{r.modulus_deviation_pct:+.2f} %"
        damping = "-" if r.numerical_damping is None else f"{r.numerical_damping:+.1e}"
        cost = "-" if r.cost_ratio is None else f"{r.cost_ratio:.2f} x"
        md.append(
            f"| {r.case} | {r.speed_rad_s:.1f} | {r.fem_core_state} | {r.exudyn_state} | {r.type_check} | "
            f"{r.fem_core_leading_moduli} | {r.exudyn_leading_moduli} | {dev} | {damping} | "
            f"{_fmt(r.resolution_per_rev, '.1e')} | {cost} |"
        )
    md += ["", "All columns: `multipliers_crosscheck.csv`.", ""]
    return md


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


def _fmt(value, spec: str = ".4f") -> str:
    return "-" if value is None or (isinstance(value, float) and not math.isfinite(value)) else format(value, spec)
