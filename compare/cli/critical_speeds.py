"""``fourbar critical-speeds``: the critical running speeds by harmonic balance, every interval
judged by a Floquet scan, the model chosen by modal convergence (docs/formulation.md sections
8-12)."""

from __future__ import annotations

import numpy as np

from fem_core.errors import FourbarInputError

from .args import (
    UNITS,
    add_case,
    add_command,
    add_json_csv,
    add_max_seconds,
    add_units,
    checked,
    given,
    model_inputs,
    speed_window,
    stability_settings,
    writable_file,
)
from .caveats import analysed_top, resolution_warning, warn_where_doubtful
from .critical_speeds_text import print_critical_speeds, region_order_call
from .damping import (
    add_damping_ratio,
    add_suppression,
    critical_speeds_damping,
    print_damped,
)
from .modal_check import (
    ModelChoice,
    add_model_choice,
    choose_model,
    critical_speeds_check,
    settle_paper_options,
)
from .model_options import (
    add_stability_model,
    modal_of,
)
from .output import Progress, note, print_json, write_csv
from .paper import is_paper_case
from .sensitivity import print_sensitivities, sensitivities


def register(sub) -> None:
    p = add_command(
        sub,
        "critical-speeds",
        "critical running speeds and the unstable ranges (harmonic balance + Floquet scan)",
        [
            "fourbar critical-speeds case2",
            "fourbar critical-speeds my.toml --speed-range 100:400 --csv ranges.csv",
            "fourbar critical-speeds case3 --speed-range 300:6000 --units rpm --json",
        ],
    )
    add_case(p)
    add_stability_model(p, modes=None)
    p.add_argument("--harmonics", type=checked("harmonics", int, 1), default=33, help="N2, harmonics in the solution")
    p.add_argument(
        "--speed-range",
        metavar="LO:HI",
        help="analyse only this window (in --units); default: from the lowest critical speed of the 2-mode model "
        "to twice its highest",
    )
    add_units(p)
    p.add_argument(
        "--scan-resolution",
        type=checked("scan-resolution", float, 1e-5, maximum=10.0),
        default=0.05,
        metavar="PERCENT",
        help="grid spacing of the Floquet scan of every interval, percent of speed",
    )
    p.add_argument(
        "--sensitivity",
        action="append",
        metavar="LINK.FIELD",
        help="also d(w_c)/d(p) of every critical speed for this numeric field of the TOML (e.g. "
        "coupler.thickness; repeatable), from the eigenvalue derivative of harmonic balance",
    )
    add_suppression(p)
    add_damping_ratio(p, "scan every range again with it and print the parts that survive")
    p.add_argument(
        "--min-width",
        type=checked("min-width", float, 0.0),
        default=0.0,
        metavar="W",
        help="list only unstable ranges at least W wide (in --units) in the text table; the CSV and JSON keep all",
    )
    p.add_argument(
        "--min-growth",
        type=checked("min-growth", float, 0.0),
        default=0.0,
        metavar="G",
        help="list only unstable ranges whose growth reaches G per revolution (ln max|mu|) in the text table",
    )
    add_model_choice(p)
    add_max_seconds(
        p,
        "time budget of the model sequence (s; default 120): a model that would exceed it ends the sequence; "
        "also the Floquet scan's: one estimated to take longer is refused before it starts",
    )
    add_json_csv(p)
    p.set_defaults(func=cmd_critical_speeds)


def cmd_critical_speeds(args) -> int:
    from fem_core.design import DesignParameter

    parameters = [DesignParameter.parse(text) for text in args.sensitivity or []]
    if parameters and (args.axial_force_scale != 1.0 or args.force_analysis_scale != 1.0):
        raise FourbarInputError("--sensitivity: only of the physical model (research knobs at 1)")
    mech, system = model_inputs(args)
    writable_file(args.csv, "csv")
    analysis, out, choice = critical_speeds_result(args, mech, system)
    check = critical_speeds_check(args, system, analysis, choice, mech.name)
    if check is not None:
        out["modal_check"] = check.as_dict()
    damping = critical_speeds_damping(args, mech, analysis)
    damping.add_to_json(out)
    if parameters:
        out["sensitivities"] = sensitivities(args, mech, analysis, parameters)
    u = UNITS[args.units]
    thresholds = dict(zip(map(id, analysis.unstable_ranges), damping.thresholds or [], strict=False))
    rows = [_band_row(iv, u, args.units, thresholds, args.suppression) for iv in analysis.intervals]
    _add_regions(rows, analysis)
    comment = [choice.describe(), *_convergence_lines(choice, check, args.units, u)]
    if damping.surviving is not None:
        _add_surviving(rows, analysis.intervals, damping.surviving, args.units, u)
        tag = args.units.replace("/", "_")
        comment.append(f"surviving_damped_{tag}: the parts unstable with modal damping ratio {args.damping_ratio:g}")
    write_csv(args.csv, rows, comment=comment)
    if args.json:
        print_json(out)
    else:
        print_critical_speeds(args, system, analysis, out, damping.thresholds, check, choice)
        print_damped(args, damping)
        for name, rows in out.get("sensitivities", {}).items():
            print_sensitivities(args, name, rows)
    if check is not None and check.holds is False:
        note(
            f"warning: {args.modes} modes are not enough here: with {check.check_modes} the verdicts change in "
            f"{len(check.bands)} band(s) (see 'modal check')"
        )
    elif check is not None and check.holds is None:
        note(f"warning: whether more than {args.modes} modes change these verdicts is not known (see 'modal check')")
    warn_where_doubtful(mech, [analysed_top(analysis)], args.units)
    return 0


def _convergence_lines(choice: ModelChoice, check, units: str, scale: float) -> list[str]:
    """What was done about the modes, for the CSV's header comment."""
    if choice.convergence is not None:
        return [choice.convergence.describe(units, scale)]
    return [check.describe(units, scale)] if check is not None else ["modal check: none"]


def _converged_window(args, system, window):
    """The window of a converged analysis: the one asked for, else the 2-mode model's default
    (from its lowest critical speed to twice its highest, from where it is resolved)."""
    from fem_core.stability import Floquet
    from fem_core.stability.harmonic_balance import HarmonicBalance
    from fem_core.stability.modal_convergence import FIRST_MODES

    from .modal_check import family_of

    _, periodic = family_of(args, system).build(FIRST_MODES)
    floor = Floquet().min_speed(periodic)
    if window is not None:
        if window[0] < floor:
            raise FourbarInputError(
                f"speed-range starts at {window[0] * UNITS[args.units]:.6g} {args.units}, below the lowest speed "
                f"Floquet resolves for this system with {FIRST_MODES} modes ({floor * UNITS[args.units]:.3g} "
                f"{args.units}): no verdict is possible there"
            )
        return window
    speeds = HarmonicBalance(args.harmonics, periodic.n_harmonics).critical_speeds(periodic).merged()[0]
    if not speeds.size:
        raise FourbarInputError("no critical speed found: give --speed-range")
    return max(float(speeds[0]), floor), 2.0 * float(speeds[-1])


def _resolved(choice: ModelChoice, window):
    """The window clipped to the lowest speed the chosen model resolves (a note says so)."""
    from fem_core.stability import Floquet

    if choice.periodic is None:
        return window
    floor = Floquet().min_speed(choice.periodic)
    if window[0] >= floor:
        return window
    if floor >= window[1]:
        raise FourbarInputError(
            f"speed-range: the {choice.modes}-mode model resolves nothing below {floor:.4g} rad/s, above the window"
        )
    note(f"below {floor:.4g} rad/s the {choice.modes}-mode model is not resolved: the analysis starts there")
    return floor, window[1]


#: A scan estimated to take longer than this (s) says so before it starts.
SCAN_NOTE_SECONDS = 20.0


def _check_scan_cost(args, modal, window) -> None:
    """The Floquet scan's estimated time over ``window`` at --scan-resolution (its grid; the
    bisection of the edges adds to it): a note when it is long, a refusal beyond --max-seconds."""
    from fem_core.stability import PeriodicSystem
    from fem_core.stability.modal_convergence import estimate_seconds
    from fem_core.stability.scan import grid

    if window is None:  # the default window follows from harmonic balance, inside the analysis
        return
    speeds = grid(window[0], window[1], args.scan_resolution / 100.0)
    seconds = estimate_seconds(PeriodicSystem.from_modal(modal, args.coef_harmonics), speeds)
    budget = given(args, "max_seconds", None)
    if budget is not None and seconds > budget:
        raise FourbarInputError(
            f"max-seconds = {budget:g}: the Floquet scan of up to {speeds.size} speeds with {args.modes} modes would "
            f"take about {seconds:.3g} s for its grid alone; raise --max-seconds, coarsen --scan-resolution or "
            "narrow --speed-range"
        )
    if seconds > SCAN_NOTE_SECONDS:
        note(
            f"the Floquet scan of up to {speeds.size} speeds with {args.modes} modes: about {seconds:.3g} s for its "
            "grid, and the bisection of its edges adds to it"
        )


def critical_speeds_result(args, mech, system):
    """The stability analysis of ``critical-speeds``, its JSON object and the model choice."""
    from compare import paper
    from fem_core.settings import ScanSettings
    from fem_core.stability.analysis import stability_analysis
    from fem_core.stability.regions import unstable_regions

    window = speed_window(args)
    settle_paper_options(args)
    if not args.paper and args.modes is None:
        window = _converged_window(args, system, window)
    choice = choose_model(args, system, mech.name, window=window)
    if choice.kind == "converged":
        window = _resolved(choice, window)
    modal = choice.modal or modal_of(args, system)  # its resolution warning comes with the analysis
    _check_scan_cost(args, modal, window)
    with Progress(f"{mech.name}: Floquet scan") as bar:
        settings = stability_settings(args, ScanSettings(resolution=args.scan_resolution / 100.0))
        analysis = stability_analysis(system, settings, modal, speed_range=window, progress=bar.start)

    def inside(w):
        return window is None or window[0] <= w <= window[1]

    crit = analysis.critical
    resolution = resolution_warning(analysis.modal, args.coef_harmonics)
    out = {
        "case": mech.name,
        "settings": {
            **analysis.settings.as_dict(),
            "lagrangian_defect": analysis.modal.lagrangian_defect,
            "coefficient_resolution": resolution,
        },
        "checked": analysis.describe_check(),
        "model": {"modes": choice.modes, "coef_harmonics": choice.coef_harmonics, "chosen": choice.kind},
        "modal_convergence": None if choice.convergence is None else choice.convergence.as_dict(),
        "critical_speeds_rad_s": {
            "2pi": [float(w) for w in crit.period_2pi if inside(w)],
            "4pi": [float(w) for w in crit.period_4pi if inside(w)],
        },
        "unstable_ranges": [iv.as_dict() for iv in analysis.unstable_ranges],
        # the text table's rows: adjacent ranges joined (fem_core.stability.regions)
        "unstable_regions": _regions_json(analysis, unstable_regions(analysis.unstable_ranges)),
        "stable_gaps": [iv.as_dict() for iv in analysis.stable_gaps],
        "diagnostics": _diagnostics(mech, analysis),
    }
    # the paper's tables, for the paper's own mechanisms (any mesh) in the paper's setting
    if args.paper and window is None and is_paper_case(mech, "case2"):
        out["paper_table5"] = paper.table5_comparison(analysis)
    if args.paper and window is None and is_paper_case(mech, "case4"):
        out["paper_table7"] = paper.table7_comparison(analysis)
    return analysis, out, choice


def _diagnostics(mech, analysis) -> dict:
    """The axial-force margins of every flexible link (the coupler's keys kept at the top) and
    the first mode's Mathieu parameters at a few speeds."""
    from fem_core.mechanism import LINK_NAMES
    from fem_core.stability.diagnostics import axial_force_margin, mathieu_parameters

    margin = axial_force_margin(mech)
    probe = np.array([40.0, 60.0, 90.0, 120.0, 200.0, 465.0])
    a, q = mathieu_parameters(analysis.modal, probe)
    return {
        "coupler_peak_compression_per_w2_N_s2": margin.peak_compression_per_w2,
        "coupler_euler_load_N": margin.euler_load,
        "coupler_euler_speed_rad_s": margin.euler_speed,
        # every flexible link (a thin rocker can buckle first)
        "links": {
            m.link: {
                "peak_compression_per_w2_N_s2": m.peak_compression_per_w2,
                "euler_load_N": m.euler_load,
                "euler_speed_rad_s": m.euler_speed,
            }
            for m in (axial_force_margin(mech, name) for name in LINK_NAMES if not getattr(mech, name).rigid)
        },
        "mathieu_mode1": [
            {"speed_rad_s": float(w), "a": float(ai), "q": float(qi)} for w, ai, qi in zip(probe, a, q, strict=True)
        ],
    }


def _regions_json(analysis, regions) -> list[dict]:
    """Each region's dict, with how its order was decided (the critical speed it comes from, the
    runner-up harmonic's order and energy ratio, ambiguous at 0.5 or more)."""
    index_of = {id(iv): k for k, iv in enumerate(analysis.unstable_ranges)}
    out = []
    for r in regions:
        found = region_order_call(analysis.critical, r)
        order = {"order_from_rad_s": None, "order_runner_up": None, "order_energy_ratio": None}
        if found is not None:
            order = {
                "order_from_rad_s": found[0],
                "order_runner_up": found[1].runner_up,
                "order_energy_ratio": found[1].energy_ratio,
            }
        entry = {**r.as_dict(index_of), **order, "order_ambiguous": bool(found and found[1].ambiguous)}
        if found is not None:
            entry["order"] = found[1].order  # as the text table's (its own period's edge)
        out.append(entry)
    return out


def _add_regions(rows, analysis) -> None:
    """The CSV's ``region`` column: the number of the unstable region (fem_core.stability.regions)
    each unstable range belongs to, as the text table lists them; empty for a stable gap."""
    from fem_core.stability.regions import unstable_regions

    region_of = {id(p): k + 1 for k, r in enumerate(unstable_regions(analysis.unstable_ranges)) for p in r.parts}
    for row, iv in zip(rows, analysis.intervals, strict=True):
        row["region"] = region_of.get(id(iv))


def _add_surviving(rows, intervals, surviving, units: str, u: float) -> None:
    """The CSV's column of the parts of each unstable range that stay unstable with the damping
    ratio (damped bounds, 'lo-hi; lo-hi' in ``units``; empty where damping suppresses it)."""
    parts = {id(s.range): s.parts for s in surviving}
    column = f"surviving_damped_{units.replace('/', '_')}"
    for row, iv in zip(rows, intervals, strict=True):
        found = parts.get(id(iv))
        row[column] = None if found is None else "; ".join(_part_text(b, u) for b in found)


def _part_text(band, u: float) -> str:
    return f"{band.lower * u:.6g}-" + ("unbounded" if band.upper is None else f"{band.upper * u:.6g}")


def _band_row(iv, u: float, units: str, thresholds=None, suppression: bool = False) -> dict:
    tag = units.replace("/", "_")
    extra = {}
    if suppression:
        th = (thresholds or {}).get(id(iv))
        extra["suppression_damping_ratio"] = None if th is None else th.damping_ratio
    return {"state": "unstable" if iv.unstable else "stable", **iv.fields(tag, u), **extra}
