"""Warning lines for speeds where the linear theory's verdicts are doubtful: beyond a link's
Euler load (a closed form, every flexible link), and where the full Exudyn model, run earlier
for this very mechanism, deflected by more than 1 % of a link's length or did not stay bounded.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from compare.sweep import read_results
from exudyn_models.records import SpeedRecord

from .args import UNITS
from .output import note

#: Where the full model's records of earlier runs are looked for: the default report's sweep
#: file. Only records whose mechanism fingerprint matches count, so nothing stale is used.
VALIDITY_RECORDS = (Path("results") / "sweep.jsonl",)


def warn_where_doubtful(mech, speeds_rad_s, units: str, extra_records=()) -> None:
    """Both warnings, for the speeds a command answered about."""
    euler_warning(mech, speeds_rad_s, units)
    validity_warning(mech, speeds_rad_s, units, (*VALIDITY_RECORDS, *extra_records))


def euler_warning(mech, speeds_rad_s, units: str) -> None:
    """A warning line where speeds exceed the lowest at which a flexible link's peak rigid-body
    compression reaches its (pinned-pinned) Euler load: beyond it the small-deflection theory is
    doubtful. Every flexible link counts, not only the coupler."""
    from fem_core.mechanism import LINK_NAMES
    from fem_core.stability.diagnostics import axial_force_margin

    top = float(np.max(speeds_rad_s)) if np.size(speeds_rad_s) else 0.0
    margins = [axial_force_margin(mech, name) for name in LINK_NAMES if not getattr(mech, name).rigid]
    first = min(margins, key=lambda m: m.euler_speed)
    if np.isfinite(first.euler_speed) and top > first.euler_speed:
        u = UNITS[units]
        note(
            f"warning: above {first.euler_speed * u:.4g} {units} the {first.link}'s peak rigid-body compression "
            "exceeds its Euler load; the linear theory's verdicts there are doubtful (see `fourbar validity`)"
        )


def analysed_top(analysis) -> float:
    """The highest speed the analysis looked at (rad/s)."""
    tops = [iv.upper if iv.upper is not None else (iv.scanned_to or iv.midpoint) for iv in analysis.intervals]
    return max(tops, default=0.0)


def validity_warning(mech, speeds_rad_s, units: str, files) -> None:
    """A warning line where the full model of this mechanism (records of an earlier ``fourbar
    validity --results`` or ``fourbar report`` run, matched by fingerprint) deflected by more
    than 1 % of a link's length or did not stay bounded at or below the speeds asked about."""
    fingerprint = mech.fingerprint()
    top = float(np.max(speeds_rad_s)) if np.size(speeds_rad_s) else 0.0
    beyond = []
    for path in files:
        if path is None or not Path(path).is_file():
            continue
        for data in read_results(path):  # a sweep file holds other records too (Floquet curves)
            if not isinstance(data, dict) or data.get("model") != "full":
                continue
            rec = SpeedRecord.from_json(data)
            if rec.mechanism_sha256 == fingerprint and rec.ok and rec.small is False:  # failures: no verdict
                beyond.append((float(rec.speed_rad_s), rec.peak_deflection_ratio, rec.bounded))
    below = [b for b in beyond if b[0] <= top]
    if below:
        w, ratio, bounded = min(below)
        what = (
            "did not stay bounded"
            if bounded is False
            else f"deflected by {100 * (ratio or 0):.2g} % of a link's length"
        )
        note(
            f"warning: at {w * UNITS[units]:.4g} {units} the full Exudyn model of this mechanism {what} "
            "(an earlier validity run): the linear theory does not hold there"
        )


def resolution_warning(modal, n_coef_harmonics: int) -> dict:
    """A warning line where N_FFT does not resolve the coefficients of eq. (32), or where N1
    drops more than 1 % of their content (docs/formulation.md section 7.1); returns the
    resolution as a dict for JSON output."""
    from fem_core.stability.resolution import adequate_coef_harmonics, series_resolution

    res = series_resolution(modal, n_coef_harmonics)
    if not res.sampled:
        note(
            f"warning: {res.describe()}: N_FFT = {res.n_fft} does not resolve them (two retained modes veer "
            f"sharply), so the verdicts are doubtful: give --nfft {4 * res.n_fft} (four times the crank angles) "
            "or retain fewer modes"
        )
    elif not res.truncation_ok:
        better = adequate_coef_harmonics(modal, minimum=n_coef_harmonics)
        note(
            f"warning: {res.describe()}: the results may depend on N1"
            + (f"; compare --coef-harmonics {better}" if better else "")
        )
    return {
        "n_fft": res.n_fft,
        "n_coef_harmonics": res.n_coef_harmonics,
        "content_above_n1": res.truncation_tail,
        "content_above_quarter_nfft": res.sampling_tail,
    }
