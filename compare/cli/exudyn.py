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


def mesh_text(settings) -> str:
    """'8 ANCF elements per flexible link' or the geometrically exact beam's."""
    from exudyn_models.beams import beam_family

    return f"{settings.elements_per_link} {beam_family(settings.beam).label} elements per flexible link"


def beam_field(beam: str) -> dict:
    """The JSON's beam field: absent for ANCF (the output of an ANCF run is what it was)."""
    from exudyn_models.beams import DEFAULT_BEAM

    return {} if beam == DEFAULT_BEAM else {"beam": beam}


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
    common = {
        "elements_per_link": given(args, "elements_per_link", 8),
        "damping": beta,
        "beam": given(args, "beam", "ancf"),
        **changes,
    }
    if linear_stability:
        settings = RunSettings(revolutions=revolutions, max_revolutions=max(40, revolutions), **common)
    else:
        settings = RunSettings.full_model(revolutions, **common)
    # refuse what would not finish, before starting
    check_speeds(mech, speeds, settings.elements_per_link, beam=settings.beam)
    return run_exudyn_tasks(args, [SpeedTask(mech, float(w), settings) for w in speeds], label), settings


def run_exudyn_tasks(args, tasks, label: str):
    """The records (:class:`~exudyn_models.records.SpeedRecord`) of ``tasks`` from the executor
    of ``--workers`` / ``--scheduler``, reusing the records of ``--results`` whose whole key
    matches and appending the new ones."""
    from compare.sweep import make_executor, run_sweep
    from exudyn_models.records import SpeedRecord
    from exudyn_models.tasks import run_task

    executor = make_executor(args.workers, args.scheduler)
    try:
        records = run_sweep(run_task, tasks, results=args.results, executor=executor, progress=label)
    except KeyboardInterrupt:
        executor.terminate()
        raise
    finally:
        executor.close()
    if args.results is not None:
        note(records.reuse_note(args.results))
    return [SpeedRecord.from_json(r) for r in records]


def growth_exudyn(args) -> int:
    from .caveats import warn_where_doubtful
    from .damping import exudyn_damping
    from .model_options import FEM_CORE_ONLY

    refuse_unused(args, FEM_CORE_ONLY, "by --method exudyn (it integrates its own Exudyn model)")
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
        print_json(_growth_json(mech, speeds, records, rows, settings, damping))
    else:
        _print_growth(mech, settings, rows, tag)
    report_failures(records)
    warn_where_doubtful(mech, speeds, args.units, [args.results])
    return 1 if failed else 0


def _growth_json(mech, speeds, records, rows, settings, damping) -> dict:
    def get(key):
        return [getattr(r, key) for r in records]

    return {
        "case": mech.name,
        "method": "exudyn",
        "model": "linear-stability",
        "elements_per_link": settings.elements_per_link,
        **beam_field(settings.beam),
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


def _print_growth(mech, settings, rows, tag: str) -> None:
    from exudyn_models.settings import STABLE_GROWTH

    print(f"{mech.name}: Exudyn linear-stability mode, {mesh_text(settings)}")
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


def cmd_validity(args) -> int:
    from compare.crosscheck import REFERENCE_MODES, reference_growth_where_resolved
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
    tag = args.units.replace("/", "_")
    rows = [_validity_row(r, g_lin, UNITS[args.units], tag) for r, g_lin in zip(records, linear, strict=True)]
    write_csv(args.csv, rows)
    failed = sum(r["state"] == "failed" for r in rows)
    if args.json:
        print_json(_validity_json(mech, settings, speeds, rows, linear))
        report_failures(records)
        return 1 if failed else 0
    print(
        f"{mech.name}: full Exudyn model ({mesh_text(settings)}) next to "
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
    report_failures(records)
    return 1 if failed else 0


def _validity_row(r, g_lin: float, u: float, tag: str) -> dict:
    """One speed of ``validity``: the full model's record next to the reference's growth."""
    from compare.crosscheck import reference_verdict

    ok = r.ok
    return {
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


def _validity_json(mech, settings, speeds, rows, linear) -> dict:
    from compare.crosscheck import REFERENCE_COEF_HARMONICS, REFERENCE_MODES

    def get(key):
        return [row[key] for row in rows]

    return {
        "case": mech.name,
        "model": "full",
        "elements_per_link": settings.elements_per_link,
        **beam_field(settings.beam),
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


def report_failures(records) -> None:
    for r in records:
        if not r.ok:
            note(f"failed at {r.speed_rad_s:.6g} rad/s: {r.status}")
