"""What a stability analysis was computed with, as one typed record: the model, the harmonic
balance, the window and the scan (docs/formulation.md sections 8-12). ``as_dict`` is the JSON
the command line writes (the keys it always had)."""

from __future__ import annotations

from dataclasses import dataclass, replace


@dataclass(frozen=True)
class ScanRecord:
    """How the analysis' bands were checked: the Floquet scan's settings and size, in words too.
    Without a scan ``resolution`` is None and each interval was judged at its midpoint only."""

    description: str
    resolution: float | None = None
    bisection_rtol: float | None = None
    speeds_scanned: int = 0

    def as_dict(self) -> dict:
        if self.resolution is None:
            return {"description": self.description}
        return {
            "resolution": self.resolution,
            "bisection_rtol": self.bisection_rtol,
            "speeds_scanned": self.speeds_scanned,
            "description": self.description,
        }


@dataclass(frozen=True)
class AnalysisSettings:
    """The settings of a :class:`~fem_core.stability.analysis.StabilityAnalysis`."""

    modes: int
    nfft: int
    harmonics: int
    coef_harmonics: int
    derivative: str
    axial_force_scale: float
    force_analysis_scale: tuple[float, ...]
    e: float
    element: str
    mesh: tuple[int, int, int]
    speed_range_rad_s: tuple[float, float] | None
    lowest_resolved_speed_rad_s: float | None
    scan: ScanRecord
    damping_ratio: float | None = None  # a modal damping ratio the bands were judged with

    def damped(self, damping_ratio: float, scan: ScanRecord) -> AnalysisSettings:
        """The same analysis rescanned with a modal damping ratio."""
        return replace(self, damping_ratio=damping_ratio, scan=scan)

    def as_dict(self) -> dict:
        out = {
            "modes": self.modes,
            "nfft": self.nfft,
            "harmonics": self.harmonics,
            "coef_harmonics": self.coef_harmonics,
            "derivative": self.derivative,
            "axial_force_scale": self.axial_force_scale,
            "force_analysis_scale": list(self.force_analysis_scale),
            "e": self.e,
            "element": self.element,
            "mesh": list(self.mesh),
            "speed_range_rad_s": None if self.speed_range_rad_s is None else list(self.speed_range_rad_s),
            "lowest_resolved_speed_rad_s": self.lowest_resolved_speed_rad_s,
            "scan": self.scan.as_dict(),
        }
        if self.damping_ratio is not None:
            out["damping_ratio"] = self.damping_ratio
        return out
