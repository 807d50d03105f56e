"""``growth --method exudyn-multipliers``: the Exudyn model's leading Floquet multipliers per
speed next to fem_core's converged reference (docs/formulation.md section 24)."""

from __future__ import annotations

import numpy as np

from .args import UNITS, given, load_case, refuse_unused, results_file, sampled_speeds, writable_file
from .exudyn import beam_field, mesh_text, report_failures, run_exudyn_tasks
from .output import note, print_json, print_table, write_csv


def multipliers_exudyn(args) -> int:
    """``growth --method exudyn-multipliers``: the Exudyn model's leading Floquet multipliers
    per speed next to fem_core's converged reference (10 modes, N1 = 64)."""

    from compare.crosscheck import REFERENCE_MODES, compare_multipliers, reference_multipliers
    from exudyn_models.integrator import check_speeds
    from exudyn_models.multipliers import MultiplierSettings
    from exudyn_models.tasks import MultiplierTask
    from fem_core.errors import ModeTrackingError

    from .caveats import warn_where_doubtful
    from .model_options import FEM_CORE_ONLY

    refuse_unused(args, FEM_CORE_ONLY, "by --method exudyn-multipliers (it integrates its own Exudyn model)")
    refuse_unused(
        args, ["--damping-ratio"], "by --method exudyn-multipliers (give its material damping as --damping BETA)"
    )
    mech = load_case(args)
    results_file(args.results)
    writable_file(args.csv, "csv")
    speeds = sampled_speeds(args, default_count=11)
    revolutions = given(args, "revolutions", MultiplierSettings().revolutions)
    settings = MultiplierSettings(
        elements_per_link=given(args, "elements_per_link", 8),
        beam=given(args, "beam", "ancf"),
        damping=args.damping,
        revolutions=revolutions,
        max_revolutions=max(MultiplierSettings().max_revolutions, revolutions),
    )
    check_speeds(mech, speeds, settings.elements_per_link, beam=settings.beam)
    try:  # before the Exudyn runs: its failure must not cost them
        reference = reference_multipliers(mech, speeds, args.damping)
    except ModeTrackingError as exc:
        note(f"fem_core's reference ({REFERENCE_MODES} modes) is not available for this mechanism: {exc}")
        reference = np.full((len(speeds), 2 * REFERENCE_MODES), np.nan, dtype=complex)
    tasks = [MultiplierTask(mech, float(w), settings) for w in speeds]
    records = run_exudyn_tasks(args, tasks, f"{mech.name} Exudyn multipliers")
    compared = [compare_multipliers(r, ref) for r, ref in zip(records, reference, strict=True)]
    rows = [_row(c, UNITS[args.units], args.units.replace("/", "_")) for c in compared]
    write_csv(args.csv, rows)
    failed = sum(not r.ok for r in records)
    if args.json:
        print_json(_multipliers_json(mech, settings, speeds, records, reference, compared))
    else:
        _print_multipliers(args, mech, settings, rows, compared)
    report_failures(records)
    warn_where_doubtful(mech, speeds, args.units, [args.results])
    return 1 if failed else 0


def _row(c, u: float, tag: str) -> dict:
    """One speed's comparison as a table row."""
    return {
        f"speed_{tag}": c.speed * u,
        "exudyn": c.exudyn_state,
        "fem_core": c.reference_state,
        "type_check": c.type_check,
        "exudyn_max_multiplier": abs(c.exudyn[0]) if c.exudyn else None,
        "fem_core_max_multiplier": abs(c.reference[0]) if c.reference else None,
        "modulus_deviation_pct": None if c.modulus_deviation is None else 100 * c.modulus_deviation,
        "numerical_damping": c.numerical_damping,
        "resolution_per_rev": c.resolution,
        "wall_time_s": c.wall_time,
        "status": c.status,
    }


def _multipliers_json(mech, settings, speeds, records, reference, compared) -> dict:
    from compare.crosscheck import REFERENCE_COEF_HARMONICS, REFERENCE_MODES
    from exudyn_models.multiplier_records import pairs

    return {
        "case": mech.name,
        "method": "exudyn-multipliers",
        "model": "linear-stability",
        "elements_per_link": settings.elements_per_link,
        **beam_field(settings.beam),
        "modes": settings.modes,
        "revolutions": [r.revolutions for r in records],  # per speed, of the finer run
        "damping": settings.damping,
        "speeds_rad_s": [float(w) for w in speeds],
        # per speed the multipliers as [re, im], largest modulus first (as --method floquet-modal)
        "multipliers": [r.multipliers or [] for r in records],
        "residuals": [r.multiplier_residuals or [] for r in records],
        "max_multiplier": [r.multiplier_per_revolution for r in records],
        "growth_per_revolution": [r.growth_per_revolution for r in records],
        # the leading multiplier's type where it leaves the unit circle (the verdict is
        # unstable), null where it lies on it within the run's resolution: a stable pair has
        # no type (it was "combination" for any complex pair, issue 20 item 6)
        "leading_kind": [r.leading_kind if r.verdict == "unstable" else None for r in records],
        "verdict": [r.verdict if r.ok else "failed" for r in records],
        "state": [c.exudyn_state for c in compared],  # 'stable' or the type, as fem_core's state
        # as the table: 1 - max|mu| only where fem_core is stable (elsewhere it is no damping)
        "numerical_damping": [c.numerical_damping for c in compared],
        # |mu_exudyn| / |mu_fem_core| - 1 of the leading one, where fem_core's max|mu| exceeds 1.1
        "modulus_deviation": [c.modulus_deviation for c in compared],
        "resolution_per_revolution": [r.resolution for r in records],
        "wall_time_s": [r.wall_time_s for r in records],
        "status": [r.status for r in records],
        "fem_core": {
            "settings": {"modes": REFERENCE_MODES, "coef_harmonics": REFERENCE_COEF_HARMONICS},
            "multipliers": [[] if np.isnan(ref[0]) else pairs(ref) for ref in reference],
            "state": [c.reference_state for c in compared],
        },
        "type_check": [c.type_check for c in compared],
    }


def _print_multipliers(args, mech, settings, rows, compared) -> None:
    from compare.crosscheck import LEADING_MULTIPLIERS, REFERENCE_COEF_HARMONICS, REFERENCE_MODES

    u, tag = UNITS[args.units], args.units.replace("/", "_")
    print(
        f"{mech.name}: Exudyn linear-stability mode, {mesh_text(settings)}, "
        f"2 x {settings.modes} perturbed copies, {settings.revolutions} to {settings.max_revolutions} revolutions; "
        "fem_core: modal Floquet, "
        f"{REFERENCE_MODES} modes, N1 = {REFERENCE_COEF_HARMONICS}"
    )
    print(
        "state: 'stable' or the leading multiplier's type (2pi real positive, 4pi real negative, combination a "
        "complex pair); Exudyn's is unstable where ln max|mu| exceeds the growth its run resolves at that speed "
        "(what halving the step moved it by, + 0.001); numerical_damping: 1 - max|mu| of Exudyn where fem_core is "
        "stable"
    )
    print_table(
        [
            (f"speed_{tag}", ".4f", 14),
            ("exudyn", "s", 11),
            ("fem_core", "s", 11),
            ("type_check", "s", 10),
            ("exudyn_max_multiplier", ".6g", 21),
            ("fem_core_max_multiplier", ".6g", 23),
            ("modulus_deviation_pct", "+.2f", 21),
            ("numerical_damping", ".2e", 17),
            ("resolution_per_rev", ".2e", 18),
        ],
        rows,
    )
    print(
        f"\nleading multipliers (largest {LEADING_MULTIPLIERS}), |mu| / arg mu (deg) / type ('circle': within "
        "0.001 of the unit circle), Exudyn | fem_core:"
    )
    for c in compared:
        print(f"  {c.speed * u:.4f} {args.units}:")
        for i in range(LEADING_MULTIPLIERS):
            sides = [c.exudyn[i] if i < len(c.exudyn) else None, c.reference[i] if i < len(c.reference) else None]
            print("    " + " | ".join(f"{_multiplier_text(m):>36}" for m in sides))


def _multiplier_text(mu) -> str:
    """|mu| / arg mu (deg) / its type where it lies outside the unit circle by more than
    RESOLUTION_FLOOR ('circle' within it, 'inside' below)."""
    from exudyn_models.multiplier_records import RESOLUTION_FLOOR
    from fem_core.stability.scan import multiplier_kind

    if mu is None:
        return "-"
    size = abs(mu)
    kind = (
        multiplier_kind(mu)
        if size > 1.0 + RESOLUTION_FLOOR
        else "circle"
        if size >= 1.0 - RESOLUTION_FLOOR
        else "inside"
    )
    return f"{size:10.6f} / {np.degrees(np.angle(mu)):+8.3f} / {kind:<11}"
