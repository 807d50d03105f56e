"""The whole study behind ``fourbar paper-fit`` and the report's section 7: the force-analysis
scale fitted to Table 7 by both rules (:mod:`compare.paper_fit`), and beside it Table 5 at the
fitted scale, Smith & Maunder's column and the case-3 prediction against Alexander & Lawrence's
experiment (docs/formulation.md section 20)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from fem_core.assembly import ReducedSystem
from fem_core.eigen import eigen_sweep
from fem_core.mechanism import Mechanism
from fem_core.settings import PAPER

from .paper_fit import (
    DEFAULT_GRID,
    RULES,
    STANDARD_GRAVITY,
    TABLE7_WINDOW,
    ScaleStudy,
    UnstableRange,
    fit_scale,
    fit_two_scales,
    width_matching_scales,
)
from .reference import paper_tables


@dataclass
class PaperFit:
    """Everything ``fourbar paper-fit`` reports (see :func:`paper_fit`)."""

    fits: dict
    two_scale: dict
    widths: dict = field(default_factory=dict)
    table5: dict = field(default_factory=dict)
    smith_maunder: list = field(default_factory=list)
    case3: dict = field(default_factory=dict)
    euler: dict = field(default_factory=dict)
    physical: dict = field(default_factory=dict)  # rule -> Table7Match at S = 1

    def as_dict(self) -> dict:
        best = self.fits["paper"]
        return {
            "force_analysis_scale": best.scale,
            "interval": list(best.interval),
            "table7_residuals": best.match.rows(),
            "rule": best.rule,
            "one_over_g": 1.0 / STANDARD_GRAVITY,
            "one_over_g_inside": best.contains_one_over_g,
            "settings": dict(PAPER.truncations(), window_rad_s=list(TABLE7_WINDOW), mechanism="case4"),
            "fits": {rule: fit.as_dict() for rule, fit in self.fits.items()},
            "two_scales": {rule: fit.as_dict() for rule, fit in self.two_scale.items()},
            "width_matching": self.widths,
            "table5": self.table5,
            "smith_maunder": self.smith_maunder,
            "case3_prediction": self.case3,
            "coupler_euler": self.euler,
            "table7_at_scale_1": {rule: m.rows() for rule, m in self.physical.items()},
        }


def paper_fit(grid=DEFAULT_GRID, extras: bool = True, two_scale_rules=RULES) -> PaperFit:
    """Fit the force-analysis scale to Table 7 (case 4) by both rules; the headline is the
    paper's rule, which is how the paper formed its ranges. With ``extras``: the two-scale fits
    (by ``two_scale_rules``; under ours each evaluation classifies every interval by Floquet,
    so it is most of the study's time), the tongue widths, Table 5 (case 2) at S = 1 and at the
    fitted S, Smith & Maunder's column, the case-3 prediction at the fitted S, and the coupler's
    Euler speeds."""
    from fem_core.mechanism import load_mechanism
    from fem_core.stability.diagnostics import axial_force_margin

    case4 = load_mechanism("case4")
    study = ScaleStudy(case4)
    fits = {rule: fit_scale(study, rule, grid) for rule in RULES}
    result = PaperFit(fits, {}, physical={rule: study.match(1.0, rule) for rule in RULES})
    if not extras:
        return result
    best = fits["paper"].scale
    result.two_scale = {rule: fit_two_scales(study, fits[rule]) for rule in RULES if rule in two_scale_rules}
    result.widths = {
        "force_analysis_scale": width_matching_scales(study, grid),
        "axial_force_scale": width_matching_scales(ScaleStudy(case4, knob="axial"), grid),
    }
    result.table5 = table5_at_scales(load_mechanism("case2"), (1.0, best))
    result.smith_maunder = smith_maunder_comparison(case4)
    result.case3 = case3_prediction(load_mechanism("case3"), best)
    for measure in ("pointwise", "first-sine-mode"):
        m = axial_force_margin(case4, "coupler", measure=measure)
        result.euler[measure] = {
            "peak_compression_per_w2_N_s2": m.peak_compression_per_w2,
            "euler_load_N": m.euler_load,
            "euler_speed_rad_s": m.euler_speed,
        }
    return result


# ------------------------------------------------------------------ beside the fit
#: Alexander & Lawrence's experiment on case 3 (the paper's reference): unbounded growth above
#: about 412 rpm.
EXPERIMENT_RPM = 412.0
RPM = 60.0 / (2.0 * np.pi)


def table5_at_scales(mech: Mechanism, scales=(1.0,)) -> dict:
    """Table 5 (case 2) against our critical speeds at each force-analysis scale: the largest
    differences from the paper and from Cleghorn et al. (see :func:`compare.paper.table5_comparison`)."""
    from fem_core.stability.analysis import stability_analysis

    from .paper import table5_comparison

    system = ReducedSystem(mech)
    sweep = eigen_sweep(system, PAPER.model.n_fft, PAPER.modes)
    out = {}
    for s in scales:
        model = replace(PAPER.model, force_analysis_scale=s)
        analysis = stability_analysis(
            system, PAPER.without_scan(), model.build(system, sweep), speed_range=(27.0, 49.0)
        )
        table = table5_comparison(analysis)
        diffs_paper = [r.diff_paper_percent for r in table.rows]
        diffs_cleghorn = [r.diff_cleghorn_percent for r in table.rows]
        out[f"{s:.6g}"] = {
            "force_analysis_scale": float(s),
            "max_diff_paper_percent": table.max_diff_paper_percent,
            "max_diff_cleghorn_percent": table.max_diff_cleghorn_percent,
            "diff_paper_percent_range": [min(diffs_paper), max(diffs_paper)],
            "diff_cleghorn_percent_range": [min(diffs_cleghorn), max(diffs_cleghorn)],
            "rows": table.as_dict()["rows"],
        }
    return out


def _nearest_range(ranges: list[UnstableRange], lo: float, hi: float | None) -> UnstableRange | None:
    """The range of ``ranges`` that overlaps (lo, hi) most, or else the nearest to it in log
    speed (hi None, a bound not given: the nearest by the lower bound)."""
    if not ranges:
        return None
    top = TABLE7_WINDOW[1]

    def upper(r):
        return r.upper if r.upper is not None else top

    if hi is not None:
        overlap = [min(upper(r), hi) - max(r.lower, lo) for r in ranges]
        best = int(np.argmax(overlap))
        if overlap[best] > 0.0:
            return ranges[best]

    def distance(r):
        return abs(np.log(r.lower / lo)) + (0.0 if hi is None else abs(np.log(upper(r) / hi)))

    return min(ranges, key=distance)


def smith_maunder_comparison(mech: Mechanism) -> list[dict]:
    """Smith & Maunder's bounds (one sine mode) next to our one-mode model (the paper's rule)
    and our two-mode model (Floquet) at the physical scale: for each of their ranges, our
    range nearest to it in log speed."""
    t7 = paper_tables()["table7"]
    one = ScaleStudy(mech, n_modes=1).ranges(1.0, "paper")
    two = ScaleStudy(mech).ranges(1.0, "ours")
    rows = []
    for k, order in enumerate(t7["order"]):
        sm_lo, sm_hi = t7["smith_maunder_lower"][k], t7["smith_maunder_upper"][k]
        if sm_lo is None:
            continue
        near_one, near_two = _nearest_range(one, sm_lo, sm_hi), _nearest_range(two, sm_lo, sm_hi)
        rows.append(
            {
                "paper_order": order,
                "paper_rad_s": [t7["lower"][k], t7["upper"][k]],
                "smith_maunder_rad_s": [sm_lo, sm_hi],
                "ours_one_mode_rad_s": None if near_one is None else [near_one.lower, near_one.upper],
                "ours_two_modes_floquet_rad_s": None if near_two is None else [near_two.lower, near_two.upper],
            }
        )
    return rows


def case3_prediction(mech: Mechanism, scale: float) -> dict:
    """Case 3 at a force-analysis scale fitted to case 4 (never adjusted to case 3): every
    unstable range of the paper's settings with the Floquet scan, and the state near
    Alexander & Lawrence's 412 rpm."""
    from fem_core.stability import Floquet
    from fem_core.stability.analysis import stability_analysis

    system = ReducedSystem(mech)
    analysis = stability_analysis(system, PAPER.with_model(replace(PAPER.model, force_analysis_scale=scale)))
    w_exp = EXPERIMENT_RPM / RPM
    probe = w_exp * np.array([0.95, 0.98, 1.0, 1.02, 1.05])
    state = Floquet().stability(analysis.system, probe)
    ranges = [iv.as_dict() for iv in analysis.unstable_ranges]
    near = sorted(ranges, key=lambda r: abs(np.log(r["lower_rad_s"] / w_exp)))[:3]
    wide = [r for r in ranges if r["width_rad_s"] is None or r["width_rad_s"] > 0.01 * r["lower_rad_s"]]
    return {
        "force_analysis_scale": float(scale),
        "checked": analysis.describe_check(),
        "unstable_ranges": ranges,
        "first_wide_range_rpm": None
        if not wide
        else [wide[0]["lower_rad_s"] * RPM, None if wide[0]["upper_rad_s"] is None else wide[0]["upper_rad_s"] * RPM],
        "near_412_rpm": {
            "probe_rpm": (probe * RPM).tolist(),
            "max_multiplier": state.max_multiplier.tolist(),
            "growth_per_revolution": state.growth_per_revolution.tolist(),
            "nearest_ranges": near,
        },
    }
