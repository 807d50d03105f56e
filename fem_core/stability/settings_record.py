"""What a stability analysis was computed with, as one typed record: the model, the harmonic
balance, the window and the scan (docs/formulation.md sections 8-12). ``as_dict`` is the JSON
the command line writes (the keys it always had). The requested settings are
:class:`fem_core.settings.StabilitySettings`."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..settings import ModelSettings, ScanSettings, StabilitySettings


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
    """What a :class:`~fem_core.stability.analysis.StabilityAnalysis` was computed with: the
    requested ``stability`` settings (their model as the modal model was built), the discretised
    mechanism's element and mesh, the window the verdicts cover, and the scan made."""

    stability: StabilitySettings
    element: str
    mesh: tuple[int, int, int]
    speed_range_rad_s: tuple[float, float] | None
    lowest_resolved_speed_rad_s: float | None
    scan: ScanRecord
    damping_ratio: float | None = None  # a modal damping ratio the bands were judged with

    @property
    def model(self) -> ModelSettings:
        return self.stability.model

    @property
    def modes(self) -> int:
        return self.stability.model.modes

    @property
    def coef_harmonics(self) -> int:
        return self.stability.coef_harmonics

    @property
    def e(self) -> float:
        return self.stability.e

    def damped(self, damping_ratio: float, record: ScanRecord, scan: ScanSettings) -> AnalysisSettings:
        """The same analysis rescanned with a modal damping ratio, by ``scan`` (what it made:
        ``record``)."""
        return replace(self, damping_ratio=damping_ratio, scan=record, stability=replace(self.stability, scan=scan))

    def as_dict(self) -> dict:
        model = self.stability.model
        out = {
            "modes": model.modes,
            "nfft": model.n_fft,
            "harmonics": self.stability.harmonics,
            "coef_harmonics": self.stability.coef_harmonics,
            "derivative": model.derivative,
            "axial_force_scale": model.axial_force_scale,
            "force_analysis_scale": list(model.force_analysis_scale),
            "e": self.stability.e,
            "element": self.element,
            "mesh": list(self.mesh),
            "speed_range_rad_s": None if self.speed_range_rad_s is None else list(self.speed_range_rad_s),
            "lowest_resolved_speed_rad_s": self.lowest_resolved_speed_rad_s,
            "scan": self.scan.as_dict(),
        }
        if self.damping_ratio is not None:
            out["damping_ratio"] = self.damping_ratio
        return out
