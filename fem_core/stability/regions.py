"""Unstable regions: the contiguous unstable speed ranges a designer asks about.

The analysis cuts the speed axis at every critical speed of harmonic balance and then at every
edge the Floquet scan finds (docs/formulation.md section 12; regions: 12.3). Where tongues overlap, a critical
speed can lie inside an unstable region: the boundary of one tongue where the other goes on
(a 4 pi tongue inside a 2 pi one, say). The state does not change there, so the two ranges on
either side are one region to a designer. A region joins such neighbours; its type, order and
predominant link are those of its part with the largest max|mu| (the tongue that dominates
it), and it keeps every part, and the critical speeds inside it, for whoever wants them.

Weak spot: two regions separated by a stable sliver narrower than the scan's resolution are
reported as one only if the scan did not see the sliver; a region is as fine as its scan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .analysis import SpeedInterval


@dataclass(frozen=True)
class SpeedRegion:
    """Adjacent bands of one state (sorted) that meet at speeds where the state does not change:
    unstable ranges (:func:`unstable_regions`) or stable gaps (:func:`stable_regions`)."""

    parts: tuple[SpeedInterval, ...]

    @property
    def lower(self) -> float:
        return self.parts[0].lower

    @property
    def upper(self) -> float | None:
        return self.parts[-1].upper

    @property
    def width(self) -> float | None:
        return None if self.upper is None else self.upper - self.lower

    @property
    def lower_period(self) -> str:
        return self.parts[0].lower_period

    @property
    def upper_period(self) -> str | None:
        return self.parts[-1].upper_period

    @property
    def peak(self) -> SpeedInterval:
        """The part with the largest scanned max|mu| (an unscanned part counts as 1)."""
        return max(self.parts, key=lambda p: np.nan_to_num(p.max_multiplier, nan=1.0))

    @property
    def max_multiplier(self) -> float:
        return self.peak.max_multiplier

    @property
    def kind(self) -> str:
        return self.peak.kind

    @property
    def order(self) -> int:
        return self.peak.order

    @property
    def predominant_link(self) -> str:
        return self.peak.predominant_link

    @property
    def interior(self) -> tuple[float, ...]:
        """The critical speeds (or scan edges) inside the region: where its parts meet."""
        return tuple(float(p.upper) for p in self.parts[:-1])

    def as_dict(self, index_of: dict[int, int] | None = None) -> dict:
        """JSON: bounds, the dominant part's type, order and link, the interior speeds, and
        (with ``index_of``: id(part) -> its index in ``unstable_ranges``) the parts."""
        peak = self.peak
        out = {
            "lower_rad_s": float(self.lower),
            "upper_rad_s": None if self.upper is None else float(self.upper),
            "lower_period": self.lower_period,
            "upper_period": self.upper_period,
            "width_rad_s": None if self.width is None else float(self.width),
            "type": peak.kind,
            "order": int(peak.order),
            "predominant_link": peak.predominant_link,
            "max_multiplier_scanned": float(peak.max_multiplier),
            "peak_speed_rad_s": float(peak.peak_speed),
            "interior_rad_s": list(self.interior),
        }
        if index_of is not None:
            out["parts"] = [index_of[id(p)] for p in self.parts]
        return out


def unstable_regions(ranges: list[SpeedInterval]) -> list[SpeedRegion]:
    """Join the unstable ``ranges`` whose bounds touch (the upper of one is the lower of the
    next, as the analysis cuts them: the same float) into regions, in speed order."""
    return _joined(ranges)


def stable_regions(gaps: list[SpeedInterval]) -> list[SpeedRegion]:
    """The same for stable gaps: a critical speed between two stable gaps bounds no tongue that
    the scan saw (a tongue narrower than its resolution, or none), so the speeds a designer can
    run at are the joined stretch."""
    return _joined(gaps)


def _joined(bands: list[SpeedInterval]) -> list[SpeedRegion]:
    regions: list[list[SpeedInterval]] = []
    for iv in sorted(bands, key=lambda r: r.lower):
        last = regions[-1][-1] if regions else None
        if last is not None and last.upper is not None and iv.lower == last.upper:
            regions[-1].append(iv)
        else:
            regions.append([iv])
    return [SpeedRegion(tuple(parts)) for parts in regions]
