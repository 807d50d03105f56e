"""The ``fourbar`` command line.

Every command takes a mechanism: a built-in case (``case1`` .. ``case4``, the paper's) or the
path of a TOML file. Bad input ends with one line ``fourbar <command>: error: ...`` on stderr and
exit status 2, never a traceback; Ctrl-C with one line and status 130, keeping every result
already written. SI units inside; Hz, rpm and degrees only here at the edge.

The commands are grouped in modules (:mod:`.frequencies`, :mod:`.critical_speeds`, :mod:`.growth`,
:mod:`.chart`, :mod:`.response`, :mod:`.exudyn`, :mod:`.design`, :mod:`.harness`, :mod:`.paper`), each
with a ``register(subparsers)``;
:data:`COMMAND_MODULES` is their order.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from fem_core.errors import FourbarInputError

from ..versions import installed_version
from . import chart, critical_speeds, design, exudyn, frequencies, growth, harness, paper, response
from .args import Formatter, Parser, given_options, join_negative_values
from .modal_check import DEFAULT_COEF_HARMONICS
from .model_options import check_coefficient_resolution

COMMAND_MODULES = (frequencies, critical_speeds, growth, chart, response, exudyn, design, harness, paper)

DESCRIPTION = """\
Where does a high-speed flexible four-bar linkage become dynamically unstable? The finite-element
method of Yu & Cleghorn (2002): critical running speeds by harmonic balance, each interval checked
by Floquet, growth rates, stability charts; cross-checked against the same linkage in Exudyn."""

EPILOG = """\
quick start:
  fourbar frequencies my.toml --phi2 0 90      natural frequencies of your linkage
  fourbar critical-speeds my.toml               its unstable crank-speed ranges
  fourbar growth my.toml --speeds 150 250       how fast small disturbances grow there
  fourbar report --quick                        the validation report on the paper's cases

`fourbar COMMAND --help` shows each command's options, defaults, units and examples."""


def build_parser() -> Parser:
    parser = Parser(prog="fourbar", description=DESCRIPTION, epilog=EPILOG, formatter_class=Formatter)
    parser.add_argument("--version", action="version", version=f"fourbar {installed_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser, metavar="COMMAND")
    for module in COMMAND_MODULES:
        module.register(sub)
    return parser


def main(argv=None) -> int:
    argv = join_negative_values(list(sys.argv[1:] if argv is None else argv))
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    prog = f"fourbar {args.command}"
    if extra:  # argparse would name only "fourbar"; the command's usage says what it takes
        print(f"{prog}: error: unrecognized arguments: {' '.join(extra)} (see `{prog} --help`)", file=sys.stderr)
        return 2
    args.given_options = given_options(argv)
    try:
        check_coefficient_resolution(args, DEFAULT_COEF_HARMONICS)
        return int(args.func(args) or 0)
    except FourbarInputError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted{_kept_results(getattr(args, 'results', None))}", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # Output piped into `head` and the like: the reader has gone, which is not an error.
        # Point stdout at devnull so that the interpreter's final flush cannot raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


def _kept_results(results) -> str:
    """What an interrupted command kept: its results file, or a folder's records files (the
    report's ``*.jsonl``, which a report into the same folder reuses)."""
    if not results:
        return ""
    path = Path(results)
    files = sorted(path.glob("*.jsonl")) if path.is_dir() else [path] if path.is_file() else []
    written = [p.name for p in files if p.stat().st_size > 0]
    if not written:
        return f"; no result had finished, so {results} holds none from this run"
    if path.is_dir():
        return f"; results written so far are kept in {results} ({', '.join(written)}), and a rerun into it reuses them"
    return f"; results written so far are kept in {results}"


def entry() -> None:
    """The ``fourbar`` console command: :func:`main`, and after Ctrl-C an immediate exit (130)
    once the message is out, so that no interpreter shutdown waits on a killed worker pool."""
    code = main()
    if code == 130:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    sys.exit(code)


if __name__ == "__main__":
    entry()
