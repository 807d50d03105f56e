"""Section 6: validity of the linear theory, the full Exudyn model (no cancellation loads) at
evenly spaced speeds: deflection, compression, bounded or not."""

from __future__ import annotations

from exudyn_models.records import SpeedRecord
from exudyn_models.tasks import SpeedTask

from ..plan import task_key
from ..rows import ValidityRow

NUMBER = "6"
TITLE = "6 Validity of the linear theory (full model)"


def validity_rows(report, name: str, speeds, by_task) -> list[ValidityRow]:
    mech, rows = report.mechs[name], []
    for w in speeds:
        rec = SpeedRecord.from_json(by_task[task_key(SpeedTask(mech, float(w), report.profile.validity_settings()))])
        rows.append(
            ValidityRow(
                case=name,
                speed_rad_s=float(w),
                peak_deflection_m=rec.peak_deflection_m,
                peak_deflection_ratio=rec.peak_deflection_ratio,
                peak_compression_ratio=rec.peak_compression_ratio,
                bounded=rec.bounded,
                small=rec.small,
                growth_per_revolution=rec.growth_per_revolution,
                status=rec.status,
            )
        )
    return rows


def plot_points(rows: list[ValidityRow]) -> list[tuple]:
    """(speed, deflection ratio, compression ratio, state code) for the lower figure panels."""
    return [
        (r.speed_rad_s, _nan(r.peak_deflection_ratio), _nan(r.peak_compression_ratio), _state_code(r)) for r in rows
    ]


def validity_section(report, rows: list[ValidityRow]) -> None:
    small = sum(1 for r in rows if r.small)
    bounded = sum(1 for r in rows if r.bounded)
    failed = sum(1 for r in rows if r.status != "ok" or r.bounded is None)
    report.info(
        "Full model: speeds with bounded motion below 1 % deflection (validity map)",
        "informational",
        f"{small} of {len(rows)} ({bounded} bounded, {failed} solver failures without a verdict)",
        NUMBER,
    )
    md = [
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
    for r in rows:
        md.append(
            f"| {r.case} | {r.speed_rad_s:.1f} | {1e3 * _nan(r.peak_deflection_m):.3g} | "
            f"{_nan(r.peak_deflection_ratio):.4f} | {_nan(r.peak_compression_ratio):.3g} | "
            f"{_validity_state(r.bounded, r.status)} | {r.status} |"
        )
    md.append("")
    report.writer.add(TITLE, "\n".join(md))


def _validity_state(bounded, status) -> str:
    if status != "ok" or bounded is None:
        return "failed (no verdict)"
    return "bounded" if bounded else "unbounded"


def _state_code(row: ValidityRow) -> float:
    """1 bounded, 0 unbounded, NaN for a run that failed (no physical verdict)."""
    if row.status != "ok" or row.bounded is None:
        return float("nan")
    return float(bool(row.bounded))


def _nan(value) -> float:
    return float("nan") if value is None else float(value)
