"""``--check-modes``: every modal verdict of ``critical-speeds`` and ``growth`` checked against the
converged reference model (10 modes, N1 = 64), and what changes said (docs/formulation.md section
12.1)."""

from __future__ import annotations

import numpy as np

from fem_core.stability.convergence import CHECK_COEF_HARMONICS, CHECK_MODES

from .args import checked
from .output import Progress, note

#: Speeds whose growth per revolution differs by more than this (relative, where either exceeds
#: GROWTH_FLOOR) count as changed by the check.
GROWTH_RTOL = 0.1
GROWTH_FLOOR = 1e-3


def add_check_modes(p) -> None:
    p.add_argument(
        "--check-modes",
        type=checked("check-modes", int, 0),
        default=CHECK_MODES,
        metavar="N",
        help=f"check the verdicts against N modes (N1 = {CHECK_COEF_HARMONICS}) and say where they change; "
        "0: no check (it is skipped where --modes is at least N)",
    )


def wanted(args) -> bool:
    return args.check_modes > args.modes


def critical_speeds_check(args, analysis, label: str):
    """The modal check of a critical-speeds analysis, with a progress bar (None: not wanted)."""
    from fem_core.stability.convergence import modal_check

    if not wanted(args):
        return None
    with Progress(f"{label}: modal check, {args.check_modes} modes") as bar:
        return modal_check(analysis, args.check_modes, progress=bar.start)


def growth_check(args, modal, speeds, result, zeta) -> dict | None:
    """The reference model's growth at the same speeds and the speeds whose verdict or growth
    (by more than :data:`GROWTH_RTOL`) it changes; None where not wanted."""
    from fem_core.stability import Floquet
    from fem_core.stability.convergence import reference_model

    if not wanted(args):
        return None
    if args.damping:
        return {"checked": False, "notes": ["not checked with --damping (the reference has no beta K matrices)"]}
    periodic, used, why = reference_model(modal, args.check_modes, CHECK_COEF_HARMONICS)
    notes = [why] if why else []
    if periodic is None:
        return {"checked": False, "notes": notes}
    floquet = Floquet()
    floor = floquet.min_speed(periodic)
    ok = speeds >= floor
    if not np.all(ok):
        notes.append(f"speeds below {floor:.4g} rad/s are not resolved by the {used}-mode reference, not checked")
    if not np.any(ok):
        return {"checked": False, "notes": notes}
    growth = np.full(speeds.size, np.nan)
    stable = np.ones(speeds.size, dtype=bool)
    zeta_ok = np.asarray(zeta)[ok] if np.ndim(zeta) else zeta
    check = floquet.stability(periodic, speeds[ok], damping_ratio=zeta_ok)
    growth[ok], stable[ok] = check.growth_per_revolution, check.stable
    ours = result.growth_per_revolution
    big = np.maximum(np.abs(ours), np.abs(growth)) > GROWTH_FLOOR
    moved = big & (np.abs(growth - ours) > GROWTH_RTOL * np.maximum(np.abs(ours), np.abs(growth)))
    changed = ok & ((stable != result.stable) | moved)
    return {
        "checked": True,
        "check_modes": used,
        "check_coef_harmonics": CHECK_COEF_HARMONICS,
        "growth_per_revolution": [None if not np.isfinite(g) else float(g) for g in growth],
        "stable": [bool(s) if k else None for s, k in zip(stable, ok, strict=True)],
        "changed_speeds_rad_s": [float(w) for w in speeds[changed]],
        "holds": not bool(np.any(changed)),
        "notes": notes,
    }


def print_growth_check(args, check: dict | None, speeds, scale: float) -> None:
    """The check's sentence under the growth table (on stderr as a note where verdicts change)."""
    if check is None:
        return
    notes = "".join(f"; {n}" for n in check["notes"])
    if not check["checked"]:
        print(f"modal check: not done{notes}")
        return
    head = f"modal check: {check['check_modes']} modes (N1 = {check['check_coef_harmonics']}) at the same speeds{notes}"
    if check["holds"]:
        print(f"{head}: every verdict and growth rate holds (within {100 * GROWTH_RTOL:g} %)")
        return
    index = {float(w): i for i, w in enumerate(speeds)}
    parts = []
    for w in check["changed_speeds_rad_s"]:
        i = index[w]
        g, s = check["growth_per_revolution"][i], check["stable"][i]
        parts.append(f"{w * scale:.4g}: {'stable' if s else f'growth {g:.3g}/rev'}")
    text = (
        f"{head}: {len(parts)} speed(s) change with more modes ({args.units}): {', '.join(parts)}; "
        f"use --modes {check['check_modes']} --coef-harmonics {check['check_coef_harmonics']}"
    )
    print(text)
    note(f"{args.modes} modes are not enough at {len(parts)} of these speeds (see 'modal check')")
