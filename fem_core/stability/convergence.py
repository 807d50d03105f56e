"""Does a given model's verdict hold with more modes? The modal check of a stability analysis
(docs/formulation.md section 12.1).

The paper's modal truncation (2 modes, N1 = 16) calls speeds stable where a higher mode takes
part: case 1 at 114.7 and 195.7 rad/s is stable with 2 modes and grows by 0.854 and 2.79 per
revolution with 10 modes (Exudyn: 0.8545 and 2.798). So an analysis with a given number of modes
is compared, speed by speed on the grid of a model sequence from its modes
(:mod:`.modal_convergence`), with the model that sequence chose. Runs of grid speeds where the two
disagree are reported as bands that *appear* (unstable with more modes inside a stable gap) or
*vanish* (an unstable range the converged model calls stable), each with the modes it needs.

Weak spots, stated in every result: the grid is coarser than the scan (0.2 % of speed), so a
band narrower than a grid cell is not seen; speeds below the converged model's lowest resolved
speed are not checked; where the sequence did not converge (modes that do not track around the
cycle, the time budget), the check is against the finest model it had, and says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np


@dataclass(frozen=True)
class CheckBand:
    """A run of grid speeds where the check model and the analysis disagree."""

    lower: float  # rad/s, the first grid speed of the run
    upper: float  # rad/s, the last
    change: str  # "appears" (unstable with more modes) or "vanishes" (stable with more modes)
    peak_speed: float  # rad/s, where the unstable side grows fastest
    peak_growth: float  # per revolution, of the unstable side there
    needs_modes: int | None = None  # the fewest modes from which on the verdicts there are the reference's

    def as_dict(self) -> dict:
        return {
            "lower_rad_s": self.lower,
            "upper_rad_s": self.upper,
            "change": self.change,
            "peak_speed_rad_s": self.peak_speed,
            "peak_growth_per_revolution": self.peak_growth,
            "needs_modes": self.needs_modes,
        }


@dataclass(frozen=True)
class ModalCheck:
    """The analysis' verdicts against the reference model's on a grid over the window."""

    modes: int
    coef_harmonics: int
    check_modes: int
    check_coef_harmonics: int
    resolution: float
    speeds: np.ndarray  # the grid (rad/s)
    check_growth: np.ndarray  # the reference model's growth per revolution there
    check_unstable: np.ndarray
    analysis_unstable: np.ndarray
    bands: tuple = ()
    notes: tuple = field(default_factory=tuple)
    compared_modes: tuple = ()  # the modes of every model of the sequence (its finest the last)

    @property
    def more_modes_compared(self) -> bool:
        """Did the sequence compare a model with more modes than the analysis'? Not where the next
        one could not be built (its modes do not track) or was over the budget."""
        return bool(self.compared_modes) and max(self.compared_modes) > self.modes

    @property
    def holds(self) -> bool | None:
        """True if the reference model agrees with the analysis at every grid speed and more
        modes were compared; None (not known) if no speed was checked or no model with more modes
        could be compared."""
        if self.speeds.size == 0 or not self.more_modes_compared:
            return None
        return not self.bands

    @property
    def appearing(self) -> list:
        return [b for b in self.bands if b.change == "appears"]

    @property
    def vanishing(self) -> list:
        return [b for b in self.bands if b.change == "vanishes"]

    def describe(self, units: str = "rad/s", scale: float = 1.0) -> str:
        """One paragraph for the text output: what was checked and what changed."""
        if self.speeds.size == 0:
            return f"modal check: nothing checked ({'; '.join(self.notes) or 'no speeds in the window'})"
        if not self.more_modes_compared:
            return (
                f"modal check: not possible, no model with more than {self.modes} modes could be compared "
                f"({'; '.join(self.notes)}): whether more modes change these verdicts is not known"
            )
        head = (
            f"modal check: {self.check_modes} modes (N1 = {self.check_coef_harmonics}) against this "
            f"{self.modes}-mode model on {self.speeds.size} speeds {self.speeds[0] * scale:.4g}-"
            f"{self.speeds[-1] * scale:.4g} {units} ({100 * self.resolution:.2g} % apart); unstable there: "
            f"{100 * np.mean(self.analysis_unstable):.1f} % with {self.modes} modes, "
            f"{100 * np.mean(self.check_unstable):.1f} % with {self.check_modes}"
        )
        if self.check_modes <= self.modes:  # the sequence chose these modes: say what it compared
            compared = ", ".join(map(str, self.compared_modes))
            head += f" (the sequence compared {compared} modes and chose {self.check_modes})"
        notes = "".join(f"; {n}" for n in self.notes)
        if self.holds:
            return head + notes + ": the verdicts hold with more modes at every checked speed"
        parts = []
        for label, bands in (("unstable with more modes", self.appearing), ("stable with more modes", self.vanishing)):
            if bands:
                worst = sorted(bands, key=lambda b: -b.peak_growth)
                listed = ", ".join(
                    f"{b.lower * scale:.4g}-{b.upper * scale:.4g} (growth {b.peak_growth:.3g}/rev at "
                    f"{b.peak_speed * scale:.4g}{_needs(b)})"
                    for b in worst[:5]
                )
                more = f" and {len(bands) - 5} more" if len(bands) > 5 else ""
                parts.append(f"{len(bands)} band(s) {label}: {listed}{more}")
        return (
            head
            + notes
            + ". The verdicts change: "
            + "; ".join(parts)
            + f" ({units}). This model needs more modes there: leave out --modes (converged), or use --modes "
            f"{self.check_modes} --coef-harmonics {self.check_coef_harmonics}"
        )

    def as_dict(self) -> dict:
        return {
            "modes": self.modes,
            "coef_harmonics": self.coef_harmonics,
            "check_modes": self.check_modes,
            "check_coef_harmonics": self.check_coef_harmonics,
            "resolution": self.resolution,
            "speeds_checked": int(self.speeds.size),
            "lowest_checked_rad_s": float(self.speeds[0]) if self.speeds.size else None,
            "highest_checked_rad_s": float(self.speeds[-1]) if self.speeds.size else None,
            "unstable_fraction": float(np.mean(self.analysis_unstable)) if self.speeds.size else None,
            "check_unstable_fraction": float(np.mean(self.check_unstable)) if self.speeds.size else None,
            "holds": self.holds,
            "compared_modes": list(self.compared_modes),
            "bands": [b.as_dict() for b in self.bands],
            "notes": list(self.notes),
        }


def _needs(band: CheckBand) -> str:
    return "" if band.needs_modes is None else f", needs {band.needs_modes} modes"


def modal_check(analysis, convergence) -> ModalCheck:
    """Check a :class:`~fem_core.stability.analysis.StabilityAnalysis` against the model a
    :class:`~fem_core.stability.modal_convergence.ModalConvergence` chose (converged, or its
    finest where it did not converge), speed by speed on its grid (module docstring); each band
    that changes says how many modes it needs."""
    modes = analysis.modal.n_modes
    n1 = int(analysis.settings.coef_harmonics)
    reference = convergence.chosen
    notes = list(convergence.notes)
    if not convergence.converged:
        notes.append(f"the model sequence did not converge within {convergence.finest.modes} modes")
    judged = reference.judged
    speeds = convergence.speeds[judged]
    if speeds.size < convergence.speeds.size:
        notes.append(
            f"below {speeds[0] if speeds.size else np.inf:.4g} rad/s the {reference.modes}-mode model is not resolved"
        )
    analysis_unstable, analysis_modulus = _verdicts(analysis, speeds)
    check_unstable, growth = reference.unstable[judged], reference.growth[judged]
    bands = [
        replace(b, needs_modes=convergence.needs(b.lower, b.upper))
        for b in _disagreements(speeds, check_unstable, analysis_unstable, growth, np.log(analysis_modulus))
    ]
    return ModalCheck(
        modes,
        n1,
        reference.modes,
        reference.coef_harmonics,
        convergence.resolution,
        speeds,
        growth,
        check_unstable,
        analysis_unstable,
        tuple(bands),
        tuple(notes),
        tuple(m.modes for m in convergence.models),
    )


def analysed_window(analysis) -> tuple[float, float]:
    """The speeds the analysis judged: its window, else its intervals' span (an unbounded top
    interval up to where it was scanned, or twice its lower bound)."""
    window = analysis.settings.speed_range_rad_s
    if window is not None:
        return float(window[0]), float(window[1])
    if not analysis.intervals:
        return 0.0, 0.0
    tops = [iv.upper if iv.upper is not None else (iv.scanned_to or 2.0 * iv.lower) for iv in analysis.intervals]
    return float(min(iv.lower for iv in analysis.intervals)), float(max(tops))


def _verdicts(analysis, speeds):
    """The analysis' verdict (unstable?) and max|mu| at each speed, from the interval it lies
    in (an interval is stable or unstable throughout as far as the scan sees)."""
    unstable = np.zeros(speeds.size, dtype=bool)
    modulus = np.ones(speeds.size)
    for iv in analysis.intervals:
        top = iv.upper if iv.upper is not None else np.inf
        inside = (speeds >= iv.lower) & (speeds < top)
        unstable[inside] = iv.unstable
        peak = iv.max_multiplier if np.isfinite(iv.max_multiplier) else iv.midpoint_multiplier
        modulus[inside] = max(float(peak), 1.0) if iv.unstable else 1.0
    return unstable, modulus


def _disagreements(speeds, check_unstable, analysis_unstable, check_growth, analysis_growth) -> list:
    """Runs of consecutive grid speeds where the two verdicts differ."""
    differ = check_unstable != analysis_unstable
    bands = []
    i = 0
    while i < speeds.size:
        if not differ[i]:
            i += 1
            continue
        j = i
        while j + 1 < speeds.size and differ[j + 1] and check_unstable[j + 1] == check_unstable[i]:
            j += 1
        appears = bool(check_unstable[i])
        growth = check_growth[i : j + 1] if appears else analysis_growth[i : j + 1]
        k = i + int(np.argmax(growth))
        bands.append(
            CheckBand(
                float(speeds[i]),
                float(speeds[j]),
                "appears" if appears else "vanishes",
                float(speeds[k]),
                float(np.max(growth)),
            )
        )
        i = j + 1
    return bands
