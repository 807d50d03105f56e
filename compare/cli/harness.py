"""``fourbar report``, ``baseline save``, ``regress`` and ``bench``: the validation report, the
regression harness for element formulations, and the benchmark figures."""

from __future__ import annotations

from pathlib import Path

from fem_core.elements import DEFAULT_ELEMENT, get_element
from fem_core.errors import FourbarInputError
from fem_core.mechanism import BUILTIN_CASES

from .args import (
    Formatter,
    add_command,
    add_element,
    add_executor,
    add_figure_format,
    checked,
    figure_formats,
    writable_dir,
)
from .output import print_json


def register(sub) -> None:
    _register_report(sub)
    _register_baseline(sub)
    _register_regress(sub)
    _register_bench(sub)


def _register_report(sub) -> None:
    p = add_command(
        sub,
        "report",
        "the validation report: the paper reproduced, fem_core cross-checked against Exudyn",
        ["fourbar report --quick", "fourbar report --out results/full --full --workers 2"],
        exit_status="0 every check passes, 1 a check fails, 2 bad input, 130 interrupted",
    )
    p.add_argument("--out", type=Path, metavar="DIR", default=Path("results"), help="output folder")
    add_figure_format(p)
    group = p.add_mutually_exclusive_group()
    group.add_argument("--quick", action="store_true", help="coarser sweeps, fewer Exudyn speeds (minutes)")
    group.add_argument("--full", action="store_true", help="denser curves and more speeds (longer)")
    p.add_argument("--cases", default=",".join(BUILTIN_CASES), help="comma-separated paper cases")
    add_executor(p)
    p.add_argument("--fresh", action="store_true", help="recompute everything, ignoring an earlier run in --out")
    p.add_argument("--json", action="store_true", help="print the summary (checks) as one JSON object")
    p.set_defaults(func=cmd_report)


def _register_baseline(sub) -> None:
    p = add_command(
        sub,
        "baseline",
        "store the regression baseline of an element formulation",
        ["fourbar baseline save --element hermite-2node"],
    )
    bsub = p.add_subparsers(dest="baseline_command", required=True, metavar="save", parser_class=type(p))
    q = bsub.add_parser(
        "save",
        help="compute the baseline numbers of an element and write ELEMENT.json",
        formatter_class=Formatter,
    )
    add_element(q, DEFAULT_ELEMENT, "element formulation")
    q.add_argument("--out", type=Path, metavar="DIR", default=Path("results") / "baseline", help="output folder")
    q.set_defaults(func=cmd_baseline_save)


def _register_regress(sub) -> None:
    p = add_command(
        sub,
        "regress",
        "recompute an element's baseline numbers and report what moved",
        ["fourbar regress", "fourbar regress --element hermite-2node --json"],
        exit_status="0 no regression, 1 a regression, 2 bad input",
    )
    add_element(p, DEFAULT_ELEMENT, "element formulation")
    p.add_argument(
        "--baseline",
        type=Path,
        help="baseline folder (default: results/baseline if it holds one, else the baseline shipped with the package)",
    )
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=cmd_regress)


def _register_bench(sub) -> None:
    p = add_command(
        sub, "bench", "timings of the expensive stages (median of repeats)", ["fourbar bench --repeats 3 --no-exudyn"]
    )
    p.add_argument(
        "--repeats", type=checked("repeats", int, 1), default=5, help="repeats per figure (each Exudyn figure too)"
    )
    p.add_argument("--no-exudyn", action="store_true", help="leave out the Exudyn figures (about a minute)")
    p.add_argument(
        "--no-converged",
        action="store_true",
        help="leave out the converged-model figures (case 1's converged critical-speeds, the steel 10-mode scan; "
        "about a minute)",
    )
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=cmd_bench)


def cmd_report(args) -> int:
    from compare.report import run_report
    from compare.sweep import make_executor

    cases = tuple(c.strip() for c in args.cases.split(",") if c.strip())
    unknown = [c for c in cases if c not in BUILTIN_CASES]
    if unknown or not cases:
        raise FourbarInputError(f"cases = {args.cases!r}: choose from {', '.join(BUILTIN_CASES)}")
    writable_dir(args.out)
    formats = figure_formats(args)
    profile = "quick" if args.quick else "full" if args.full else "default"
    executor = make_executor(args.workers, args.scheduler)
    try:
        report = run_report(args.out, profile, cases, executor, fresh=args.fresh, figure_formats=formats)
    except KeyboardInterrupt:
        executor.terminate()
        args.results = args.out  # its .jsonl records: the next report into this folder reuses them
        raise
    finally:
        executor.close()
    failed = [c for c in report.checks if c.passed is False]
    passed = sum(c.passed is True for c in report.checks)
    if args.json:
        import json

        print_json(json.loads((args.out / "summary.json").read_text()))
        return 1 if failed else 0
    print(f"wrote {args.out / 'report.md'}: {passed} checks pass, {len(failed)} fail")
    for c in failed:
        print(f"  FAIL {c.name}: measured {c.measured}, tolerance {c.tolerance}")
    return 1 if failed else 0


def cmd_baseline_save(args) -> int:
    from compare.baseline import save_baseline

    get_element(args.element)
    writable_dir(args.out)
    print(f"wrote {save_baseline(args.element, args.out)}")
    return 0


def cmd_regress(args) -> int:
    from compare.baseline import SPREAD_FACTOR, regress

    get_element(args.element)
    result = regress(args.element, args.baseline)
    if args.json:
        print_json(result.as_json())
        return 1 if result.regressions else 0
    print(
        f"element {result.element} against {result.baseline} (computed with {result.baseline_element}; "
        f"tolerances '{result.tolerance_set}'; each value may also move by {SPREAD_FACTOR:g} x its stored "
        "round-off spread)"
    )
    print(_tolerance_reason(result))
    moved = result.machine_differences()
    if not result.baseline_provenance:
        print("this machine: the baseline records no provenance")
    elif moved:
        print("this machine differs from the baseline's: " + "; ".join(moved))
    else:
        print("this machine matches the baseline's provenance (" + ", ".join(result.provenance) + ")")
    print(
        f"{'quantity':>16} {'largest difference':>19} {'at':<34} {'declared':>9} {'spread':>9} "
        f"{'allowed':>9} values  regressions"
    )
    for quantity in result.tolerances:
        group = [d for d in result.differences if d.quantity == quantity]
        if not group:
            continue
        worst = max(group, key=lambda d: d.difference / d.allowed if d.allowed else float("inf"))
        bad = sum(not d.passed for d in group)
        where = f"{worst.label} [{worst.index}]"
        spread = "n/a" if worst.spread is None else f"{worst.spread:.3g}"
        print(
            f"{quantity:>16} {worst.difference:19.3g} {where:<34} {worst.declared:9.3g} {spread:>9} "
            f"{worst.allowed:9.3g} {len(group):6d}  {bad}"
        )
    for d in result.differences:
        if not d.passed:
            print(f"  MOVED {d.quantity} {d.label} [{d.index}]: {d.baseline} -> {d.now} (allowed {d.allowed:.3g})")
    if result.limit_element:
        _print_physics_moves(result)
    print("no regressions" if not result.regressions else f"{result.regressions} regressions")
    return 1 if result.regressions else 0


def _tolerance_reason(result) -> str:
    if result.limit_element:
        return (
            f"why: {result.element} models shear deformation and rotary inertia, which the baseline's "
            f"{result.baseline_element} does not, so its numbers move for two reasons. Discretisation: its "
            f"Euler-Bernoulli limit (extrapolated from it and {result.limit_element}, kappa G A x 10 and rho I / 10) "
            "is held to the 'other' tolerances of a different formulation. Physics: the element against that "
            "limit, listed below and never a regression."
        )
    if result.tolerance_set == "same":
        return (
            "why: the baseline's own element, so the tolerances are 'same': at least 100 times the round-off "
            "measured across BLAS kernels and thread counts"
        )
    return (
        f"why: another formulation than the baseline's {result.baseline_element}, so the tolerances are "
        "'other': the discretisation difference two Euler-Bernoulli elements show on the regression mesh"
    )


def _print_physics_moves(result) -> None:
    """Per case and quantity: the largest move of the element from its Euler-Bernoulli limit
    (relative for frequencies and critical speeds, absolute for harmonics (Hz) and growth rates
    (per revolution))."""
    print(f"the physics' moves ({result.element} against its Euler-Bernoulli limit):")
    print(f"{'case':>8} {'quantity':>16} {'largest move':>14} {'at':<30} {'values lower':>12}")
    relative = ("frequencies", "critical_speeds")
    cases = dict.fromkeys(m.case for m in result.physics_moves)
    for case in cases:
        for quantity in dict.fromkeys(m.quantity for m in result.physics_moves):
            group = [m for m in result.physics_moves if m.case == case and m.quantity == quantity]
            if not group:
                continue
            if any(m.change is None for m in group):
                print(f"{case:>8} {quantity:>16} {'count changed':>14}")
                continue
            size = (lambda m: abs(m.relative or 0.0)) if quantity in relative else (lambda m: abs(m.change))
            worst = max(group, key=size)
            value = f"{worst.relative:+.3g} rel" if quantity in relative else f"{worst.change:+.3g}"
            lower = sum(m.change < 0.0 for m in group)
            at = f"{worst.label} [{worst.index}]"
            print(f"{case:>8} {quantity:>16} {value:>14} {at:<30} {lower:>5} of {len(group)}")


def cmd_bench(args) -> int:
    from compare.bench import format_benchmarks, run_benchmarks

    figures = run_benchmarks(repeats=args.repeats, exudyn=not args.no_exudyn, converged=not args.no_converged)
    if args.json:
        print_json(figures)
        return 0
    print(format_benchmarks(figures))
    return 0
