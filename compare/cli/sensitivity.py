"""``critical-speeds --sensitivity P``: d(w_c)/d(p) and the elasticity of every critical speed,
from the eigenvalue derivative of harmonic balance (docs/formulation.md section 21)."""

from __future__ import annotations

from .args import UNITS, given
from .output import print_table


def sensitivities(args, mech, analysis, parameters) -> dict:
    """d(w_c)/d(p) of the analysis' critical speeds (inside its window) for each parameter."""
    from fem_core.sensitivity import SensitivitySettings, critical_speed_sensitivities

    settings = SensitivitySettings(analysis.settings.stability, given(args, "element", None))
    window = analysis.settings.speed_range_rad_s
    out = {}
    for parameter in parameters:
        rows = critical_speed_sensitivities(mech, parameter, settings, window=None if window is None else tuple(window))
        out[parameter.name] = [
            {
                "period": r.period,
                "speed_rad_s": r.speed,
                "order": r.order,
                "derivative_rad_s_per_unit": r.derivative,
                "elasticity": r.elasticity,
            }
            for r in rows
        ]
    return out


def print_sensitivities(args, name: str, rows: list[dict]) -> None:
    u = UNITS[args.units]
    print(f"\nSensitivity to {name} (eigenvalue derivative of harmonic balance; elasticity = (p / w_c) dw_c/dp):")
    print_table(
        [("period", "s", 6), ("order", "d", 5), ("speed", ".4f", 11), ("dw_dp", ".5g", 14), ("elasticity", ".4f", 10)],
        [
            {
                "period": r["period"],
                "order": r["order"],
                "speed": r["speed_rad_s"] * u,
                "dw_dp": r["derivative_rad_s_per_unit"] * u,
                "elasticity": r["elasticity"],
            }
            for r in rows
        ],
    )
    print(f"(speed and dw_dp in {args.units}; dw_dp per SI unit of {name})")
