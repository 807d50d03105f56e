"""``fourbar chart``: the stability chart, critical speeds against the fictitious parameter e
(the paper's Fig. 6; docs/formulation.md section 10)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fem_core.errors import FourbarInputError
from fem_core.modal import force_analysis_scales

from .args import (
    UNITS,
    add_case,
    add_command,
    add_figure_format,
    add_units,
    case_output_dir,
    checked,
    figure_formats,
    model_inputs,
    speed_window,
)
from .caveats import euler_warning
from .model_options import (
    add_stability_model,
    knobs_text,
    modal_from_args,
)
from .output import Progress, print_json, write_csv

#: What the chart says about its modal truncation.
CHART_CONVERGENCE = (
    "whether more modes change this chart is not checked (`fourbar critical-speeds CASE` chooses its modes by "
    "convergence at e = 1 and says which ranges more modes add)"
)


def register(sub) -> None:
    p = add_command(
        sub,
        "chart",
        "stability chart: critical speeds against the fictitious parameter e (the paper's Fig. 6)",
        ["fourbar chart case2 --e-steps 51 --out results/case2"],
    )
    add_case(p)
    add_stability_model(p)
    p.add_argument("--e-steps", type=checked("e-steps", int, 1), default=101, help="values of e from 0 to 1")
    p.add_argument(
        "--speed-range",
        metavar="LO:HI",
        help="speed window (in --units; default from w1/12 to 2.5 w_m: order 24 of the first mode to "
        "beyond order 1 of the highest)",
    )
    add_units(p)
    p.add_argument("--harmonics", type=checked("harmonics", int, 1), default=33, help="N2, harmonics in the solution")
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default results/NAME)")
    add_figure_format(p)
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.set_defaults(func=cmd_chart)


def cmd_chart(args) -> int:
    from compare import plots
    from fem_core.stability import PeriodicSystem
    from fem_core.stability.chart import stability_chart

    mech, system = model_inputs(args)
    formats = figure_formats(args)
    out_dir = case_output_dir(args, mech)
    modal = modal_from_args(args, system)
    periodic = PeriodicSystem.from_modal(modal, args.coef_harmonics)
    window = _chart_window(args, modal, periodic)
    e_values = np.linspace(0.0, 1.0, args.e_steps) if args.e_steps > 1 else np.array([1.0])
    with Progress(f"{mech.name}: chart", unit="e") as bar:
        chart = stability_chart(periodic, window, e_values, args.harmonics, progress=bar.start(e_values.size))
    crit_csv = write_csv(
        out_dir / "chart_critical.csv",
        [{"e": e, "speed_rad_s": w, "period": p} for e, w, p in chart.rows_critical()],
    )
    iv_csv = write_csv(
        out_dir / "chart_intervals.csv",
        [
            {"e": e, "lower_rad_s": lo, "upper_rad_s": hi, "max_multiplier": m, "state": st}
            for e, lo, hi, m, st in chart.rows_intervals()
        ],
    )
    png = plots.stability_chart(
        chart, out_dir / "chart.png", f"{mech.name}: stability chart ({args.modes} modes)", args.units, formats
    )
    files = {
        "critical_csv": str(crit_csv),
        "intervals_csv": str(iv_csv),
        "figure_png": str(png),
        "figures": [str(f) for f in formats.paths(png)],
    }
    summary = _summary(args, mech, system, e_values, window, files)
    euler_warning(mech, np.array(window), args.units)  # the chart's speeds beyond a link's Euler load
    if args.json:
        print_json(summary)
        return 0
    _print_chart(args, mech, system, summary, e_values, window)
    print(f"wrote {', '.join(map(str, [crit_csv, iv_csv, *formats.paths(png)]))}")
    return 0


def _chart_window(args, modal, periodic) -> tuple[float, float]:
    """--speed-range, or the default window from the modal frequencies, checked against the
    lowest speed Floquet resolves (below it no interval can be judged)."""
    from fem_core.stability import Floquet
    from fem_core.stability.chart import default_window

    asked = speed_window(args)
    window = asked or default_window(modal.lam)
    floor = Floquet().min_speed(periodic)
    if window[0] < floor:
        if asked:
            raise FourbarInputError(
                f"speed-range starts at {window[0] * UNITS[args.units]:.6g} {args.units}, below the lowest speed "
                f"Floquet resolves for this system with {args.modes} modes ({floor * UNITS[args.units]:.3g} "
                f"{args.units}): no verdict is possible there"
            )
        window = (floor, window[1])
    return window


def _summary(args, mech, system, e_values, window, files) -> dict:
    return {
        "case": mech.name,
        "axial_force_scale": args.axial_force_scale,
        "force_analysis_scale": list(force_analysis_scales(args.force_analysis_scale)),  # (S_P, S_a)
        "e_steps": int(e_values.size),
        "speed_range_rad_s": list(window),
        "checked": "each interval at e judged by the Floquet multiplier at its midpoint (a chart, not a scan: "
        "use critical-speeds for the scanned ranges at e = 1)",
        "model": {
            "modes": args.modes,
            "coef_harmonics": args.coef_harmonics,
            "nfft": args.nfft,
            "harmonics": args.harmonics,
            "derivative": args.derivative,
            "element": system.element_name,
            # the chart is the paper's construction over e, at a given model; its convergence in
            # modes is not checked (critical-speeds converges its modes at e = 1)
            "modal_convergence": CHART_CONVERGENCE,
        },
        "files": files,
    }


def _print_chart(args, mech, system, summary, e_values, window) -> None:
    u = UNITS[args.units]
    values = f"{e_values.size} value{'s' if e_values.size != 1 else ''} of e"
    print(
        f"stability chart of {mech.name}, {values}, {window[0] * u:.4g} to {window[1] * u:.4g} "
        f"{args.units}{knobs_text(args.axial_force_scale, args.force_analysis_scale)}"
    )
    print(
        f"model: {args.modes} modes, N1 = {args.coef_harmonics}, N_FFT {args.nfft}, element {system.element_name}; "
        f"{CHART_CONVERGENCE}"
    )
    print(f"checked: {summary['checked']}")
