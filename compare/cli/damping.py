"""Damping on the command line: ``--damping-ratio Z`` (a modal damping ratio) on ``growth`` and
``critical-speeds``, and ``critical-speeds --suppression`` (the damping ratio that suppresses each
unstable range). The method is fem_core.stability.damping (docs/formulation.md section 22).

``chart`` takes no damping ratio: it judges each interval at its midpoint, which cannot show the
part of a tongue that survives damping; ``critical-speeds --damping-ratio`` scans it."""

from __future__ import annotations

from dataclasses import dataclass

from .args import UNITS, checked, given, refuse_unused
from .output import Progress, fmt, note, print_table


def add_damping_ratio(p, what: str) -> None:
    """``--damping-ratio Z``: 0 <= Z < 1 (argparse refuses anything else, exit 2)."""
    p.add_argument(
        "--damping-ratio",
        type=checked("damping-ratio", float, 0.0, below=1.0),
        metavar="Z",
        help=f"modal damping ratio zeta of every retained mode (0.01 = 1 %%); {what}",
    )


def add_suppression(p) -> None:
    p.add_argument(
        "--suppression",
        action="store_true",
        help="also find, for every unstable range, the damping ratio that suppresses it (the smallest zeta with "
        "max|mu| <= 1 over the whole range)",
    )


def damping_ratio(args) -> float:
    """``--damping-ratio`` (0 where not given); refuses it together with ``--damping``."""
    zeta = given(args, "damping_ratio", 0.0)
    if zeta:
        refuse_unused(args, ["--damping"], "with --damping-ratio (give one damping model: BETA or a modal ratio)")
    return zeta


def describe_equivalent(zeta: float, beta: float, w_ref: float, units: str) -> str:
    """The stiffness-proportional equivalent of a modal ratio, in words."""
    return (
        f"modal damping ratio {zeta:g} as stiffness-proportional damping D = beta K matched at the first mode: "
        f"beta = 2 zeta / w1 = {beta:.4g} s (w1 = {w_ref * UNITS[units]:.5g} {units}, its cycle mean); a mode of "
        "frequency w then has the ratio zeta w / w1"
    )


def exudyn_damping(args, mech) -> dict:
    """``growth --method exudyn``: the beta (s) its runs use, from ``--damping`` or from
    ``--damping-ratio`` matched at the Exudyn model's own first frequency (cycle mean)."""
    from exudyn_models.frequencies import cycle_mean_frequency
    from fem_core.stability.damping import equivalent_stiffness_damping

    zeta = damping_ratio(args)
    if not zeta:
        return {"beta": args.damping, "damping_ratio": None, "reference_frequency": None}
    w_ref = cycle_mean_frequency(mech, 1, elements_per_link=given(args, "elements_per_link", 8))
    beta = equivalent_stiffness_damping(zeta, w_ref)
    note(describe_equivalent(zeta, beta, w_ref, args.units))
    return {"beta": beta, "damping_ratio": zeta, "reference_frequency": w_ref}


# ------------------------------------------------------------------------------ critical-speeds
@dataclass(frozen=True)
class CriticalSpeedsDamping:
    """What ``--suppression`` and ``--damping-ratio`` of ``critical-speeds`` computed (None where
    not asked): each unstable range's suppression threshold, and with a damping ratio the damped
    analysis, the parts of the ranges that survive it and the bands it makes unstable in undamped
    gaps."""

    thresholds: list | None = None
    damping_ratio: float = 0.0
    damped: object = None  # fem_core.stability.analysis.StabilityAnalysis, damped
    surviving: list | None = None
    destabilised: list | None = None

    def add_to_json(self, out: dict) -> None:
        """Into the command's JSON object ``out``: the thresholds beside each unstable range and
        the definition, the damped ranges."""
        if self.thresholds is not None:
            for entry, th in zip(out["unstable_ranges"], self.thresholds, strict=True):
                entry.update({k: v for k, v in th.as_dict().items() if k.startswith("suppression_")})
                entry["suppression_resolved"] = th.resolved
            out["suppression"] = {
                "definition": "smallest modal damping ratio zeta with max|mu| <= 1 + 1e-09 at every speed of the "
                "range (null: not suppressed by any zeta up to max_ratio_tried)",
                "max_ratio_tried": self.thresholds[0].max_ratio if self.thresholds else None,
            }
        if self.damped is not None:
            out["damped"] = {
                "damping_ratio": self.damping_ratio,
                "checked": self.damped.describe_check(),
                "ranges": [
                    {
                        "lower_rad_s": s.range.lower,
                        "upper_rad_s": s.range.upper,
                        "surviving": [_part(b) for b in s.parts],
                    }
                    for s in self.surviving
                ],
                "unstable_in_undamped_gaps": [_part(b) for b in self.destabilised],
            }


def critical_speeds_damping(args, mech, analysis) -> CriticalSpeedsDamping:
    """``--suppression`` and ``--damping-ratio`` of ``critical-speeds``, computed."""
    from fem_core.stability.damping import damped_analysis, suppression_thresholds, surviving_ranges

    thresholds = None
    if args.suppression:
        thresholds = suppression_thresholds(analysis.system, analysis.unstable_ranges, analysis.settings.e)
    zeta = given(args, "damping_ratio", 0.0)
    if not zeta:
        return CriticalSpeedsDamping(thresholds)
    with Progress(f"{mech.name}: damped scan") as bar:
        damped = damped_analysis(analysis, zeta, progress=bar.start)
    surviving, destabilised = surviving_ranges(analysis, damped)
    return CriticalSpeedsDamping(thresholds, zeta, damped, surviving, destabilised)


def _part(band) -> dict:
    return band.fields()


def threshold_text(th) -> str:
    """A suppression threshold for the table, in percent."""
    if th.damping_ratio is None:
        return f">{100 * th.max_ratio:g}"
    if not th.resolved:
        return "<1e-04"
    return format(100.0 * th.damping_ratio, ".3g")


def print_damped(args, damping: CriticalSpeedsDamping) -> None:
    """The parts of the unstable ranges that survive ``--damping-ratio`` (after the table)."""
    surviving = damping.surviving
    if surviving is None:
        return
    u = UNITS[args.units]
    kept = [s for s in surviving if s.survives]
    zeta = damping.damping_ratio
    print(
        f"\nWith modal damping ratio {zeta:g} ({100 * zeta:g} %): {len(kept)} of {len(surviving)} unstable ranges "
        f"survive, in part ({args.units}; bounds 'damped': where the damped motion changes state)"
    )
    print(f"checked: {damping.damped.describe_check()}")
    _warn_destabilised(args, damping.destabilised)
    rows = [
        {
            "range lower": s.range.lower * u,
            "range upper": "unbounded" if s.range.upper is None else s.range.upper * u,
            "surviving lower": b.lower * u,
            "surviving upper": "unbounded" if b.upper is None else b.upper * u,
            "max|mu|": b.max_multiplier,
        }
        for s in kept
        for b in s.parts
    ]
    if not rows:
        print("  none")
        return
    print_table(
        [
            ("range lower", ".4f", 12),
            ("range upper", ".4f", 12),
            ("surviving lower", ".4f", 16),
            ("surviving upper", ".4f", 16),
            ("max|mu|", ".6g", 10),
        ],
        rows,
    )


def _warn_destabilised(args, bands) -> None:
    u = UNITS[args.units]
    for b in bands:
        note(
            f"warning: {fmt(b.lower * u, '.4f')}-{fmt(None if b.upper is None else b.upper * u, '.4f')} {args.units} "
            f"is unstable with damping but was stable without (max|mu| {b.max_multiplier:.6g})"
        )
