"""Argument helpers shared by the ``fourbar`` commands: one checked-number factory, speeds and
speed ranges in either unit, meshes, output paths checked before any computing."""

from __future__ import annotations

import argparse
import math
import os
import re
import tempfile
from pathlib import Path

import numpy as np

from fem_core.elements import DEFAULT_ELEMENT, element_names, get_element
from fem_core.errors import FourbarInputError, MechanismError
from fem_core.mechanism import Mechanism, load_mechanism

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
UNITS = {"rad/s": 1.0, "rpm": RPM_PER_RAD_S}
#: No four-bar runs faster (about 10 million rpm); above it the numbers are meaningless.
MAX_SPEED_RAD_S = 1e6


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error message ``fourbar <command>: error: ...`` (exit 2)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


class Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Help with each option's default (where it has one), and epilogs (the examples) kept as
    written."""

    def _get_default_metavar_for_optional(self, action):
        return getattr(action.type, "metavar", None) or super()._get_default_metavar_for_optional(action)

    def _get_help_string(self, action):
        if action.default is None or action.default is False or "default" in (action.help or ""):
            return action.help
        return super()._get_help_string(action)


def add_command(sub, name: str, help: str, examples: list[str], exit_status: str | None = None):
    """One subcommand with its one-line help, and its examples (and exit statuses) as the epilog
    of its ``--help``, which also shows each option's default."""
    lines = ["example:" if len(examples) == 1 else "examples:", *(f"  {e}" for e in examples)]
    if exit_status:
        lines.append(f"exit status: {exit_status}")
    return sub.add_parser(name, help=help, formatter_class=Formatter, epilog="\n".join(lines))


def given(args, name: str, default):
    """The value of option ``name``, or ``default`` where it was not given (options whose
    default is None, so that a command can refuse the ones that do not apply)."""
    value = getattr(args, name, None)
    return default if value is None else value


def given_options(argv: list[str]) -> set[str]:
    """The long options written on the command line (``--mesh`` of ``--mesh 2,4,4`` or
    ``--mesh=2,4,4``)."""
    return {token.split("=", 1)[0] for token in argv if token.startswith("--")}


def refuse_unused(args, options, why: str) -> None:
    """Refuse ``options`` (e.g. ["--mesh", "--element"]) that were written on the command line
    but do nothing in this use of the command: a silently ignored option misleads."""
    written = getattr(args, "given_options", set())
    used = [_with_value(args, opt) for opt in options if opt in written]
    if used:
        raise FourbarInputError(f"{', '.join(used)}: not used {why}")


def _with_value(args, option: str) -> str:
    """``--modes 4`` for the option ``--modes`` as parsed (a flag alone as it is)."""
    value = getattr(args, option[2:].replace("-", "_"), None)
    if value is None or isinstance(value, bool):
        return option
    if isinstance(value, list | tuple):
        return f"{option} {' '.join(f'{v:g}' if isinstance(v, float) else str(v) for v in value)}"
    return f"{option} {value:g}" if isinstance(value, float) else f"{option} {value}"


def checked(name: str, kind=float, minimum=None, strict: bool = False, maximum=None, below=None):
    """An argparse ``type`` converting to ``kind`` (int or float) and checking that the value
    is finite and within [minimum, maximum] (``strict``: minimum itself excluded; ``below``: an
    upper bound itself excluded); the error names the option and the value."""

    def convert(text):
        try:
            value = kind(text)
        except ValueError:
            what = "a whole number" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be {what}") from None
        if kind is float and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be finite")
        if minimum is not None and (value <= minimum if strict else value < minimum):
            bound = f"above {minimum:g}" if strict else f"at least {minimum:g}"
            raise argparse.ArgumentTypeError(f"{name} = {value!r}: must be {bound}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"{name} = {value!r}: must be at most {maximum:g}")
        if below is not None and value >= below:
            raise argparse.ArgumentTypeError(f"{name} = {value!r}: must be below {below:g}")
        return value

    convert.metavar = "N" if kind is int else "X"
    return convert


def parse_mesh(text: str) -> tuple[int, int, int]:
    """'N2,N3,N4' into three element counts (the mechanism checks each: :func:`load_case`)."""
    try:
        mesh = tuple(int(p) for p in text.split(","))
    except ValueError:
        raise FourbarInputError(f"mesh = {text!r}: needs three comma-separated whole numbers, e.g. 2,4,4") from None
    if len(mesh) != 3:
        raise FourbarInputError(f"mesh = {text!r}: needs three element counts (crank,coupler,rocker)")
    return mesh


def parse_range(text: str, name: str = "speed-range", count: bool | None = None):
    """'LO:HI' or 'LO:HI:N' into (lo, hi, n or None), checked: 0 < LO < HI, N >= 2 (N speeds
    from LO to HI: with N = 1 HI would be silently ignored).

    ``count`` True requires N, False refuses it (a window), None allows both."""
    parts = text.split(":")
    if len(parts) not in (2, 3) or (count is True and len(parts) != 3) or (count is False and len(parts) != 2):
        form = {True: "LO:HI:N", False: "LO:HI", None: "LO:HI[:N]"}[count]
        extra = " (N is not used here: the whole window is analysed)" if count is False and len(parts) == 3 else ""
        raise FourbarInputError(f"{name} = {text!r}: expected {form}{extra}")
    try:
        lo, hi = float(parts[0]), float(parts[1])
        n = int(parts[2]) if len(parts) == 3 else None
    except ValueError:
        raise FourbarInputError(f"{name} = {text!r}: expected numbers as LO:HI[:N]") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo <= 0.0 or hi <= lo:
        raise FourbarInputError(f"{name} = {text!r}: needs 0 < LO < HI (the range is empty)")
    if n is not None and n < 2:
        hint = "" if count is True else " (for one speed give --speeds)"  # design-map has no --speeds
        raise FourbarInputError(
            f"{name} = {text!r}: N must be at least 2, the speeds from LO to HI both included{hint}"
        )
    return lo, hi, n


def to_rad_s(values, units: str, name: str = "speeds") -> np.ndarray:
    """Speeds given in ``units`` as rad/s, checked positive and below :data:`MAX_SPEED_RAD_S`."""
    speeds = np.asarray(values, dtype=float) / UNITS[units]
    for w, given in zip(speeds, np.atleast_1d(values), strict=True):
        if not (math.isfinite(w) and w > 0.0):
            raise FourbarInputError(f"{name} = {float(given)!r}: crank speeds must be positive")
        if w > MAX_SPEED_RAD_S:
            raise FourbarInputError(
                f"{name} = {float(given):g} {units}: above {MAX_SPEED_RAD_S:g} rad/s, faster than any linkage runs"
            )
    return speeds


def sampled_speeds(args, default_count: int) -> np.ndarray:
    """The crank speeds (rad/s) of ``--speeds`` or ``--speed-range LO:HI[:N]`` (N evenly spaced,
    default ``default_count``), given in ``--units``."""
    if getattr(args, "speeds", None) is not None:
        return to_rad_s(args.speeds, args.units)
    lo, hi, n = parse_range(args.speed_range)
    to_rad_s([lo, hi], args.units, "speed-range")
    return np.linspace(lo, hi, n or default_count) / UNITS[args.units]


def speed_window(args) -> tuple[float, float] | None:
    """``--speed-range LO:HI`` as a window in rad/s, or None."""
    if not getattr(args, "speed_range", None):
        return None
    lo, hi, _ = parse_range(args.speed_range, count=False)
    lo, hi = to_rad_s([lo, hi], args.units, "speed-range")
    return float(lo), float(hi)


def load_case(args) -> Mechanism:
    mech = load_mechanism(args.case)
    if getattr(args, "mesh", None):
        try:
            mech = mech.with_mesh(parse_mesh(args.mesh))
        except MechanismError as exc:  # the mechanism's own check, named by the option that set it
            raise FourbarInputError(f"mesh = {args.mesh!r}: {exc}") from None
    return mech


def model_inputs(args):
    """The mechanism of ``CASE`` (with ``--mesh``) and its fem_core model with ``--element``."""
    from fem_core.assembly import ReducedSystem

    mech = load_case(args)
    return mech, ReducedSystem(mech, given(args, "element", DEFAULT_ELEMENT))


def model_settings(args, modes: int | None = None):
    """The modal model of the options (``--modes``, ``--nfft``, ``--derivative``, the research
    knobs) as :class:`fem_core.settings.ModelSettings`; what a command does not offer is the
    default's. ``modes`` replaces ``--modes``; without it ``--modes`` must be settled (a command
    that chooses it by convergence sets it first)."""
    from fem_core.settings import ModelSettings

    if modes is None:
        _settled(args, "modes")
    base = ModelSettings()
    return ModelSettings(
        modes=modes or given(args, "modes", base.modes),
        n_fft=given(args, "nfft", base.n_fft),
        derivative=given(args, "derivative", base.derivative),
        axial_force_scale=given(args, "axial_force_scale", base.axial_force_scale),
        force_analysis_scale=given(args, "force_analysis_scale", base.force_analysis_scale),
    )


def stability_settings(args, scan):
    """The stability analysis of the options as :class:`fem_core.settings.StabilitySettings`:
    :func:`model_settings`, ``--harmonics`` N2, ``--coef-harmonics`` N1 (settled, as
    ``--modes``) and ``scan`` (a ScanSettings, or None for none)."""
    from fem_core.settings import StabilitySettings

    _settled(args, "coef_harmonics")
    base = StabilitySettings()
    return StabilitySettings(
        model=model_settings(args),
        harmonics=given(args, "harmonics", base.harmonics),
        coef_harmonics=given(args, "coef_harmonics", base.coef_harmonics),
        scan=scan,
    )


def _settled(args, name: str) -> None:
    """An option the command offers but left open (None: chosen by convergence) cannot make a
    model yet; building one then would silently take the paper's value."""
    if hasattr(args, name) and getattr(args, name) is None:
        raise RuntimeError(f"--{name.replace('_', '-')} is not settled yet: the model must be chosen first")


# ------------------------------------------------------------------------------ output paths
def writable_dir(path: Path, option: str = "out") -> Path:
    """Create ``path`` if needed and check that files can be written there, before computing."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise FourbarInputError(f"{option} = {str(path)!r}: is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".fourbar-write-test-"):
            pass
    except OSError as exc:
        raise FourbarInputError(f"{option} = {str(path)!r}: cannot write there ({exc.strerror or exc})") from None
    return path


def writable_file(path: Path | None, option: str) -> Path | None:
    """Check that ``path`` can be written (appended to), creating its folder, before computing."""
    if path is None:
        return None
    path = Path(path)
    if path.is_dir():
        raise FourbarInputError(f"{option} = {str(path)!r}: is a folder, not a file")
    writable_dir(path.parent if str(path.parent) else Path("."), option=f"{option} (its folder)")
    if path.exists() and not os.access(path, os.W_OK):
        raise FourbarInputError(f"{option} = {str(path)!r}: the file is not writable")
    return path


def results_file(path: Path | None) -> Path | None:
    """``--results``: writable, and if it exists a results file (JSON lines, one object each),
    never another file that a typo would append to (a mechanism's TOML, say)."""
    import json

    path = writable_file(path, "results")
    if path is None or not path.exists():
        return path
    with open(path, encoding="utf-8", errors="replace") as fh:
        lines = [(n, line) for n, line in enumerate(fh, 1) if line.strip()]
    for k, (number, line) in enumerate(lines):
        try:
            ok = isinstance(json.loads(line), dict)
        except json.JSONDecodeError:
            # an interrupted write can leave a partial last line after valid records
            ok = k == len(lines) - 1 and k > 0
        if not ok:
            raise FourbarInputError(
                f"results = {str(path)!r}: line {number} is not a JSON record; not a results file, so nothing "
                "is appended to it (give a new file or a .jsonl file of earlier results)"
            )
    return path


def case_output_dir(args, mech: Mechanism) -> Path:
    """``--out``, or results/NAME: the mechanism's name is a checked slug, so the folder stays
    inside results/."""
    if getattr(args, "out", None):
        return writable_dir(args.out)
    base = Path("results").resolve()
    out = (base / mech.name).resolve()
    if out.parent != base:  # cannot happen with a checked name; never write outside results/
        raise FourbarInputError(f"name = {mech.name!r}: would write outside results/")
    return writable_dir(out)


# ------------------------------------------------------------------------------ common options
def add_case(p) -> None:
    p.add_argument(
        "case",
        metavar="CASE",
        help="built-in case (case1..case4, steel-crank-rocker) or the path of a mechanism TOML file",
    )


def add_model(p, element: bool = True) -> None:
    p.add_argument(
        "--mesh", metavar="N2,N3,N4", help="fem_core elements per link (crank,coupler,rocker); default: the TOML's"
    )
    if element:
        add_element(p, None, f"fem_core element formulation (default {DEFAULT_ELEMENT})")


def element_spec(text: str) -> str:
    """An --element value: a registered name or package.module:Name, checked (and a plug-in
    loaded) here, so that a bad one is refused before any work with the reason."""
    try:
        get_element(text)
    except FourbarInputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    except Exception as exc:  # argparse would print only "invalid element_spec value"
        raise argparse.ArgumentTypeError(f"element = {text!r}: {type(exc).__name__}: {exc}") from None
    return text


def add_element(p, default: str | None, help_text: str) -> None:
    p.add_argument(
        "--element",
        type=element_spec,
        default=default,
        metavar="NAME",
        help=f"{help_text}: one of {', '.join(element_names())}, or your own element as "
        "path/file.py:Name or package.module:Name",
    )


#: Exudyn's beam families (exudyn_models.beams.BEAMS, which a test holds this to; named here so
#: that building the parser does not import Exudyn)
BEAMS = ("ancf", "geometrically-exact")


def add_beam(p) -> None:
    p.add_argument(
        "--beam",
        choices=BEAMS,
        help="Exudyn's element for the flexible links: ancf (ANCF cable, Euler-Bernoulli; the default) or "
        "geometrically-exact (shear and rotary inertia, quadratic); Exudyn only",
    )


def add_units(p) -> None:
    p.add_argument("--units", choices=tuple(UNITS), default="rad/s", help="unit of the speeds given and printed")


def add_json_csv(p, csv: bool = True) -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout instead of the table")
    if csv:
        p.add_argument("--csv", type=Path, metavar="FILE", help="also write the table as CSV to FILE")


def add_speeds(p, default_count: int, required: bool = True) -> None:
    group = p.add_mutually_exclusive_group(required=required)
    group.add_argument("--speeds", type=float, nargs="+", metavar="W", help="crank speeds (in --units)")
    group.add_argument(
        "--speed-range",
        metavar="LO:HI[:N]",
        help=f"N evenly spaced crank speeds from LO to HI (in --units; N defaults to {default_count})",
    )


def add_executor(p) -> None:
    p.add_argument("--workers", type=checked("workers", int, 1), help="worker processes (default: number of cores)")
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on a Dask cluster: tcp://HOST:PORT, or 'local' (a LocalCluster)"
    )


#: Options whose value may start with '-' (a negative number, e.g. --mesh -1,4,4): argparse
#: would take such a value for an option and report a missing argument instead of the value.
_VALUE_OPTIONS = (
    "--mesh",
    "--speed-range",
    "--damping",
    "--damping-ratio",
    "--axial-force-scale",
    "--force-analysis-scale",
    "--scan-resolution",
)
_NEGATIVE = re.compile(r"^-[\d.]")
_PLAIN_NEGATIVE = re.compile(r"^-\d+$|^-\d*\.\d+$")  # argparse takes these as values already


def join_negative_values(argv: list[str]) -> list[str]:
    """['--mesh', '-1,4,4'] -> ['--mesh=-1,4,4'], so that the value reaches its checks."""
    out, i = [], 0
    while i < len(argv):
        token = argv[i]
        value = argv[i + 1] if i + 1 < len(argv) else ""
        if token in _VALUE_OPTIONS and _NEGATIVE.match(value) and not _PLAIN_NEGATIVE.match(value):
            out.append(f"{token}={value}")
            i += 2
            continue
        out.append(token)
        i += 1
    return out


def add_figure_format(p) -> None:
    p.add_argument(
        "--figure-format",
        default="png",
        metavar="FORMATS",
        help="figure formats, comma-separated: png, pdf (fonts embedded), svg (default png); each figure's data "
        "is written beside it as NAME_data.csv",
    )


def figure_formats(args):
    """The --figure-format of the command line as a FigureFormats, checked."""
    from compare.figures import FigureFormats

    return FigureFormats.parse(args.figure_format)


def add_max_seconds(p, help_text: str) -> None:
    """``--max-seconds S``: a command's time budget, positive seconds (what it budgets: ``help_text``)."""
    p.add_argument("--max-seconds", type=checked("max-seconds", float, 0.0, strict=True), metavar="S", help=help_text)
