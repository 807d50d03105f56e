"""The Exudyn sweeps of the command line: ``growth --method exudyn`` and ``validity``.

A run that fails (a Newton failure from runaway deflection, say) is reported for its speed as
failed, with its reason, never as a physical verdict; the sweep goes on, and the command then
exits with status 1.
"""

from __future__ import annotations

import numpy as np

from .args import (
    UNITS,
    add_case,
    add_command,
    add_json_csv,
    add_speeds,
    add_units,
    checked,
    given,
    load_case,
    refuse_unused,
    results_file,
    sampled_speeds,
    writable_file,
)
from .output import note, print_json, print_table, write_csv


def register(sub) -> None:
    from .model_options import add_exudyn_options

    p = add_command(
        sub,
        "validity",
        "the full (nonlinear) Exudyn model: forced deflection, axial force, boundedness per speed",
        ["fourbar validity case1 --speed-range 5:30:6", "fourbar validity my.toml --speeds 5 10 40 --csv validity.csv"],
        exit_status="0 done, 1 some run failed (reported per speed), 2 bad input, 130 interrupted",
    )
    add_case(p)
    add_speeds(p, default_count=6)
    add_units(p)
    p.add_argument(
        "--damping", type=checked("damping", float, 0.0), default=0.0, metavar="BETA", help="material damping, s"
    )
    add_exudyn_options(p, revolutions=8)
    add_json_csv(p)
    p.set_defaults(func=cmd_validity)


def exudyn_sweep(args, mech, speeds, linear_stability: bool, label: str, damping: float | None = None, **changes):
    """Run the Exudyn tasks of ``speeds`` on the executor of ``--workers`` / ``--scheduler``,
    reusing the records of ``--results`` whose whole key matches; ``damping``: beta (s), default
    ``--damping``. ``changes``: other run settings than the command line's (the full model's
    ``samples`` per revolution, say)."""
    from exudyn_models.growth import RunSettings
    from exudyn_models.integrator import check_speeds
    from exudyn_models.tasks import SpeedTask

    revolutions = given(args, "revolutions", 12 if linear_stability else 8)
    beta = args.damping if damping is None else damping
    common = {"elements_per_link": given(args, "elements_per_link", 8), "damping": beta, **changes}
    if linear_stability:
        settings = RunSettings(revolutions=revolutions, max_revolutions=max(40, revolutions), **common)
    else:
        settings = RunSettings.full_model(revolutions, **common)
    check_speeds(mech, speeds, settings.elements_per_link)  # refuse what would not finish, before starting
    return run_exudyn_tasks(args, [SpeedTask(mech, float(w), settings) for w in speeds], label), settings


def run_exudyn_tasks(args, tasks, label: str):
    """The records (:class:`~exudyn_models.records.SpeedRecord`) of ``tasks`` from the executor
    of ``--workers`` / ``--scheduler``, reusing the records of ``--results`` whose whole key
    matches and appending the new ones."""
    from compare.sweep import make_executor, run_sweep
    from exudyn_models.records import SpeedRecord
    from exudyn_models.tasks import run_task, task_key

    executor = make_executor(args.workers, args.scheduler)
    try:
        records = run_sweep(run_task, tasks, task_key, args.results, executor, progress=label)
    except KeyboardInterrupt:
        executor.terminate()
        raise
    finally:
        executor.close()
    if args.results is not None:
        note(records.reuse_note(args.results))
    return [SpeedRecord.from_json(r) for r in records]


def growth_exudyn(args) -> int:
    from exudyn_models.settings import STABLE_GROWTH

    from .caveats import warn_where_doubtful
    from .damping import exudyn_damping
    from .model_options import FEM_CORE_ONLY

    refuse_unused(args, FEM_CORE_ONLY, "by --method exudyn (it integrates its own ANCF model)")
    mech = load_case(args)
    results_file(args.results)
    writable_file(args.csv, "csv")
    speeds = sampled_speeds(args, default_count=11)
    damping = exudyn_damping(args, mech)
    records, settings = exudyn_sweep(args, mech, speeds, True, f"{mech.name} Exudyn growth", damping["beta"])
    u, tag = UNITS[args.units], args.units.replace("/", "_")
    rows = [
        {
            f"speed_{tag}": r.speed_rad_s * u,
            "growth_rate_per_s": r.growth_rate_per_s,
            "growth_per_revolution": r.growth_per_revolution,
            "converged": r.converged,
            "peak_deflection_m": r.peak_deflection_m,
            "verdict": r.verdict if r.ok else "failed",
            "status": r.status,
        }
        for r in records
    ]
    write_csv(args.csv, rows)
    failed = sum(not r.ok for r in records)
    if args.json:

        def get(key):
            return [getattr(r, key) for r in records]

        print_json(
            {
                "case": mech.name,
                "method": "exudyn",
                "model": "linear-stability",
                "elements_per_link": settings.elements_per_link,
                "damping": damping["beta"],
                "damping_ratio": damping["damping_ratio"],
                "damping_reference_frequency_rad_s": damping["reference_frequency"],
                "speeds_rad_s": [float(w) for w in speeds],
                "growth_rate_per_s": get("growth_rate_per_s"),
                "growth_per_revolution": get("growth_per_revolution"),
                # the growth factor per revolution, the Exudyn counterpart of max |mu|
                "max_multiplier": get("multiplier_per_revolution"),
                "verdict": [row["verdict"] for row in rows],
                "converged": get("converged"),
                "peak_deflection_m": get("peak_deflection_m"),
                "wall_time_s": get("wall_time_s"),
                "status": get("status"),
            }
        )
        _report_failures(records)
        warn_where_doubtful(mech, speeds, args.units, [args.results])
        return 1 if failed else 0
    print(f"{mech.name}: Exudyn linear-stability mode, {settings.elements_per_link} ANCF elements per flexible link")
    print(
        f"verdict: unstable where the growth exceeds {STABLE_GROWTH:g} per revolution (what a run of this length "
        "resolves; fem_core's Floquet calls any growth unstable); converged False: the step halving or the larger "
        "perturbation moved the growth by more than 5 % (or 0.01 per revolution): take it as a lower bound"
    )
    print_table(
        [
            (f"speed_{tag}", ".4f", 14),
            ("growth_rate_per_s", ".5g", 18),
            ("growth_per_revolution", ".4g", 22),
            ("converged", "s", 9),
            ("peak_deflection_m", ".3g", 17),
            ("verdict", "s", 9),
        ],
        rows,
    )
    _report_failures(records)
    warn_where_doubtful(mech, speeds, args.units, [args.results])
    return 1 if failed else 0


def multipliers_exudyn(args) -> int:
    """``growth --method exudyn-multipliers``: the Exudyn model's leading Floquet multipliers
    per speed next to fem_core's converged reference (10 modes, N1 = 64)."""

    from compare.crosscheck import (
        LEADING_MULTIPLIERS,
        REFERENCE_COEF_HARMONICS,
        REFERENCE_MODES,
        compare_multipliers,
        reference_multipliers,
    )
    from exudyn_models.integrator import check_speeds
    from exudyn_models.multipliers import MultiplierSettings, pairs
    from exudyn_models.tasks import MultiplierTask
    from fem_core.errors import ModeTrackingError

    from .caveats import warn_where_doubtful
    from .model_options import FEM_CORE_ONLY

    refuse_unused(args, FEM_CORE_ONLY, "by --method exudyn-multipliers (it integrates its own ANCF model)")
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
        damping=args.damping,
        revolutions=revolutions,
        max_revolutions=max(MultiplierSettings().max_revolutions, revolutions),
    )
    check_speeds(mech, speeds, settings.elements_per_link)
    try:  # before the Exudyn runs: its failure must not cost them
        reference = reference_multipliers(mech, speeds, args.damping)
    except ModeTrackingError as exc:
        note(f"fem_core's reference ({REFERENCE_MODES} modes) is not available for this mechanism: {exc}")
        reference = np.full((len(speeds), 2 * REFERENCE_MODES), np.nan, dtype=complex)
    tasks = [MultiplierTask(mech, float(w), settings) for w in speeds]
    records = run_exudyn_tasks(args, tasks, f"{mech.name} Exudyn multipliers")
    compared = [compare_multipliers(r, ref) for r, ref in zip(records, reference, strict=True)]
    u, tag = UNITS[args.units], args.units.replace("/", "_")
    rows = [
        {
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
        for c in compared
    ]
    write_csv(args.csv, rows)
    failed = sum(not r.ok for r in records)
    if args.json:
        print_json(
            {
                "case": mech.name,
                "method": "exudyn-multipliers",
                "model": "linear-stability",
                "elements_per_link": settings.elements_per_link,
                "modes": settings.modes,
                "revolutions": [r.revolutions for r in records],  # per speed, of the finer run
                "damping": args.damping,
                "speeds_rad_s": [float(w) for w in speeds],
                # per speed the multipliers as [re, im], largest modulus first (as --method floquet-modal)
                "multipliers": [r.multipliers or [] for r in records],
                "residuals": [r.multiplier_residuals or [] for r in records],
                "max_multiplier": [r.multiplier_per_revolution for r in records],
                "growth_per_revolution": [r.growth_per_revolution for r in records],
                "leading_kind": [r.leading_kind for r in records],
                "verdict": [r.verdict if r.ok else "failed" for r in records],
                "numerical_damping": [r.numerical_damping for r in records],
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
        )
        _report_failures(records)
        warn_where_doubtful(mech, speeds, args.units, [args.results])
        return 1 if failed else 0
    print(
        f"{mech.name}: Exudyn linear-stability mode, {settings.elements_per_link} ANCF elements per flexible link, "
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
    _report_failures(records)
    warn_where_doubtful(mech, speeds, args.units, [args.results])
    return 1 if failed else 0


def _multiplier_text(mu) -> str:
    """|mu| / arg mu (deg) / its type where it lies outside the unit circle by more than
    RESOLUTION_FLOOR ('circle' within it, 'inside' below)."""
    from exudyn_models.multipliers import RESOLUTION_FLOOR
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


def cmd_validity(args) -> int:
    from compare.crosscheck import (
        REFERENCE_COEF_HARMONICS,
        REFERENCE_MODES,
        reference_growth_where_resolved,
        reference_verdict,
    )
    from fem_core.errors import ModeTrackingError

    mech = load_case(args)
    results_file(args.results)
    writable_file(args.csv, "csv")
    speeds = sampled_speeds(args, default_count=6)
    try:  # before the Exudyn runs: its failure must not cost them
        linear = reference_growth_where_resolved(mech, speeds, args.damping)
    except ModeTrackingError as exc:
        note(f"fem_core's linear reference ({REFERENCE_MODES} modes) is not available for this mechanism: {exc}")
        linear = np.full(len(speeds), np.nan)
    records, settings = exudyn_sweep(args, mech, speeds, False, f"{mech.name} Exudyn full model")
    u, tag = UNITS[args.units], args.units.replace("/", "_")
    rows = []
    for r, g_lin in zip(records, linear, strict=True):
        ok = r.ok
        rows.append(
            {
                f"speed_{tag}": r.speed_rad_s * u,
                "state": ("bounded" if r.bounded else "unbounded") if ok else "failed",
                "peak_deflection_m": r.peak_deflection_m if ok else None,
                "deflection_ratio": r.peak_deflection_ratio if ok else None,
                "compression_ratio": r.peak_compression_ratio if ok else None,
                "small_deflection": r.small if ok else None,
                "growth_per_revolution": r.growth_per_revolution if ok else None,
                "fem_core_growth_per_revolution": float(g_lin),
                # below the reference's lowest resolved speed there is no linear verdict
                "fem_core_verdict": reference_verdict(g_lin) if np.isfinite(g_lin) else "unresolved",
                "status": r.status,
            }
        )
    write_csv(args.csv, rows)
    failed = sum(r["state"] == "failed" for r in rows)
    if args.json:
        get = lambda key: [row[key] for row in rows]  # noqa: E731
        print_json(
            {
                "case": mech.name,
                "model": "full",
                "elements_per_link": settings.elements_per_link,
                "speeds_rad_s": [float(w) for w in speeds],
                "state": get("state"),
                "peak_deflection_m": get("peak_deflection_m"),
                "peak_deflection_ratio": get("deflection_ratio"),
                "peak_compression_ratio": get("compression_ratio"),
                "bounded": [None if row["state"] == "failed" else row["state"] == "bounded" for row in rows],
                "small_deflection": get("small_deflection"),
                "growth_per_revolution": get("growth_per_revolution"),
                "status": get("status"),
                "fem_core": {
                    "settings": {"modes": REFERENCE_MODES, "coef_harmonics": REFERENCE_COEF_HARMONICS},
                    "growth_per_revolution": linear.tolist(),
                    "verdict": get("fem_core_verdict"),
                },
            }
        )
        _report_failures(records)
        return 1 if failed else 0
    print(
        f"{mech.name}: full Exudyn model ({settings.elements_per_link} ANCF elements per flexible link) next to "
        f"fem_core's linear verdict ({REFERENCE_MODES} modes)"
    )
    print_table(
        [
            (f"speed_{tag}", ".4f", 14),
            ("state", "s", 9),
            ("peak_deflection_m", ".3g", 17),
            ("deflection_ratio", ".4f", 16),
            ("compression_ratio", ".3g", 17),
            ("growth_per_revolution", ".4g", 21),
            ("fem_core_verdict", "s", 16),
        ],
        rows,
    )
    _report_failures(records)
    return 1 if failed else 0


def _report_failures(records) -> None:
    for r in records:
        if not r.ok:
            note(f"failed at {r.speed_rad_s:.6g} rad/s: {r.status}")
