"""How much a report computes: every run setting of every stage, in one place."""

from __future__ import annotations

from dataclasses import dataclass, field

from exudyn_models.growth import RunSettings
from exudyn_models.multipliers import MultiplierSettings


@dataclass(frozen=True)
class Profile:
    """How much each stage computes. The positional fields differ between profiles; the ones
    with defaults are the same for all of them but belong here too, so that no stage keeps a
    run setting of its own."""

    name: str
    unstable_speeds: int  # Exudyn speeds per case inside fem_core's unstable ranges
    stable_speeds: int  # ... and in its stable gaps
    paper_gap_speeds: int  # case 4: speeds in the paper's stable gaps that fem_core finds unstable
    validity_speeds: int  # full-model speeds per case
    validity_revolutions: int
    curve_speeds: int  # Floquet curve points per case
    chart_e_steps: int
    marker_angles: int  # Exudyn frequency markers over the cycle
    growth_cases: tuple = ("case1", "case3", "case4")  # cases of the Exudyn growth cross-check
    fig5_modes: int = 3  # frequency curves drawn over the cycle (Fig. 5)
    fig5_samples: int = 128  # crank angles of those curves
    table4_samples: int = 1024  # crank angles of the eigen sweep behind Table 4's harmonics
    curve_chunks: int = 4  # Floquet curve tasks per case: keeps the workers busy, few model rebuilds
    damping_speed: float = 120.0  # rad/s, case 4's material-damping check
    damping_beta: float = 2e-4  # s
    damping_revolutions: int = 6
    paper_fit_grid_points: int = 45  # force-analysis scales on the fit's grid (section 7)
    # the rules whose two-scale fit section 7 makes (compare.paper_fit.RULES: "paper", "ours")
    paper_fit_two_scale_rules: tuple = ("paper", "ours")
    # section 9: full-model speeds of the forced-response check per case, (rad/s, beta K damping in s)
    designer_response_points: dict = field(
        default_factory=lambda: {
            "case1": ((7.5, 2e-4), (12.5, 2e-4), (17.5, 2e-4), (20.0, 2e-4), (25.0, 2e-4)),
            "steel-crank-rocker": ((5.0, 0.0), (20.0, 0.0), (40.0, 0.0), (60.0, 2e-4), (100.0, 2e-4)),
        }
    )
    designer_map: tuple = ((2e-3, 8e-3), (10.0, 600.0))  # coupler thickness (m), speeds (rad/s)
    designer_map_values: int = 41
    designer_map_speeds: int = 400
    # Exudyn's 40-revolution growth runs at the stable speeds (3 runs each, 40 % of the quick
    # sweep); without them the multiplier runs alone judge those speeds (docs/validation.md)
    stable_growth_runs: bool = True
    # Exudyn's growth runs at the widest this many of a case's chosen unstable ranges (None: at all
    # of them); the multiplier runs measure the leading multiplier at every chosen speed
    unstable_growth_runs: int | None = None
    # the cases whose chosen speeds get Exudyn growth runs at all (None: every growth case); the
    # others are judged by their multiplier runs alone
    growth_run_cases: tuple | None = None

    def __post_init__(self):
        if self.unstable_growth_runs is not None and self.unstable_growth_runs < 0:
            raise ValueError(f"unstable_growth_runs = {self.unstable_growth_runs}: must be None or at least 0")
        unknown = set(self.growth_run_cases or ()) - set(self.growth_cases)
        if unknown:
            raise ValueError(f"growth_run_cases = {self.growth_run_cases}: {sorted(unknown)} not in growth_cases")
        rules = set(self.paper_fit_two_scale_rules) - {"paper", "ours"}
        if rules:
            raise ValueError(f"paper_fit_two_scale_rules = {self.paper_fit_two_scale_rules}: {sorted(rules)} unknown")

    def growth_speeds(self, case: str, chosen) -> list:
        """The chosen speeds of ``case`` (crosscheck.SelectedSpeed, in their order) that get an
        Exudyn growth run; every chosen speed gets a multiplier run."""
        if self.growth_run_cases is not None and case not in self.growth_run_cases:
            return []
        ranges = sorted((s for s in chosen if s.kind == "unstable range"), key=lambda s: -s.ranking_width)
        dropped = [] if self.unstable_growth_runs is None else ranges[self.unstable_growth_runs :]
        return [
            s
            for s in chosen
            if (s.kind != "stable gap" or self.stable_growth_runs) and not any(s is d for d in dropped)
        ]

    def left_out(self, cases=None) -> list[str]:
        """What this profile leaves out that the default one computes, for the report's summary
        (``cases``: the report's, default every growth case)."""
        cases = self.growth_cases if cases is None else cases
        out = []
        if not self.stable_growth_runs:
            out.append(
                "Exudyn's growth runs at the stable speeds (40 revolutions, 3 runs each); the multiplier runs "
                "still judge those speeds, but the two checks that only a growth run measures there (the "
                "nominal stays straight, the axial force follows the rigid-body analysis) are not made"
            )
        if self.unstable_growth_runs is not None:
            out.append(
                f"Exudyn's growth runs at all but the widest {self.unstable_growth_runs} of each case's chosen "
                "unstable ranges (3 runs each); the multiplier runs still measure the leading multiplier there "
                "against fem_core's reference"
            )
        if "ours" not in self.paper_fit_two_scale_rules:
            out.append(
                "section 7's two-scale fit under our rule (Floquet-classified ranges, about 80 classifications of "
                "every interval); the one-scale fits of both rules and the paper rule's two-scale fit are made"
            )
        runs_for = self.growth_cases if self.growth_run_cases is None else self.growth_run_cases
        others = [c for c in self.growth_cases if c in cases and c not in runs_for]
        if others:
            kept = [c for c in self.growth_run_cases if c in cases]
            out.append(
                f"Exudyn's growth runs for {', '.join(others)} (the growth table has "
                f"{', '.join(kept) or 'no case'}); their multiplier runs still judge every chosen speed "
                "and measure the leading multiplier against fem_core's reference"
            )
        return out

    def growth_settings(self) -> RunSettings:
        """Exudyn's linear-stability growth runs at the chosen speeds."""
        return RunSettings()

    def multiplier_settings(self) -> MultiplierSettings:
        """The Exudyn multiplier runs at the growth speeds (2 x 4 copies, 2 revolutions, with the
        step halving that measures each speed's resolution)."""
        return MultiplierSettings()

    def validity_settings(self) -> RunSettings:
        """The full model's run settings, one place for the sweep and the record lookup."""
        return RunSettings.full_model(self.validity_revolutions)

    def damping_settings(self, damping: float) -> RunSettings:
        """The damping check's short runs, without and with material damping."""
        return RunSettings(
            revolutions=self.damping_revolutions, max_revolutions=self.damping_revolutions, damping=damping
        )


PROFILES = {
    "quick": Profile(
        "quick",
        unstable_speeds=2,
        stable_speeds=1,
        paper_gap_speeds=0,
        validity_speeds=3,
        validity_revolutions=4,
        curve_speeds=20,
        chart_e_steps=26,
        marker_angles=8,
        paper_fit_grid_points=25,
        designer_response_points={"case1": ((12.5, 2e-4),), "steel-crank-rocker": ((20.0, 0.0),)},
        designer_map_values=13,
        designer_map_speeds=120,
        stable_growth_runs=False,
        unstable_growth_runs=1,
        # case 4's converge in 12 revolutions (5 task-s); cases 1 and 3 took 25 and 19 task-s, and
        # their multiplier runs agreed with them within 1.1 % and 0.03 % (docs/performance.md,
        # the release of 2026-12-23)
        growth_run_cases=("case4",),
        paper_fit_two_scale_rules=("paper",),
    ),
    "default": Profile(
        "default",
        unstable_speeds=5,
        stable_speeds=3,
        paper_gap_speeds=2,
        validity_speeds=8,
        validity_revolutions=8,
        curve_speeds=48,
        chart_e_steps=101,
        marker_angles=12,
    ),
    "full": Profile(
        "full",
        unstable_speeds=8,
        stable_speeds=4,
        paper_gap_speeds=3,
        validity_speeds=16,
        validity_revolutions=12,
        curve_speeds=96,
        chart_e_steps=201,
        marker_angles=24,
    ),
}
