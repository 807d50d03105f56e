"""Section 5's Floquet multipliers: the Exudyn model's leading multipliers at the growth speeds
against fem_core's reference (their type, moduli, numerical damping and resolution), and the
reference's Floquet curves and multipliers read from the sweep's curve chunks."""

from __future__ import annotations

import math

from exudyn_models.growth import STABLE_GROWTH
from exudyn_models.multiplier_records import RESOLUTION_FLOOR
from exudyn_models.records import SpeedRecord
from exudyn_models.tasks import MultiplierTask, SpeedTask

from ... import crosscheck
from ..plan import FloquetCurveRecord, curve_tasks, task_key
from ..rows import MultiplierRow

NUMBER = "5"


def floquet_curves(report, name, p, by_task) -> tuple[dict, dict, dict]:
    """fem_core's reference and paper-setting growth by speed, and the reference's multipliers
    (complex, largest modulus first; NaN where the chunk failed), from the curve chunks' records."""
    reference, paper_method, multipliers = {}, {}, {}
    for t in curve_tasks(report.profile, report.mechs[name], p.floquet_speeds()):
        rec = FloquetCurveRecord.from_json(by_task[task_key(t)], len(t.speeds))
        reference.update(zip(t.speeds, rec.reference, strict=True))
        paper_method.update(zip(t.speeds, rec.paper_method, strict=True))
        multipliers.update(zip(t.speeds, rec.reference_multipliers, strict=True))
    return reference, paper_method, multipliers


def _moduli(values) -> str:
    return "; ".join(f"{abs(m):.5g}" for m in values)


def multiplier_rows(report, name, p, by_task, reference: dict) -> list[MultiplierRow]:
    """One case's multiplier rows: each chosen speed's Exudyn multiplier record against the
    reference's multipliers there (``reference``: by speed, from :func:`floquet_curves`), with
    the cost against the growth run at the same speed."""
    mech, prof = report.mechs[name], report.profile
    rows = []
    for sel in p.chosen:
        ref = reference[sel.speed]
        rec = SpeedRecord.from_json(by_task[task_key(MultiplierTask(mech, sel.speed, prof.multiplier_settings()))])
        growth_key = task_key(SpeedTask(mech, sel.speed, prof.growth_settings()))
        growth = SpeedRecord.from_json(by_task[growth_key]) if growth_key in by_task else None
        c = crosscheck.compare_multipliers(rec, ref)
        cost = c.wall_time / growth.wall_time_s if growth is not None and growth.wall_time_s else None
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
                growth_wall_time_s=None if growth is None else growth.wall_time_s,
                cost_ratio=cost,
                status=c.status,
            )
        )
    return rows


def multiplier_checks(report, rows: list[MultiplierRow]) -> None:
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


def multiplier_markdown(rows: list[MultiplierRow]) -> list[str]:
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
            f"{fmt(r.resolution_per_rev, '.1e')} | {cost} |"
        )
    md += ["", "All columns: `multipliers_crosscheck.csv`.", ""]
    return md


def fmt(value, spec: str = ".4f") -> str:
    return "-" if value is None or (isinstance(value, float) and not math.isfinite(value)) else format(value, spec)
