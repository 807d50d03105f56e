"""Typed rows of the report's CSV tables: one dataclass per table, its fields are the CSV
columns in order (the header is the field names), so no table is a positional list indexed by
number next to a separate header list."""

from __future__ import annotations

from dataclasses import dataclass, fields

from ..csv_cells import csv_cell


class Row:
    """Base of the table rows (the subclasses are dataclasses)."""

    @classmethod
    def header(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    def values(self) -> list:
        """The raw values in column order (what report.json holds for a table)."""
        return [getattr(self, f.name) for f in fields(self)]

    def csv_dict(self) -> dict:
        return {f.name: csv_cell(getattr(self, f.name)) for f in fields(self)}


@dataclass(frozen=True)
class Table3Row(Row):
    """Table 3: case 1's natural frequencies (Hz), paper, fem_core, Hermite, ANSYS, Exudyn."""

    phi2_deg: int
    mode: int
    paper_mesh1: float
    ours_mesh1: float
    paper_mesh2: float
    ours_mesh2: float
    hermite_mesh1: float
    hermite_mesh2: float
    ansys: float
    ours_10_10_10: float
    exudyn_8: float
    d_ours_mesh2_pct: float
    d_hermite_mesh2_pct: float
    d_ours10_ansys_pct: float
    d_exudyn_ours10_pct: float


@dataclass(frozen=True)
class Table4Row(Row):
    """Table 4: harmonics of f1 and f2 over the cycle (Hz), the paper's and ours."""

    order: int
    f1_cos_paper: float
    f1_cos_ours: float
    f1_sin_paper: float
    f1_sin_ours_same_order: float
    f1_sin_ours_next_order: float
    f2_cos_paper: float
    f2_cos_ours: float
    f2_sin_paper: float
    f2_sin_ours_same_order: float
    f2_sin_ours_next_order: float

    def harmonic(self, key: str, column: str) -> float:
        """``key`` "f1" or "f2", ``column`` e.g. "cos_paper"."""
        return getattr(self, f"{key}_{column}")


@dataclass(frozen=True)
class Table5Row(Row):
    """Table 5: case 2's critical running speeds (rad/s)."""

    paper_rad_s: float
    cleghorn_rad_s: float
    ours_rad_s: float
    period: str
    order: int
    paper_link: str
    d_paper_pct: float
    d_cleghorn_pct: float


@dataclass(frozen=True)
class CriticalSpeedRow(Row):
    """One stable or unstable band of a case's Floquet-classified critical speeds."""

    order: int
    lower_rad_s: float
    upper_rad_s: float
    lower_period: str
    upper_period: str
    width_rad_s: float
    predominant_link: str
    midpoint_rad_s: float
    midpoint_multiplier: float
    state: str
    type: str
    max_multiplier_scanned: float
    peak_speed_rad_s: float


@dataclass(frozen=True)
class Table7FitRow(Row):
    """One of Table 7's ranges against ours at S = 1 and at the fitted force-analysis scale."""

    rule: str
    paper_order: int
    paper_lower_rad_s: float
    paper_upper_rad_s: float
    ours_s1_lower_rad_s: float
    ours_s1_upper_rad_s: float
    ours_fit_lower_rad_s: float
    ours_fit_upper_rad_s: float
    ours_fit_period: str
    ours_fit_order: int
    fit_lower_residual_pct: float
    fit_upper_residual_pct: float


@dataclass(frozen=True)
class Case3PredictionRow(Row):
    """An unstable range of case 3 predicted at the force-analysis scale fitted to case 4."""

    lower_rpm: float
    upper_rpm: float
    lower_period: str
    upper_period: str
    type: str
    order: int
    width_rpm: float
    max_multiplier_scanned: float


@dataclass(frozen=True)
class FrequencyCrosscheckRow(Row):
    """Exudyn's frequencies (8 and 16 ANCF elements per link) against fem_core's."""

    case: str
    phi2_deg: float
    mode: int
    fem_core_hz: float
    exudyn_8_hz: float
    exudyn_16_hz: float
    d8_pct: float
    d16_pct: float


@dataclass(frozen=True)
class GrowthRow(Row):
    """Exudyn's growth per revolution at one chosen speed against fem_core's Floquet figures."""

    case: str
    speed_rad_s: float
    chosen_from: str
    fem_core_paper_setting: float
    fem_core_reference: float
    exudyn: float | None
    exudyn_uncertainty: float | None
    exudyn_spread: float | None
    exudyn_verdict: str
    reference_verdict: str
    verdict_check: str
    converged: bool
    difference_pct: float | None
    peak_deflection_m: float | None
    status: str
    wall_time_s: float | None


@dataclass(frozen=True)
class MultiplierRow(Row):
    """The Exudyn model's leading Floquet multipliers at one chosen speed against fem_core's
    reference: states ('stable' or the leading multiplier's type), leading moduli (';'-joined,
    largest first), the leading modulus' deviation, and what the run resolves and costs."""

    case: str
    speed_rad_s: float
    chosen_from: str
    fem_core_state: str
    exudyn_state: str
    type_check: str
    fem_core_max_multiplier: float | None
    exudyn_max_multiplier: float | None
    modulus_deviation_pct: float | None
    fem_core_leading_moduli: str
    exudyn_leading_moduli: str
    numerical_damping: float | None
    resolution_per_rev: float | None
    wall_time_s: float | None
    growth_wall_time_s: float | None
    cost_ratio: float | None
    status: str


@dataclass(frozen=True)
class ValidityRow(Row):
    """The full model at one speed: deflection, compression, bounded or not."""

    case: str
    speed_rad_s: float
    peak_deflection_m: float | None
    peak_deflection_ratio: float | None
    peak_compression_ratio: float | None
    bounded: bool | None
    small: bool | None
    growth_per_revolution: float | None
    status: str | None


@dataclass(frozen=True)
class SuppressionRow(Row):
    """One unstable range of a case and the modal damping ratio that suppresses it."""

    case: str
    lower_rad_s: float
    upper_rad_s: float | None
    type: str
    max_multiplier: float
    suppression_damping_ratio: float | None  # None: not suppressed by any ratio up to max_ratio
    suppression_speed_rad_s: float
    survives_0_5_pct: bool
    survives_1_pct: bool
    survives_2_pct: bool


@dataclass(frozen=True)
class ForcedResponseRow(Row):
    """One link at one speed: fem_core's periodic forced response against the full Exudyn model."""

    case: str
    speed_rad_s: float
    damping_beta_s: float
    link: str
    fem_core_m: float
    exudyn_m: float
    difference_pct: float
    exudyn_deflection_pct_of_length: float
    status: str


@dataclass(frozen=True)
class ThickLinkFrequencyRow(Row):
    """The thick-link case's frequencies (Hz) at phi2 = 0 in five models, and the shear effect
    1 - f_shear / f_Euler-Bernoulli (%) on each engine's side."""

    mode: int
    paper_element_hz: float
    hermite_hz: float
    timoshenko_hz: float
    exudyn_ancf_hz: float
    exudyn_geometrically_exact_hz: float
    shear_effect_fem_core_pct: float
    shear_effect_exudyn_pct: float


@dataclass(frozen=True)
class ThickLinkTongueRow(Row):
    """The thick-link case's first 2 pi tongue (rad/s) per fem_core element, and Floquet's growth
    per revolution at its midpoint (2 modes, N1 = 16)."""

    element: str
    lower_rad_s: float
    upper_rad_s: float
    midpoint_rad_s: float
    growth_per_revolution: float
