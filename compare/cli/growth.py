"""``fourbar growth``: the growth of small disturbances at crank speeds (fem_core's Floquet on
the modal or the nodal equations; Exudyn's time integration or multipliers)."""

from __future__ import annotations

from fem_core.elements import DEFAULT_ELEMENT
from fem_core.modal import force_analysis_scales

from .args import (
    UNITS,
    add_case,
    add_command,
    add_json_csv,
    add_max_seconds,
    add_speeds,
    add_units,
    checked,
    given,
    model_inputs,
    refuse_unused,
    sampled_speeds,
    writable_file,
)
from .caveats import resolution_warning, warn_where_doubtful
from .damping import (
    add_damping_ratio,
    damping_ratio,
    describe_equivalent,
)
from .modal_check import (
    add_model_choice,
    choose_model,
    growth_check,
    model_json,
    print_convergence,
    print_growth_check,
)
from .model_options import (
    EXUDYN_ONLY,
    MODAL_ONLY,
    add_exudyn_options,
    add_stability_model,
    knobs_text,
    modal_from_args,
)
from .output import note, print_json, print_table, write_csv


def register(sub) -> None:
    p = add_command(
        sub,
        "growth",
        "growth of small disturbances at crank speeds (Floquet, or Exudyn time integration)",
        [
            "fourbar growth case4 --speeds 95 120",
            "fourbar growth my.toml --speed-range 100:300:9 --modes 10 --coef-harmonics 64",
            "fourbar growth my.toml --speeds 160 250 --method exudyn --results my.jsonl",
            "fourbar growth case4 --speeds 98.4 120 221.7 --method exudyn-multipliers --json",
        ],
        exit_status="0 done, 1 some Exudyn run failed (reported per speed), 2 bad input, 130 interrupted",
    )
    add_case(p)
    add_speeds(p, default_count=11)
    add_units(p)
    p.add_argument(
        "--method",
        choices=tuple(GROWTH_METHODS),
        default="floquet-modal",
        help="floquet-modal: the paper's reduced equations; floquet-nodal: every nodal DOF (slow); "
        "exudyn: Exudyn's time integration (ANCF, or the beam of --beam); exudyn-multipliers: the Exudyn "
        "model's leading Floquet multipliers, next to fem_core's",
    )
    add_stability_model(p, modes=None)
    p.add_argument(
        "--damping",
        type=checked("damping", float, 0.0),
        default=0.0,
        metavar="BETA",
        help="stiffness-proportional material damping D = BETA K, seconds",
    )
    add_damping_ratio(
        p,
        "exact in floquet-modal; floquet-nodal and exudyn take its stiffness-proportional equivalent "
        "BETA = 2 Z / w1 (w1: the first mode's cycle-mean frequency)",
    )
    add_max_seconds(
        p,
        "floquet-nodal: refuse a speed whose estimated integration time exceeds this (s; default 600); "
        "floquet-modal: the model sequence's time budget (s; default 120)",
    )
    add_exudyn_options(p, revolutions=12, multipliers=True)
    add_model_choice(p)
    add_json_csv(p)
    p.set_defaults(func=cmd_growth)


def cmd_growth(args) -> int:
    return GROWTH_METHODS[args.method](args)


def _exudyn(args) -> int:
    from .exudyn import growth_exudyn

    return growth_exudyn(args)


def _exudyn_multipliers(args) -> int:
    from .exudyn_multipliers import multipliers_exudyn

    return multipliers_exudyn(args)


def _floquet_modal(args) -> int:  # --max-seconds: the model sequence's time budget
    return _fem_core_growth(args, _modal_growth)


def _floquet_nodal(args) -> int:
    refuse_unused(args, MODAL_ONLY, "by --method floquet-nodal (it integrates every nodal DOF, no modes)")
    return _fem_core_growth(args, _nodal_growth)


def _fem_core_growth(args, compute) -> int:
    """A fem_core method's table, CSV and JSON; ``compute(args, mech, system, speeds, zeta)``
    gives (StabilityResult, ModelChoice or None, modal check or None, damping equivalent or None)."""
    refuse_unused(
        args, EXUDYN_ONLY, f"by --method {args.method} (Exudyn options: for --method exudyn or exudyn-multipliers)"
    )
    mech, system = model_inputs(args)
    writable_file(args.csv, "csv")
    speeds = sampled_speeds(args, default_count=11)
    zeta = damping_ratio(args)
    result, choice, check, equivalent = compute(args, mech, system, speeds, zeta)
    u = UNITS[args.units]
    key = f"speed_{args.units.replace('/', '_')}"
    r = result
    columns = zip(speeds, r.growth_rate_per_s, r.growth_per_revolution, r.max_multiplier, r.stable, strict=True)
    rows = [
        {
            key: float(w * u),
            "growth_rate_per_s": float(g),
            "growth_per_revolution": float(r),
            "max_multiplier": float(m),
            "verdict": "stable" if st else "unstable",
        }
        for w, g, r, m, st in columns
    ]
    write_csv(args.csv, rows)
    if args.json:
        print_json(_growth_json(args, mech, speeds, result, zeta, equivalent, check, choice))
    else:
        _print_growth(args, system, rows, result, zeta, check, choice, speeds)
    warn_where_doubtful(mech, speeds, args.units)
    return 0


def _modal_growth(args, mech, system, speeds, zeta):
    """(StabilityResult, ModelChoice, modal check, None) of --method floquet-modal."""
    from fem_core.stability import Floquet, PeriodicSystem

    choice = choose_model(args, system, mech.name, speeds=speeds, pointwise=True)
    modal = choice.modal or modal_from_args(args, system)
    if choice.modal is not None:
        resolution_warning(modal, args.coef_harmonics)
    periodic = choice.periodic or PeriodicSystem.from_modal(modal, args.coef_harmonics)
    result = Floquet().stability(periodic, speeds, damping=args.damping, damping_ratio=zeta)
    return result, choice, growth_check(args, system, speeds, result, choice), None


def _nodal_growth(args, mech, system, speeds, zeta):
    """(StabilityResult, None, None, the damping ratio's stiffness-proportional equivalent or
    None) of --method floquet-nodal (no modes, so no model choice and no modal check)."""
    from fem_core.stability.nodal import NodalFloquet

    nodal = NodalFloquet(
        system,
        args.axial_force_scale,
        damping=args.damping,
        force_analysis_scale=args.force_analysis_scale,
        max_seconds=given(args, "max_seconds", 600.0),
        progress=True,  # its own bar over the steps of all speeds, on a terminal only
        damping_ratio=zeta,
    )
    equivalent = None
    if zeta:
        equivalent = {"beta_s": nodal.equivalent_beta, "reference_frequency_rad_s": nodal.reference_frequency}
        note(describe_equivalent(zeta, nodal.equivalent_beta, nodal.reference_frequency, args.units))
    return _nodal_stability(nodal, speeds), None, None, equivalent


def _growth_json(args, mech, speeds, result, zeta, equivalent, check, choice) -> dict:
    return {
        "case": mech.name,
        "method": args.method,
        # the discretisation and (modal methods) the sweep the model was made of; null where the
        # method has none (the nodal route has no modal sweep)
        "element": given(args, "element", DEFAULT_ELEMENT),
        "mesh": list(mech.mesh),
        "nfft": None if args.method == "floquet-nodal" else given(args, "nfft", None),
        "derivative": None if args.method == "floquet-nodal" else given(args, "derivative", None),
        "axial_force_scale": args.axial_force_scale,
        "force_analysis_scale": list(force_analysis_scales(args.force_analysis_scale)),  # (S_P, S_a)
        "damping_s": args.damping,
        "damping_ratio": zeta,
        "damping_ratio_equivalent": equivalent,
        "speeds_rad_s": speeds.tolist(),
        "growth_rate_per_s": result.growth_rate_per_s.tolist(),
        "growth_per_revolution": result.growth_per_revolution.tolist(),
        "max_multiplier": result.max_multiplier.tolist(),
        "stable": result.stable.tolist(),
        # every multiplier as [re, im], largest modulus first (as --method exudyn-multipliers)
        "multipliers": [
            [[float(m.real), float(m.imag)] for m in sorted(row, key=abs, reverse=True)] for row in result.multipliers
        ],
        **({"modal_check": check} if check is not None else {}),
        **model_json(choice),
    }


def _print_growth(args, system, rows, result, zeta, check, choice, speeds) -> None:
    u = UNITS[args.units]
    damped = (
        f"; modal damping ratio {zeta:g}" if zeta else (f"; damping D = {args.damping:g} s x K" if args.damping else "")
    )
    knobs = knobs_text(args.axial_force_scale, args.force_analysis_scale)
    print(f"{system.describe()}; method {args.method}{damped}{knobs}")
    if choice is not None:
        print_convergence(choice, args.units, u)
    print(f"verdict: unstable where max|mu| > 1 + {result.tolerance:.0e} (any growth at all)")
    key = f"speed_{args.units.replace('/', '_')}"
    print_table(
        [
            (key, ".4f", 14),
            ("growth_rate_per_s", ".5g", 18),
            ("growth_per_revolution", ".4g", 22),
            ("max_multiplier", ".6g", 14),
            ("verdict", "s", 9),
        ],
        rows,
    )
    print_growth_check(args, check, speeds, u)


def _nodal_stability(nodal, speeds):
    """The nodal route with its cost stated first (it is seconds to minutes per speed); speeds
    beyond its budgets are refused before any integration."""
    costs = [nodal.check(w) for w in speeds]
    note(
        f"floquet-nodal: {len(costs)} speed(s), about {sum(c.seconds for c in costs):.3g} s in all "
        f"(largest: {max(costs, key=lambda c: c.seconds).describe()})"
    )
    return nodal.stability(speeds)


#: ``--method`` -> the function that answers it (args -> exit status): a new method is one entry
#: here and its function, in this module or its own.
GROWTH_METHODS = {
    "floquet-modal": _floquet_modal,
    "floquet-nodal": _floquet_nodal,
    "exudyn": _exudyn,
    "exudyn-multipliers": _exudyn_multipliers,
}
