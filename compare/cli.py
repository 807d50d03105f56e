"""The ``fourbar`` command line.

Every subcommand takes a case (a built-in name ``case1`` .. ``case4`` or a TOML path). Bad input
ends with one line ``fourbar: error: ...`` on stderr and exit status 2, never a traceback.
SI units inside; Hz, rpm and degrees only here at the edge.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from fem_core.elements import DEFAULT_ELEMENT, get_element
from fem_core.errors import FourbarInputError
from fem_core.mechanism import Mechanism, load_mechanism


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


def _add_case(p):
    p.add_argument("case", help="built-in case (case1..case4) or path to a mechanism TOML file")


def _add_model(p, element=True):
    p.add_argument("--mesh", metavar="N2,N3,N4", help="elements per link (crank,coupler,rocker)")
    if element:
        p.add_argument("--element", default=DEFAULT_ELEMENT, help=f"element formulation (default {DEFAULT_ELEMENT})")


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

    p = sub.add_parser("bench", help="timings (median of repeats) as figures")
    p.add_argument("--repeats", type=_positive_int("repeats"), default=5)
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


# ---------------------------------------------------------------------------- subcommands
def cmd_frequencies(args) -> int:
    from fem_core.assembly import ReducedSystem
    from fem_core.eigen import natural_frequencies

    mech = load_case(args)
    get_element(args.element)
    system = ReducedSystem(mech, args.element)
    omega, _ = natural_frequencies(system, np.radians(args.phi2), args.modes)
    freqs = omega / (2 * np.pi)
    if args.json:
        print(
            json.dumps(
                {
                    "case": mech.name,
                    "element": args.element,
                    "mesh": list(mech.mesh),
                    "phi2_deg": list(args.phi2),
                    "frequencies_hz": freqs.tolist(),
                }
            )
        )
        return 0
    print(f"{system.describe()}; element {args.element}")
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


def cmd_bench(args) -> int:
    from compare.bench import run_benchmarks

    figures = run_benchmarks(repeats=args.repeats)
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            print(f"{key:32s} {value:10.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
