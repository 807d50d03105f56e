"""``fourbar design-map``: stability over (crank speed x a design parameter) for the designer
(docs/formulation.md section 21)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from compare.sweep import jsonable
from fem_core.eigen import MIN_NFFT
from fem_core.elements import DEFAULT_ELEMENT
from fem_core.errors import FourbarInputError

from .args import (
    UNITS,
    add_case,
    add_command,
    add_executor,
    add_figure_format,
    add_max_seconds,
    add_model,
    add_units,
    case_output_dir,
    checked,
    figure_formats,
    given,
    load_case,
    model_settings,
    parse_range,
    results_file,
    to_rad_s,
)
from .damping import add_damping_ratio
from .modal_check import add_model_choice, map_model, model_json, print_map_model
from .output import note, print_json, write_csv

#: Map columns are cheap (about 1 s per design at 400 speeds, 2 modes): a bound on the work.
MAX_DESIGNS = 2000
MAX_MAP_SPEEDS = 5000


def register(sub) -> None:
    p = add_command(
        sub,
        "design-map",
        "stability over crank speed and a design parameter (Floquet growth, harmonic-balance boundaries)",
        [
            "fourbar design-map my.toml --vary coupler.thickness=2e-3:8e-3:41 --speed-range 5:600:400",
            "fourbar design-map case2 --vary coupler.thickness=2e-3:4e-3:5 --vary rocker.thickness=3e-3:4e-3:2 "
            "--speed-range 10:60:200 --workers 2",
        ],
        exit_status="0 the map was computed (failed designs are listed), 1 no design could be analysed, "
        "2 bad input, 130 interrupted",
    )
    add_case(p)
    add_model(p)
    p.add_argument(
        "--vary",
        action="append",
        required=True,
        metavar="LINK.FIELD=LO:HI:N",
        help="a numeric field of the TOML and N evenly spaced values (SI units, as in the TOML); "
        "twice: one map per value of the second",
    )
    p.add_argument("--speed-range", required=True, metavar="LO:HI:N", help="N evenly spaced crank speeds (in --units)")
    add_units(p)
    p.add_argument(
        "--modes",
        type=checked("modes", int, 1),
        help="modal coordinates of every design (default: chosen by modal convergence at the first, middle and "
        "last design; the paper: 2)",
    )
    p.add_argument("--nfft", type=checked("nfft", int, MIN_NFFT), default=1024, help="crank angles of the eigen sweep")
    add_model_choice(p)
    add_max_seconds(
        p,
        "time budget of the model sequence at each sampled design (s; default 120)",
    )
    add_damping_ratio(p, "the map's growth and its safe region include it (the drawn critical speeds stay undamped)")
    p.add_argument(
        "--deflection-limit",
        type=checked("deflection-limit", float, 0.0, strict=True, below=1.0),
        default=0.01,
        metavar="FRACTION",
        help="a cell is safe only where the forced periodic response's peak deflection (of any flexible link, "
        "docs/formulation.md section 23; it peaks near resonances) stays below this fraction of the link's length "
        "(default 0.01), besides being stable and below yield where a yield strength is given; beyond a few "
        "percent the small-deflection theory itself is doubtful",
    )
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default results/NAME)")
    add_figure_format(p)
    p.add_argument(
        "--results", type=Path, metavar="FILE", help="JSON lines of the map columns: reused on a rerun when identical"
    )
    add_executor(p)
    p.add_argument("--json", action="store_true", help="print the maps as one JSON object on stdout")
    p.set_defaults(func=cmd_design_map)


def parse_vary(text: str) -> tuple[str, np.ndarray]:
    """'coupler.thickness=2e-3:8e-3:41' -> ('coupler.thickness', 41 values), checked."""
    from fem_core.design import DesignParameter

    if "=" not in text:
        raise FourbarInputError(f"vary = {text!r}: expected LINK.FIELD=LO:HI:N")
    name, spec = text.split("=", 1)
    parameter = DesignParameter.parse(name)
    parts = spec.split(":")
    try:
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except (ValueError, IndexError):
        raise FourbarInputError(f"vary = {text!r}: expected LINK.FIELD=LO:HI:N with numbers") from None
    if len(parts) != 3 or not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo or n < 2:
        raise FourbarInputError(f"vary = {text!r}: needs LO < HI (finite) and N >= 2")
    return parameter.name, np.linspace(lo, hi, n)


def _check_designs(mech, vary) -> None:
    """Before any computation: every design of ``vary`` built from the mechanism. Designs that
    cannot be (a negative thickness, a crank that cannot turn) are named in a note and listed
    as failed in the map; if none can be, the command is refused."""
    import itertools

    from fem_core.design import apply_changes

    failures, total = [], 0
    for changes in itertools.product(*[[(name, float(v)) for v in values] for name, values in vary]):
        total += 1
        try:
            apply_changes(mech, changes)
        except FourbarInputError as exc:
            failures.append(str(exc))
    if failures and len(failures) == total:
        raise FourbarInputError(f"vary: none of the {total} designs can be built (first: {failures[0]})")
    if failures:
        note(f"note: {len(failures)} of {total} designs cannot be built, listed as failed (first: {failures[0]})")


def cmd_design_map(args) -> int:
    from compare.design_map import design_maps
    from compare.sweep import make_executor
    from fem_core.design import MAP_ANALYSIS, MapSettings

    mech, vary, speeds = _map_inputs(args)
    out_dir = case_output_dir(args, mech)
    formats = figure_formats(args)
    results = results_file(args.results)
    choice, map_model_result = map_model(args, mech, vary, speeds)
    settings = MapSettings(
        replace(MAP_ANALYSIS, model=model_settings(args), coef_harmonics=choice.coef_harmonics),
        damping_ratio=args.damping_ratio or 0.0,
        element=given(args, "element", DEFAULT_ELEMENT),
    )
    executor = make_executor(args.workers, args.scheduler)
    try:
        maps, records = design_maps(mech, vary, speeds, settings, executor, results, progress="design map")
    except KeyboardInterrupt:
        executor.terminate()
        raise
    finally:
        executor.close()
    if results is not None:
        note(records.reuse_note(results))
    maps = [replace(m, deflection_limit=args.deflection_limit) for m in maps]  # `safe` is derived: no rerun
    u = UNITS[args.units]
    files = _write_maps(args, mech, maps, settings, out_dir, formats)
    summary = {
        "case": mech.name,
        "settings": settings.as_dict(),
        "speed_units_in_files": "rad/s",
        **model_json(choice),
        "modal_convergence": None if map_model_result is None else map_model_result.as_dict(),
        "maps": [m.to_json() for m in maps],
        "files": files,
        "checked": "each design: Floquet multipliers at every map speed (fixed steps, symplectic), "
        "harmonic-balance critical speeds; a band narrower than the speed spacing can fall between samples",
    }
    (out_dir / "design_map.json").write_text(json.dumps(jsonable(summary)))
    files.append(str(out_dir / "design_map.json"))
    if args.json:
        print_map_model(choice, map_model_result, args.units, u, text=False)
        print_json(summary)
    else:
        _print_maps(args, mech, maps, settings, choice, map_model_result, summary["checked"])
        print("wrote " + ", ".join(files))
    if all(len(m.failures) == m.values.size for m in maps):  # a map of failures is not a verdict
        note("error: no design of the map could be analysed (each one's reason is listed)")
        return 1
    return 0


def _map_inputs(args):
    """(mechanism, the --vary parameters and their values, the map's speeds in rad/s), checked:
    at most two different parameters, at most MAX_MAP_SPEEDS speeds and MAX_DESIGNS designs."""
    if len(args.vary) > 2:
        raise FourbarInputError(f"--vary given {len(args.vary)} times: at most two parameters")
    vary = [parse_vary(v) for v in args.vary]
    if len(vary) == 2 and vary[0][0] == vary[1][0]:
        raise FourbarInputError(f"--vary: {vary[0][0]} given twice")
    mech = load_case(args)
    if args.modes is not None:  # before any design: more modes than the base design has DOF
        from fem_core.assembly import ReducedSystem
        from fem_core.eigen import check_modes

        check_modes(ReducedSystem(mech, given(args, "element", DEFAULT_ELEMENT)), args.modes)
    _check_designs(mech, vary)
    lo, hi, n = parse_range(args.speed_range, count=True)
    if n > MAX_MAP_SPEEDS:
        raise FourbarInputError(f"speed-range = {args.speed_range!r}: at most {MAX_MAP_SPEEDS} speeds")
    designs = len(vary[0][1]) * (len(vary[1][1]) if len(vary) == 2 else 1)
    if designs > MAX_DESIGNS:
        raise FourbarInputError(f"vary: {designs} designs, at most {MAX_DESIGNS}")
    return mech, vary, to_rad_s(np.linspace(lo, hi, n), args.units, "speed-range")


def _write_maps(args, mech, maps, settings, out_dir, formats) -> list[str]:
    """Each map's figure and CSV; the paths written."""
    from compare import plots

    u = UNITS[args.units]
    files = []
    for dmap in maps:
        suffix = "" if dmap.fixed is None else f"_{dmap.fixed[0]}={dmap.fixed[1]:.6g}"
        zeta = f", damping ratio {100 * settings.damping_ratio:g} %" if settings.damping_ratio else ""
        title = f"{mech.name}: Floquet growth ({args.modes} modes{zeta})" + (
            "" if dmap.fixed is None else f", {dmap.fixed[0]} = {dmap.fixed[1]:.6g}"
        )
        png = plots.design_map(dmap, out_dir / f"design_map{suffix}.png", title, args.units, u, formats)
        csv_path = write_csv(out_dir / f"design_map{suffix}.csv", dmap.rows())
        files += [str(f) for f in formats.paths(png)] + [str(csv_path)]
    return files


def _print_maps(args, mech, maps, settings, choice, map_model_result, checked_text: str) -> None:
    """The text summary: the map's model and each map's shares, failures and fallbacks."""
    speeds, u = maps[0].speeds, UNITS[args.units]
    designs = sum(m.values.size for m in maps)
    zeta = f", modal damping ratio {settings.damping_ratio:g}" if settings.damping_ratio else ", undamped"
    print(
        f"{mech.name}: {designs} designs x {speeds.size} speeds, {speeds[0] * u:g} to {speeds[-1] * u:g} {args.units}, "
        f"{args.modes} modes, element {settings.element}{zeta}"
    )
    print(f"checked: {checked_text}")
    print_map_model(choice, map_model_result, args.units, u)
    for dmap in maps:
        head = dmap.parameter if dmap.fixed is None else f"{dmap.parameter} ({dmap.fixed[0]} = {dmap.fixed[1]:.6g})"
        resolved = dmap.resolved
        if resolved.any():
            stable = float(np.mean(~dmap.unstable[resolved]))
            print(
                f"  {head}: {100 * stable:.1f} % of the judged cells stable, {100 * np.mean(dmap.safe):.1f} % safe; "
                f"{int((~resolved).sum())} cells without a verdict (below the lowest resolved speed or a failed design)"
            )
        else:
            print(f"  {head}: no cell has a verdict (every design failed or lies below its lowest resolved speed)")
        _print_safe_limits(dmap, args.units, u)
        for value, reason in dmap.failures:
            print(f"    {dmap.parameter} = {value:.6g}: failed: {reason}")
        fewer = [(v, m) for v, m in zip(dmap.values, dmap.modes, strict=True) if 0 < m < choice.modes]
        if fewer:
            shown = ", ".join(f"{v:.6g} ({m})" for v, m in fewer)
            print(
                f"    fewer modes where the map's {choice.modes} do not track around the cycle or do not judge "
                f"its lowest speed: {shown}"
            )


def _print_safe_limits(dmap, units: str, u: float) -> None:
    """Per design, the speed up to which it is safe (stable, and within the stress and deflection
    limits) from the map's lowest speed: the designer's question."""
    from fem_core.design import DesignParameter

    unit = DesignParameter.parse(dmap.parameter).unit
    failed = {float(v) for v, _ in dmap.failures}
    lowest = dmap.speeds[0] * u

    def text(i, value, limit) -> str:
        if float(value) in failed:
            return "failed (no verdict, see below)"
        if limit is None:
            return "not safe at the lowest speed"
        after = int(np.searchsorted(dmap.speeds, limit, side="right"))
        if after >= dmap.speeds.size:
            return f"up to {limit * u:.4g} {units} (the map's top)"
        return f"up to {limit * u:.4g} {units} ({dmap.speeds[after] * u:.4g}: {dmap.why_not_safe(i, after)})"

    limits = dmap.safe_limits()
    parts = [f"{v:.6g} {unit}: {text(i, v, lim)}" for i, (v, lim) in enumerate(zip(dmap.values, limits, strict=True))]
    print(f"    safe from the lowest speed, {lowest:.4g} {units}: " + "; ".join(parts))
    print(f"    safe means {dmap.safe_rule()}; at the lowest speed: {dmap.why_not_safe_at(0)}")
