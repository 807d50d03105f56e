"""The ``fourbar`` command line.

Every subcommand takes a case (a built-in name ``case1`` .. ``case4`` or a TOML path). Bad input
ends with one line ``fourbar: error: ...`` on stderr and exit status 2, never a traceback.
SI units inside; Hz, rpm and degrees only here at the edge.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from fem_core.elements import DEFAULT_ELEMENT, get_element
from fem_core.errors import FourbarInputError
from fem_core.mechanism import BUILTIN_CASES, Mechanism, load_mechanism


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (exit status 2)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def parse_mesh(text: str) -> tuple[int, int, int]:
    parts = text.split(",")
    try:
        mesh = tuple(int(p) for p in parts)
    except ValueError:
        raise FourbarInputError(f"mesh = {text!r}: needs three comma-separated whole numbers, e.g. 2,4,4") from None
    if len(mesh) != 3:
        raise FourbarInputError(f"mesh = {text!r}: needs three element counts (crank,coupler,rocker)")
    return mesh


def load_case(args) -> Mechanism:
    mech = load_mechanism(args.case)
    if getattr(args, "mesh", None):
        mech = mech.with_mesh(parse_mesh(args.mesh))
    return mech


def _positive_int(name: str):
    def convert(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be a whole number") from None
        if value < 1:
            raise argparse.ArgumentTypeError(f"{name} = {value}: must be at least 1")
        return value

    return convert


def _non_negative(name: str):
    def convert(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be a number") from None
        if not np.isfinite(value) or value < 0.0:
            raise argparse.ArgumentTypeError(f"{name} = {value!r}: must be zero or positive")
        return value

    return convert


def _add_exudyn_run(p, revolutions: int):
    """Options of an Exudyn sweep over crank speeds."""
    p.add_argument(
        "--elements-per-link",
        type=_positive_int("elements-per-link"),
        default=8,
        help="ANCF elements per flexible link (Exudyn; default 8)",
    )
    p.add_argument(
        "--revolutions",
        type=_positive_int("revolutions"),
        default=revolutions,
        help=f"measured crank revolutions per Exudyn run (default {revolutions}; stable speeds extend to 40)",
    )
    p.add_argument("--workers", type=_positive_int("workers"), help="worker processes (default: number of cores)")
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on a Dask cluster: tcp://HOST:PORT, or 'local' (a LocalCluster)"
    )
    p.add_argument(
        "--results",
        type=Path,
        metavar="FILE.jsonl",
        help="append each speed's result as it finishes; speeds already in the file are skipped",
    )


def _add_case(p):
    p.add_argument("case", help="built-in case (case1..case4) or path to a mechanism TOML file")


def _add_model(p, element=True):
    p.add_argument("--mesh", metavar="N2,N3,N4", help="elements per link (crank,coupler,rocker)")
    if element:
        p.add_argument("--element", default=DEFAULT_ELEMENT, help=f"element formulation (default {DEFAULT_ELEMENT})")


GROWTH_METHODS = ("floquet-modal", "floquet-nodal", "exudyn")
RPM_PER_RAD_S = 60.0 / (2.0 * np.pi)


def _add_stability_model(p):
    _add_model(p)
    p.add_argument("--modes", type=_positive_int("modes"), default=2, help="modal coordinates (default 2)")
    p.add_argument("--nfft", type=_positive_int("nfft"), default=1024)
    p.add_argument(
        "--coef-harmonics",
        type=_positive_int("coef-harmonics"),
        default=16,
        help="N1, harmonics kept in Lambda, C, P (default 16, the paper's)",
    )
    p.add_argument(
        "--derivative", choices=("five-point", "spectral"), default="five-point", help="phi2-derivatives of the modes"
    )
    p.add_argument(
        "--axial-force-scale",
        type=float,
        default=1.0,
        metavar="S",
        help="research knob: scale the rigid-body axial force N(x) by S (1 = physical)",
    )


def parse_range(text: str, name: str = "speed-range", with_count: bool = False):
    """'LO:HI' (or 'LO:HI:N') into floats (and a count), checked."""
    parts = text.split(":")
    want = 3 if with_count else 2
    form = "LO:HI:N" if with_count else "LO:HI"
    if len(parts) != want:
        raise FourbarInputError(f"{name} = {text!r}: expected {form}")
    try:
        lo, hi = float(parts[0]), float(parts[1])
        count = int(parts[2]) if with_count else None
    except ValueError:
        raise FourbarInputError(f"{name} = {text!r}: expected numbers as {form}") from None
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo <= 0.0 or hi <= lo:
        raise FourbarInputError(f"{name} = {text!r}: needs 0 < LO < HI (the range is empty)")
    if with_count:
        if count < 1:
            raise FourbarInputError(f"{name} = {text!r}: N must be at least 1")
        return lo, hi, count
    return lo, hi


def _stability_inputs(args):
    from fem_core.assembly import ReducedSystem

    mech = load_case(args)
    get_element(args.element)
    if not np.isfinite(args.axial_force_scale):
        raise FourbarInputError(f"axial-force-scale = {args.axial_force_scale!r}: must be finite")
    return mech, ReducedSystem(mech, args.element)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="fourbar", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("frequencies", help="natural frequencies at crank angles")
    _add_case(p)
    p.add_argument(
        "--phi2",
        type=float,
        nargs="+",
        default=[0.0, 90.0],
        metavar="DEG",
        help="crank angles in degrees (default 0 90)",
    )
    _add_model(p)
    p.add_argument("--modes", type=_positive_int("modes"), default=10)
    p.add_argument(
        "--engine", choices=("fem_core", "exudyn"), default="fem_core", help="fem_core (default) or Exudyn ANCF"
    )
    p.add_argument(
        "--elements-per-link",
        type=_positive_int("elements-per-link"),
        default=8,
        help="ANCF elements per flexible link (--engine exudyn; default 8)",
    )
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=cmd_frequencies)

    p = sub.add_parser("sweep", help="frequencies over the crank cycle, harmonics, Fig. 5")
    _add_case(p)
    p.add_argument("--nfft", type=_positive_int("nfft"), default=1024)
    p.add_argument("--modes", type=_positive_int("modes"), default=10)
    _add_model(p)
    p.add_argument("--orders", type=_positive_int("orders"), default=33, help="harmonic orders to write")
    p.add_argument("--out", type=Path, help="output folder (default results/CASE)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("critical-speeds", help="critical running speeds and Floquet-classified ranges")
    _add_case(p)
    _add_stability_model(p)
    p.add_argument("--harmonics", type=_positive_int("harmonics"), default=33, help="N2, harmonics in the solution")
    p.add_argument("--speed-range", metavar="LO:HI", help="only report speeds in this range")
    p.add_argument("--units", choices=("rad/s", "rpm"), default="rad/s", help="of --speed-range and the table")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_critical_speeds)

    p = sub.add_parser("growth", help="growth rates of small disturbances at given crank speeds")
    _add_case(p)
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument("--speeds", type=float, nargs="+", metavar="W", help="crank speeds (rad/s)")
    group.add_argument("--speed-range", metavar="LO:HI:N", help="N speeds from LO to HI (rad/s)")
    p.add_argument("--method", choices=GROWTH_METHODS, default="floquet-modal")
    _add_stability_model(p)
    p.add_argument(
        "--damping",
        type=_non_negative("damping"),
        default=0.0,
        metavar="BETA",
        help="stiffness-proportional material damping D = BETA K (s; default 0)",
    )
    _add_exudyn_run(p, revolutions=12)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_growth)

    p = sub.add_parser("validity", help="full Exudyn model: forced deflection, axial force, boundedness per speed")
    _add_case(p)
    p.add_argument("--speed-range", metavar="LO:HI:N", required=True, help="N speeds from LO to HI (rad/s)")
    p.add_argument("--damping", type=_non_negative("damping"), default=0.0, metavar="BETA", help="material damping (s)")
    _add_exudyn_run(p, revolutions=8)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_validity)

    p = sub.add_parser("chart", help="stability chart: critical speeds against the fictitious parameter e")
    _add_case(p)
    _add_stability_model(p)
    p.add_argument("--e-steps", type=_positive_int("e-steps"), default=101)
    p.add_argument(
        "--speed-range",
        metavar="LO:HI",
        help="speed window (rad/s; default from w1/12 to 2.5 w_m: order 24 of the first mode to "
        "beyond order 1 of the highest)",
    )
    p.add_argument("--harmonics", type=_positive_int("harmonics"), default=33)
    p.add_argument("--out", type=Path, help="output folder (default results/CASE)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_chart)

    p = sub.add_parser("report", help="the validation report: paper reproduction and Exudyn cross-check")
    p.add_argument("--out", type=Path, default=Path("results"), help="output folder (default results/)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--quick", action="store_true", help="coarser sweeps, fewer Exudyn speeds (minutes)")
    group.add_argument("--full", action="store_true", help="publication-quality figures (longer)")
    p.add_argument("--cases", default=",".join(BUILTIN_CASES), help="comma-separated (default all four)")
    p.add_argument("--workers", type=_positive_int("workers"), help="worker processes (default: number of cores)")
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="run the sweeps on a Dask cluster: tcp://HOST:PORT, or 'local'"
    )
    p.add_argument("--fresh", action="store_true", help="ignore results of an earlier run in --out")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("baseline", help="regression baselines for element formulations")
    bsub = p.add_subparsers(dest="baseline_command", required=True, parser_class=_Parser)
    q = bsub.add_parser("save", help="compute and store the baseline numbers of an element")
    q.add_argument("--element", default=DEFAULT_ELEMENT, help=f"element formulation (default {DEFAULT_ELEMENT})")
    q.add_argument("--out", type=Path, default=Path("results") / "baseline", help="folder (default results/baseline)")
    q.set_defaults(func=cmd_baseline_save)

    p = sub.add_parser("regress", help="recompute the baseline numbers and report what moved")
    p.add_argument("--element", default=DEFAULT_ELEMENT, help=f"element formulation (default {DEFAULT_ELEMENT})")
    p.add_argument("--baseline", type=Path, default=Path("results") / "baseline", help="baseline folder")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_regress)

    p = sub.add_parser("bench", help="timings (median of repeats) as figures")
    p.add_argument("--repeats", type=_positive_int("repeats"), default=5)
    p.add_argument("--no-exudyn", action="store_true", help="leave out the Exudyn figures (about a minute)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except FourbarInputError as exc:
        print(f"fourbar: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # Output piped into `head` and the like: the reader has gone, which is not an error.
        # Point stdout at devnull so that the interpreter's final flush cannot raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


# ---------------------------------------------------------------------------- subcommands
def cmd_frequencies(args) -> int:
    from fem_core.assembly import ReducedSystem
    from fem_core.eigen import natural_frequencies

    mech = load_case(args)
    get_element(args.element)
    out = {"case": mech.name, "engine": args.engine}
    if args.engine == "exudyn":
        from exudyn_models.frequencies import exudyn_frequencies

        freqs = exudyn_frequencies(mech, np.radians(args.phi2), args.modes, args.elements_per_link)
        out["elements_per_link"] = args.elements_per_link
        title = f"{mech.name}: Exudyn ANCF, {args.elements_per_link} elements per flexible link"
    else:
        system = ReducedSystem(mech, args.element)
        omega, _ = natural_frequencies(system, np.radians(args.phi2), args.modes)
        freqs = omega / (2 * np.pi)
        title = f"{system.describe()}; element {args.element}"
    out.update(element=args.element, mesh=list(mech.mesh), phi2_deg=list(args.phi2), frequencies_hz=freqs.tolist())
    if args.json:
        print(json.dumps(out))
        return 0
    print(title)
    header = "mode " + "".join(f"{f'phi2 = {p:g} deg':>18}" for p in args.phi2)
    print(header)
    for j in range(freqs.shape[1]):
        print(f"{j + 1:4d} " + "".join(f"{freqs[i, j]:18.3f}" for i in range(len(args.phi2))))
    return 0


def cmd_sweep(args) -> int:
    from compare import plots
    from fem_core.assembly import ReducedSystem
    from fem_core.eigen import eigen_sweep

    mech = load_case(args)
    system = ReducedSystem(mech, args.element)
    sweep = eigen_sweep(system, args.nfft, args.modes)
    out = args.out or Path("results") / mech.name
    out.mkdir(parents=True, exist_ok=True)
    freqs = sweep.frequencies_hz
    phi_deg = np.degrees(sweep.phi2)
    freq_csv = out / "frequencies.csv"
    np.savetxt(
        freq_csv,
        np.column_stack([phi_deg, freqs]),
        delimiter=",",
        fmt="%.10g",
        header="phi2_deg," + ",".join(f"f{j + 1}_hz" for j in range(freqs.shape[1])),
        comments="",
    )
    orders = min(args.orders, args.nfft // 2 + 1)
    cos, sin = sweep.harmonics_hz(orders)
    harm_csv = out / "harmonics.csv"
    cols = [np.arange(orders)]
    names = ["order"]
    for j in range(freqs.shape[1]):
        cols += [cos[:, j], sin[:, j]]
        names += [f"f{j + 1}_cos_hz", f"f{j + 1}_sin_hz"]
    np.savetxt(harm_csv, np.column_stack(cols), delimiter=",", fmt="%.10g", header=",".join(names), comments="")
    png = plots.frequencies_over_cycle(
        phi_deg,
        freqs,
        out / "frequencies.png",
        f"{mech.name}: first natural frequencies over the cycle ({args.element}, mesh "
        f"{'/'.join(map(str, mech.mesh))}, N_FFT = {args.nfft})",
    )
    summary = {
        "case": mech.name,
        "element": args.element,
        "mesh": list(mech.mesh),
        "nfft": args.nfft,
        "modes": args.modes,
        "mean_hz": cos[0].tolist(),
        "min_hz": freqs.min(axis=0).tolist(),
        "max_hz": freqs.max(axis=0).tolist(),
        "tracking_min_overlap": sweep.min_overlap,
        "files": {"frequencies_csv": str(freq_csv), "harmonics_csv": str(harm_csv), "figure_png": str(png)},
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{system.describe()}; N_FFT = {args.nfft}")
        print("mode   mean (Hz)    min (Hz)    max (Hz)")
        for j in range(freqs.shape[1]):
            print(f"{j + 1:4d} {cos[0, j]:11.3f} {freqs[:, j].min():11.3f} {freqs[:, j].max():11.3f}")
        print(f"wrote {freq_csv}, {harm_csv}, {png}")
    return 0


def cmd_critical_speeds(args) -> int:
    from compare import paper
    from fem_core.stability.analysis import stability_analysis
    from fem_core.stability.diagnostics import axial_force_margin, mathieu_parameters

    mech, system = _stability_inputs(args)
    unit = RPM_PER_RAD_S if args.units == "rpm" else 1.0
    window = parse_range(args.speed_range) if args.speed_range else (0.0, np.inf)
    window = (window[0] / unit, window[1] / unit)  # rad/s
    analysis = stability_analysis(
        system, args.modes, args.nfft, args.harmonics, args.coef_harmonics, args.derivative, args.axial_force_scale
    )
    inside = lambda w: window[0] <= w <= window[1]  # noqa: E731
    crit = analysis.critical
    ranges = [iv for iv in analysis.unstable_ranges if inside(iv.lower)]
    gaps = [iv for iv in analysis.stable_gaps if inside(iv.lower)]
    out = {
        "case": mech.name,
        "settings": {
            **analysis.settings,
            "speed_range_rad_s": [window[0], None if np.isinf(window[1]) else window[1]],
            "lagrangian_defect": analysis.modal.lagrangian_defect,
        },
        "critical_speeds_rad_s": {
            "2pi": [float(w) for w in crit.period_2pi if inside(w)],
            "4pi": [float(w) for w in crit.period_4pi if inside(w)],
        },
        "unstable_ranges": [iv.as_dict() for iv in ranges],
        "stable_gaps": [iv.as_dict() for iv in gaps],
    }
    margin = axial_force_margin(mech)
    probe = np.array([40.0, 60.0, 90.0, 120.0, 200.0, 465.0])
    a, q = mathieu_parameters(analysis.modal, probe)
    out["diagnostics"] = {
        "coupler_peak_compression_per_w2_N_s2": margin.peak_compression_per_w2,
        "coupler_euler_load_N": margin.euler_load,
        "coupler_euler_speed_rad_s": margin.euler_speed,
        "mathieu_mode1": [
            {"speed_rad_s": float(w), "a": float(ai), "q": float(qi)} for w, ai, qi in zip(probe, a, q, strict=True)
        ],
    }
    if mech.name == "case2" and args.speed_range is None:
        out["paper_table5"] = paper.table5_comparison(analysis)
    if mech.name == "case4" and args.speed_range is None:
        out["paper_table7"] = paper.table7_comparison(analysis)
    if args.json:
        print(json.dumps(out))
        return 0
    u = args.units
    print(
        f"{system.describe()}; {args.modes} modes, N_FFT {args.nfft}, N2 = {args.harmonics}, "
        f"N1 = {args.coef_harmonics}, axial-force scale {args.axial_force_scale:g}"
    )
    print(
        f"critical speeds: {len(out['critical_speeds_rad_s']['2pi'])} of period 2 pi, "
        f"{len(out['critical_speeds_rad_s']['4pi'])} of period 4 pi; {len(ranges)} unstable ranges, "
        f"{len(gaps)} stable gaps (each checked by its Floquet multiplier)"
    )
    print(f"\nUnstable ranges ({u}):")
    print(f"{'order':>5} {'lower':>11} {'upper':>11} {'bounds':>9} {'width':>10} {'link':>8} {'max|mu| mid':>12}")
    for iv in ranges:
        upper = "unbounded" if iv.upper is None else f"{iv.upper * unit:11.4f}"
        width = "-" if iv.upper is None else f"{iv.width * unit:10.4g}"
        print(
            f"{iv.order:5d} {iv.lower * unit:11.4f} {upper:>11} {iv.lower_period + '/' + str(iv.upper_period):>9} "
            f"{width:>10} {iv.predominant_link:>8} {iv.midpoint_multiplier:12.6g}"
        )
    if "paper_table5" in out:
        t5 = out["paper_table5"]
        print(
            f"\nTable 5 (case 2): all 20 values matched within {t5['max_diff_paper_percent']:.2f} % (paper) and "
            f"{t5['max_diff_cleghorn_percent']:.3f} % (Cleghorn et al.)"
        )
        print(
            f"{'paper':>9} {'Cleghorn':>9} {'ours':>10} {'period':>6} {'order':>5} {'d paper %':>9} {'d Clegh. %':>10}"
        )
        for r in t5["rows"]:
            print(
                f"{r['paper_rad_s']:9.4f} {r['cleghorn_rad_s']:9.4f} {r['ours_rad_s']:10.5f} {r['period']:>6} "
                f"{r['order']:5d} {r['diff_paper_percent']:9.3f} {r['diff_cleghorn_percent']:10.3f}"
            )
        others = t5["others_in_window"]
        counts = {}
        for o in others:
            counts[o["period"]] = counts.get(o["period"], 0) + 1
        detail = ", ".join(f"{k} of period {p}" for p, k in sorted(counts.items()))
        print(f"also in that window, not in the table: {len(others)} critical speeds ({detail})")
    if "paper_table7" in out:
        t7 = out["paper_table7"]
        print("\nTable 7 (case 4), the paper's unstable ranges and our Floquet multiplier at their midpoints:")
        print(f"{'order':>5} {'paper lower':>11} {'paper upper':>11} {'our max|mu|':>12} {'our nearest bounds':>24}")
        for r in t7["ranges"]:
            hi = "unbounded" if r["paper_upper_rad_s"] is None else f"{r['paper_upper_rad_s']:11.3f}"
            near_hi = "-" if r["our_nearest_to_upper_rad_s"] is None else f"{r['our_nearest_to_upper_rad_s']:.3f}"
            print(
                f"{r['order']:5d} {r['paper_lower_rad_s']:11.3f} {hi:>11} "
                f"{r['our_multiplier_at_paper_midpoint']:12.5g} "
                f"{r['our_nearest_to_lower_rad_s']:11.3f} / {near_hi:>10}"
            )
        print("the paper's stable gaps, as our Floquet analysis sees them:")
        for g in t7["stable_gaps"]:
            lo, hi = g["paper_stable_gap_rad_s"]
            print(
                f"  {lo:8.3f} - {hi:8.3f} rad/s: {100 * g['fraction_unstable_ours']:5.1f} % unstable, "
                f"max|mu| {g['max_multiplier_ours']:.4g}"
            )
    d = out["diagnostics"]
    print(
        f"\nCoupler: peak rigid-body compression {d['coupler_peak_compression_per_w2_N_s2']:.5g} N s^2 x w2^2, "
        f"Euler load {d['coupler_euler_load_N']:.4g} N, reached at w2 = {d['coupler_euler_speed_rad_s']:.1f} rad/s"
    )
    print("one-mode Mathieu parameters (first tongue near a = 1; a < 0 means buckled):")
    print(
        "  " + ", ".join(f"w2 = {m['speed_rad_s']:g}: a = {m['a']:.3g}, q = {m['q']:.3g}" for m in d["mathieu_mode1"])
    )
    return 0


def _speeds(args) -> np.ndarray:
    if getattr(args, "speeds", None) is not None:
        speeds = np.asarray(args.speeds, dtype=float)
        bad = speeds[~(np.isfinite(speeds) & (speeds > 0))]
        if bad.size:
            raise FourbarInputError(f"speeds = {float(bad[0])!r}: crank speeds must be positive")
        return speeds
    lo, hi, count = parse_range(args.speed_range, with_count=True)
    return np.linspace(lo, hi, count)


def _exudyn_sweep(args, mech: Mechanism, speeds, model: str, label: str) -> list[dict]:
    from compare.sweep import make_executor, run_sweep
    from exudyn_models.growth import RunSettings
    from exudyn_models.tasks import SpeedTask, run_task, task_key

    settings = RunSettings(
        elements_per_link=args.elements_per_link,
        linear_stability=model == "linear-stability",
        damping=args.damping,
        revolutions=args.revolutions,
        max_revolutions=max(40, args.revolutions),
    )
    tasks = [SpeedTask(mech, float(w), settings) for w in speeds]
    executor = make_executor(args.workers, args.scheduler)
    try:
        return run_sweep(run_task, tasks, task_key, args.results, executor, progress=label)
    finally:
        executor.close()


def cmd_growth(args) -> int:
    from fem_core.modal import modal_model
    from fem_core.stability import Floquet
    from fem_core.stability.nodal import NodalFloquet

    mech, system = _stability_inputs(args)
    speeds = _speeds(args)
    if args.method == "exudyn":
        return _growth_exudyn(args, mech, speeds)
    if args.method == "floquet-modal":
        modal = modal_model(system, args.modes, args.nfft, args.derivative, args.axial_force_scale)
        result = Floquet().stability(modal.periodic_system(args.coef_harmonics), speeds, damping=args.damping)
    else:
        result = NodalFloquet(system, args.axial_force_scale, damping=args.damping).stability(speeds)
    out = {
        "case": mech.name,
        "method": args.method,
        "speeds_rad_s": speeds.tolist(),
        "growth_rate_per_s": result.growth_rate_per_s.tolist(),
        "growth_per_revolution": result.growth_per_revolution.tolist(),
        "max_multiplier": result.max_multiplier.tolist(),
        "stable": result.stable.tolist(),
    }
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{system.describe()}; method {args.method}")
    print(f"{'speed (rad/s)':>14} {'growth (1/s)':>13} {'per rev':>10} {'max|mu|':>12} verdict")
    for w, g, r, m, st in zip(
        speeds,
        result.growth_rate_per_s,
        result.growth_per_revolution,
        result.max_multiplier,
        result.stable,
        strict=True,
    ):
        print(f"{w:14.4f} {g:13.5g} {r:10.4g} {m:12.6g} {'stable' if st else 'UNSTABLE'}")
    return 0


def _growth_exudyn(args, mech: Mechanism, speeds) -> int:
    from compare.sweep import _jsonable

    records = _exudyn_sweep(args, mech, speeds, "linear-stability", f"{mech.name} Exudyn growth")
    get = lambda key: [r.get(key) for r in records]  # noqa: E731
    out = {
        "case": mech.name,
        "method": "exudyn",
        "model": "linear-stability",
        "elements_per_link": args.elements_per_link,
        "damping": args.damping,
        "speeds_rad_s": [float(w) for w in speeds],
        "growth_rate_per_s": get("growth_rate_per_s"),
        "growth_per_revolution": get("growth_per_revolution"),
        # the growth factor per revolution, the Exudyn counterpart of max |mu|
        "max_multiplier": get("multiplier_per_revolution"),
        "verdict": get("verdict"),
        "converged": get("converged"),
        "peak_deflection_m": get("peak_deflection_m"),
        "wall_time_s": get("wall_time_s"),
        "status": get("status"),
    }
    if args.json:
        print(json.dumps(_jsonable(out)))
        return 0
    print(f"{mech.name}: Exudyn linear-stability mode, {args.elements_per_link} ANCF elements per flexible link")
    print(f"{'speed (rad/s)':>14} {'growth (1/s)':>13} {'per rev':>10} {'conv.':>6} {'defl. (m)':>10} verdict / status")
    for r in records:
        g, gs = r.get("growth_per_revolution"), r.get("growth_rate_per_s")
        fmt = lambda v, spec: format(v, spec) if isinstance(v, float) else "-"  # noqa: E731
        verdict = r.get("verdict", "failed")
        status = r.get("status", "")
        print(
            f"{r['speed_rad_s']:14.4f} {fmt(gs, '13.5g')} {fmt(g, '10.4g')} {str(r.get('converged', '-')):>6} "
            f"{fmt(r.get('peak_deflection_m'), '10.3g')} {verdict}{'' if status == 'ok' else ' / ' + status}"
        )
    return 0


def cmd_validity(args) -> int:
    from compare.crosscheck import REFERENCE_COEF_HARMONICS, REFERENCE_MODES, reference_growth
    from compare.sweep import _jsonable

    mech = load_case(args)
    lo, hi, count = parse_range(args.speed_range, with_count=True)
    speeds = np.linspace(lo, hi, count)
    records = _exudyn_sweep(args, mech, speeds, "full", f"{mech.name} Exudyn full model")
    linear = reference_growth(mech, speeds, args.damping)
    get = lambda key: [r.get(key) for r in records]  # noqa: E731
    out = {
        "case": mech.name,
        "model": "full",
        "elements_per_link": args.elements_per_link,
        "speeds_rad_s": [float(w) for w in speeds],
        "peak_deflection_m": get("peak_deflection_m"),
        "peak_deflection_ratio": get("peak_deflection_ratio"),
        "peak_compression_ratio": get("peak_compression_ratio"),
        "bounded": get("bounded"),
        "small_deflection": get("small"),
        "growth_per_revolution": get("growth_per_revolution"),
        "status": get("status"),
        "fem_core": {
            "settings": {"modes": REFERENCE_MODES, "coef_harmonics": REFERENCE_COEF_HARMONICS},
            "growth_per_revolution": linear.growth_per_revolution.tolist(),
            "stable": linear.stable.tolist(),
        },
    }
    if args.json:
        print(json.dumps(_jsonable(out)))
        return 0
    print(
        f"{mech.name}: full Exudyn model ({args.elements_per_link} ANCF elements per flexible link) next to "
        f"fem_core's linear verdict ({REFERENCE_MODES} modes)"
    )
    header = f"{'speed (rad/s)':>14} {'defl./L':>9} {'N/N_Euler':>10} {'bounded':>8} {'growth/rev':>11}"
    print(f"{header}  fem_core   status")
    for r, g_lin, st in zip(records, linear.growth_per_revolution, linear.stable, strict=True):
        g = r.get("growth_per_revolution")
        print(
            f"{r['speed_rad_s']:14.4f} {r.get('peak_deflection_ratio', float('nan')):9.4f} "
            f"{r.get('peak_compression_ratio', float('nan')):10.3f} {str(r.get('bounded', False)):>8} "
            f"{(format(g, '11.4g') if isinstance(g, float) else '-'):>11}  "
            f"{'stable' if st else f'{g_lin:.3g}/rev':>9}  {r.get('status', '')}"
        )
    return 0


def cmd_report(args) -> int:
    from compare.report import run_report
    from compare.sweep import make_executor

    cases = tuple(c.strip() for c in args.cases.split(",") if c.strip())
    unknown = [c for c in cases if c not in BUILTIN_CASES]
    if unknown or not cases:
        raise FourbarInputError(f"cases = {args.cases!r}: choose from {', '.join(BUILTIN_CASES)}")
    profile = "quick" if args.quick else "full" if args.full else "default"
    executor = make_executor(args.workers, args.scheduler)
    try:
        report = run_report(args.out, profile, cases, executor, fresh=args.fresh)
    finally:
        executor.close()
    failed = [c for c in report.checks if c.passed is False]
    passed = sum(c.passed is True for c in report.checks)
    print(f"wrote {args.out / 'report.md'}: {passed} checks pass, {len(failed)} fail")
    for c in failed:
        print(f"  FAIL {c.name}: measured {c.measured}, tolerance {c.tolerance}")
    return 1 if failed else 0


def cmd_baseline_save(args) -> int:
    from compare.baseline import save_baseline

    get_element(args.element)
    path = save_baseline(args.element, args.out)
    print(f"wrote {path}")
    return 0


def cmd_regress(args) -> int:
    from compare.baseline import regress

    get_element(args.element)
    result = regress(args.element, args.baseline)
    diffs = result["differences"]
    if args.json:
        out = {k: v for k, v in result.items() if k != "differences"}
        out["differences"] = [
            {
                "quantity": d.quantity,
                "label": d.label,
                "index": d.index,
                "baseline": d.baseline,
                "now": d.now,
                "difference": None if d.difference == float("inf") else d.difference,
                "allowed": d.allowed,
                "passed": d.passed,
            }
            for d in diffs
        ]
        print(json.dumps(out))
        return 1 if result["regressions"] else 0
    print(
        f"element {result['element']} against {result['baseline']} (computed with {result['baseline_element']}; "
        f"tolerances '{result['tolerance_set']}')"
    )
    print(f"{'quantity':>16} {'largest difference':>19} {'at':<34} {'allowed there':>13} values  regressions")
    for quantity in result["tolerances"]:
        group = [d for d in diffs if d.quantity == quantity]
        if not group:
            continue
        worst = max(group, key=lambda d: d.difference / d.allowed if d.allowed else float("inf"))
        bad = sum(not d.passed for d in group)
        where = f"{worst.label} [{worst.index}]"
        print(f"{quantity:>16} {worst.difference:19.3g} {where:<34} {worst.allowed:13.3g} {len(group):6d}  {bad}")
    for d in diffs:
        if not d.passed:
            print(f"  MOVED {d.quantity} {d.label} [{d.index}]: {d.baseline} -> {d.now} (allowed {d.allowed:.3g})")
    print("no regressions" if not result["regressions"] else f"{result['regressions']} regressions")
    return 1 if result["regressions"] else 0


def cmd_chart(args) -> int:
    from compare import plots
    from fem_core.modal import modal_model
    from fem_core.stability import PeriodicSystem
    from fem_core.stability.chart import default_window, stability_chart

    mech, system = _stability_inputs(args)
    modal = modal_model(system, args.modes, args.nfft, args.derivative, args.axial_force_scale)
    periodic = PeriodicSystem(modal.lam, modal.c, modal.p, args.coef_harmonics)
    if args.speed_range:
        window = parse_range(args.speed_range)
    else:
        window = default_window(modal.lam)
    e_values = np.linspace(0.0, 1.0, args.e_steps) if args.e_steps > 1 else np.array([1.0])
    chart = stability_chart(periodic, window, e_values, args.harmonics)
    out_dir = args.out or Path("results") / mech.name
    out_dir.mkdir(parents=True, exist_ok=True)
    crit_csv, iv_csv = out_dir / "chart_critical.csv", out_dir / "chart_intervals.csv"
    _write_csv(crit_csv, ["e", "speed_rad_s", "period"], chart.rows_critical())
    _write_csv(iv_csv, ["e", "lower_rad_s", "upper_rad_s", "max_multiplier", "state"], chart.rows_intervals())
    png = plots.stability_chart(chart, out_dir / "chart.png", f"{mech.name}: stability chart ({args.modes} modes)")
    summary = {
        "case": mech.name,
        "e_steps": int(e_values.size),
        "speed_range_rad_s": list(window),
        "files": {"critical_csv": str(crit_csv), "intervals_csv": str(iv_csv), "figure_png": str(png)},
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"stability chart of {mech.name}, {e_values.size} values of e, {window[0]:.3f} to {window[1]:.3f} rad/s")
        print(f"wrote {crit_csv}, {iv_csv}, {png}")
    return 0


def _write_csv(path: Path, header, rows):
    import csv

    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(rows)


def cmd_bench(args) -> int:
    from compare.bench import format_benchmarks, run_benchmarks

    figures = run_benchmarks(repeats=args.repeats, exudyn=not args.no_exudyn)
    if args.json:
        print(json.dumps(figures))
    else:
        print(format_benchmarks(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
