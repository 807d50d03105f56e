"""``critical-speeds``' text: the unstable regions table (adjacent ranges joined), the stable
gaps, the paper's tables where they apply, and the diagnostics."""

from __future__ import annotations

import numpy as np

from .args import UNITS
from .damping import threshold_text
from .modal_check import print_convergence
from .model_options import knobs_text
from .output import print_table
from .paper import print_table5, print_table7


def _listed(args, ranges, rows) -> list[dict]:
    """The table's rows without the ranges narrower than --min-width or growing slower than
    --min-growth (an unbounded range, or one without a scanned growth, is always listed); says
    how many it leaves out (the CSV and JSON keep every range)."""
    width, growth = args.min_width / UNITS[args.units], args.min_growth
    kept = [
        row
        for iv, row in zip(ranges, rows, strict=True)
        if (iv.upper is None or iv.width >= width)
        and not (np.isfinite(iv.max_multiplier) and np.log(iv.max_multiplier) < growth)
    ]
    if len(kept) < len(rows):
        print(
            f"  ({len(rows) - len(kept)} of {len(rows)} rows not listed: narrower than {args.min_width:g} "
            f"{args.units} (--min-width) or growing by less than {growth:g} per revolution (--min-growth); the CSV "
            "and JSON have every range)"
        )
    return kept


def _print_stable_gaps(gaps, units: str, u: float) -> None:
    """The stable stretches between the unstable regions, widest first (touching gaps joined,
    fem_core.stability.regions; the CSV and JSON keep each gap): the speeds a designer can run at."""
    from fem_core.stability.regions import stable_regions

    joined = stable_regions(gaps)
    note = f" ({len(gaps)} gaps, touching ones joined)" if len(joined) < len(gaps) else ""
    print(f"\nStable gaps ({units}), widest first{note}:")
    rows = [
        {
            "lower": iv.lower * u,
            "upper": None if iv.upper is None else iv.upper * u,
            "width": None if iv.upper is None else iv.width * u,
            "bounds": f"{iv.lower_period} / {iv.upper_period or '-'}" + _inside(iv),
        }
        for iv in sorted(joined, key=lambda iv: -(np.inf if iv.upper is None else iv.width))
    ]
    print_table([("lower", ".4f", 11), ("upper", ".4f", 11), ("width", ".4g", 10), ("bounds", "s", 25)], rows)


def print_critical_speeds(args, system, analysis, out, thresholds=None, check=None, choice=None) -> None:
    from fem_core.stability.regions import unstable_regions

    u = UNITS[args.units]
    ranges = analysis.unstable_ranges
    regions = unstable_regions(ranges)
    used = analysis.settings.stability  # what the analysis was computed with
    print(
        f"{system.describe()}; {used.modes} modes, N_FFT {used.model.n_fft}, N2 = {used.harmonics}, "
        f"N1 = {used.coef_harmonics}{knobs_text(used.model.axial_force_scale, used.model.force_analysis_scale)}"
    )
    print(
        f"critical speeds: {len(out['critical_speeds_rad_s']['2pi'])} of period 2 pi, "
        f"{len(out['critical_speeds_rad_s']['4pi'])} of period 4 pi; {len(ranges)} unstable ranges "
        f"({len(analysis.combination_ranges)} found by the Floquet scan only), {len(analysis.stable_gaps)} stable gaps"
    )
    print(f"checked: {analysis.describe_check()}")
    _print_model_check(args, check, choice, u)
    print(f"\nUnstable ranges ({args.units}):")
    if analysis.combination_ranges:
        print(
            "  (bounds: critical speeds of harmonic balance, 2pi / 4pi; 'combination': an edge found by the Floquet "
            "scan where a complex pair of multipliers leaves the unit circle, two modes resonating together; "
            "order and link of such a band are those of the interval it lies in)"
        )
    columns = [
        ("order", "s", 5),
        ("lower", ".4f", 11),
        ("upper", ".4f", 11),
        ("bounds", "s", 25),
        ("type", "s", 11),
        ("width", ".4g", 10),
        ("link", "s", 8),
        ("max|mu|", ".6g", 10),
        ("growth/rev", ".3g", 10),
    ]
    _print_joined(regions, ranges)
    calls = [region_order_call(analysis.critical, r) for r in regions]
    _print_ambiguous(calls, u, args.units)
    rows = [_range_row(r, u, call) for r, call in zip(regions, calls, strict=True)]
    if thresholds is not None:
        if thresholds:
            print(
                "  (zeta supp. %: the modal damping ratio that suppresses the range, max|mu| <= 1 at every speed of "
                f"it; '>{100 * thresholds[0].max_ratio:g}' if none up to that does)"
            )
        columns.append(("zeta supp. %", "s", 12))
        by_part = dict(zip(map(id, ranges), thresholds, strict=True))
        for row, region in zip(rows, regions, strict=True):
            row["zeta supp. %"] = threshold_text(_region_threshold([by_part[id(p)] for p in region.parts]))
    print_table(columns, _listed(args, regions, rows))
    _print_stable_gaps(analysis.stable_gaps, args.units, u)
    if "paper_table5" in out:
        print_table5(out["paper_table5"])
    if "paper_table7" in out:
        print_table7(out["paper_table7"])
    _print_diagnostics(out["diagnostics"], args.units, u)


def _print_model_check(args, check, choice, u: float) -> None:
    """The line on the modes: the model sequence's choice, the check of a given model, or none."""
    if choice is not None and choice.convergence is not None:
        print_convergence(choice, args.units, u)
    elif check is not None:
        print(choice.describe() if choice is not None else "")
        print(check.describe(args.units, u))
    elif args.check_modes:
        print(f"modal check: none ({args.modes} modes, at least the --check-modes {args.check_modes} it would use)")
    else:
        print("modal check: none (--check-modes 0): whether more modes change these verdicts is not known")


def _print_diagnostics(d: dict, units: str, u: float) -> None:
    """The links' axial-force margins and the first mode's Mathieu parameters."""
    print()
    for name, m in sorted(d["links"].items(), key=lambda item: item[1]["euler_speed_rad_s"]):
        reached = (
            f"reached at w2 = {m['euler_speed_rad_s'] * u:.1f} {units}"
            if np.isfinite(m["euler_speed_rad_s"])
            else "never reached (no compression)"
        )
        print(
            f"{name.capitalize()}: peak rigid-body compression {m['peak_compression_per_w2_N_s2']:.5g} N s^2 x w2^2, "
            f"Euler load {m['euler_load_N']:.4g} N, {reached}"
        )
    print("one-mode Mathieu parameters (first tongue near a = 1; a < 0 means buckled):")
    print(
        "  " + ", ".join(f"w2 = {m['speed_rad_s']:g}: a = {m['a']:.3g}, q = {m['q']:.3g}" for m in d["mathieu_mode1"])
    )


def _print_joined(regions, ranges) -> None:
    joined = sum(len(r.interior) for r in regions)
    if joined:
        print(
            f"  ({len(ranges)} ranges in {len(regions)} rows: {joined} critical speed(s) lie inside an unstable "
            "region, where one tongue ends and another goes on, and join the ranges on either side ('+N inside'); "
            "order, type and link are those of the part with the largest max|mu|; the CSV (column region) and the "
            "JSON (unstable_regions) have every part)"
        )


def _region_threshold(parts):
    """A region is suppressed once every part is: the largest of its parts' thresholds (a part
    that no ratio suppresses decides)."""
    return max(parts, key=lambda th: np.inf if th.damping_ratio is None else th.damping_ratio)


def region_order_call(critical, region):
    """(critical speed, OrderCall) behind a region's order, or None. A 2pi or 4pi region takes
    it from the critical speed of its own period, among its bounds and the speeds inside it,
    nearest its peak: the solution at that edge is the tongue's. A combination region (no
    periodic solution bounds it) takes that of the interval its dominant part lies in."""
    bounds = [(region.lower, region.lower_period)]
    bounds += [(p.upper, p.upper_period) for p in region.parts[:-1]]
    bounds += [] if region.upper is None else [(region.upper, region.upper_period)]
    own = [w for w, period in bounds if period == region.kind]
    if own:
        source = min(own, key=lambda w: abs(np.log(w / region.peak.peak_speed)))
    else:
        source = critical.order_source(region.peak.lower)
    call = None if source is None else critical.order_call(source)
    return None if call is None else (source, call)


def _print_ambiguous(calls, u: float, units: str) -> None:
    shown = [
        f"{w * u:.2f} {units}: {c.order} or {c.runner_up} ({c.energy_ratio:.2f})"
        for w, c in filter(None, calls)
        if c.ambiguous
    ]
    print(
        "  (order: twice the index of the harmonic with the most energy in the periodic solution at the critical "
        "speed of the row's own period nearest its peak (a combination row: where its interval starts)"
        + (
            f"; '?': the next harmonic has at least half as much, so either order fits: {'; '.join(shown)})"
            if shown
            else ")"
        )
    )


def _range_row(iv, u: float, call=None) -> dict:
    """A row of the text table, of an unstable region (fem_core.stability.regions);
    ``call``: region_order_call's, which marks an ambiguous order with '?'."""
    upper = "unbounded" if iv.upper is None else iv.upper * u
    order = iv.order if call is None else call[1].order
    return {
        "order": f"{order}?" if call is not None and call[1].ambiguous else str(order),
        "lower": iv.lower * u,
        "upper": upper,
        "bounds": f"{iv.lower_period}/{iv.upper_period or 'unbounded'}" + _inside(iv),
        "type": iv.kind,
        "width": None if iv.upper is None else iv.width * u,
        "link": iv.predominant_link,
        "max|mu|": iv.max_multiplier,
        "growth/rev": float(np.log(iv.max_multiplier)),
    }


def _inside(region) -> str:
    """' +N inside' for a region that joins N + 1 bands, '' for one band."""
    inside = len(region.interior)
    return f" +{inside} inside" if inside else ""
