"""The settings of fem_core's modal model and of a stability analysis, as typed records, with
the named presets (docs/formulation.md sections 5-12).

Every setting of the modal method travels between modules as one of these: the command line
builds them from its options (``compare/cli/args.py``), the analysis and the report's plan take
them, and the analysis' result carries what it was computed with
(:class:`~fem_core.stability.settings_record.AnalysisSettings`). The element formulation and the
mesh are not here: they belong to the discretised mechanism (:class:`~fem_core.assembly.ReducedSystem`),
which every analysis is handed.

The paper's setting is a preset for reproducing the paper (its Tables 5 and 7, Fig. 6), not a
default for answers: with 2 modes the verdicts miss every instability a higher mode takes part
in. The commands choose the number of modes by convergence unless told
(:mod:`fem_core.stability.modal_convergence`, section 12.2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .eigen import MIN_NFFT
from .errors import FourbarInputError
from .modal import force_analysis_scales, modal_model

#: The phi2-derivative rules of the modal matrix (section 6).
DERIVATIVES = ("five-point", "spectral")


@dataclass(frozen=True)
class ScanSettings:
    """How finely the Floquet scan looks.

    Attributes
    ----------
    resolution : relative spacing of the scan grid (5e-4: 0.05 % of the speed); a band of
        instability narrower than this can be missed
    bisection_rtol : relative width to which each change of state is bisected
    step_factor : the grid's fixed steps per revolution, in multiples of the first guess
    """

    resolution: float = 5e-4
    bisection_rtol: float = 1e-6
    step_factor: int = 1

    def __post_init__(self):
        if not (np.isfinite(self.resolution) and 1e-7 <= self.resolution <= 0.1):
            raise FourbarInputError(f"scan resolution = {self.resolution!r}: must be between 1e-7 and 0.1 (relative)")
        if not (np.isfinite(self.bisection_rtol) and 0 < self.bisection_rtol < self.resolution):
            raise FourbarInputError(
                f"bisection rtol = {self.bisection_rtol!r}: must be positive and below the resolution"
            )
        if self.step_factor < 1:
            raise FourbarInputError(f"scan step factor = {self.step_factor!r}: must be at least 1")

    def describe(self) -> str:
        return (
            f"every interval scanned by Floquet at {100 * self.resolution:.3g} % of speed, "
            f"changes of state bisected to {self.bisection_rtol:.0e} relative"
        )


@dataclass(frozen=True)
class ModelSettings:
    """The modal model of a discretised mechanism (eq. 30-32, sections 5-7): its first ``modes``
    tracked modes over ``n_fft`` crank angles, ``derivative`` the rule of their phi2-derivatives
    (the paper's five-point eq. 27, or spectral), and the research knobs (section 20; 1 = the
    physics): ``axial_force_scale`` on the rigid-body axial force, ``force_analysis_scale``
    (S_P, S_a) on the force analysis' parts of it only (a number sets both)."""

    modes: int = 2
    n_fft: int = 1024
    derivative: str = "five-point"
    axial_force_scale: float = 1.0
    force_analysis_scale: tuple[float, float] = (1.0, 1.0)

    def __post_init__(self):
        _check_whole("modes", self.modes, 1)
        _check_whole("nfft", self.n_fft, MIN_NFFT)
        if self.derivative not in DERIVATIVES:
            raise FourbarInputError(f"derivative = {self.derivative!r}: must be one of {', '.join(DERIVATIVES)}")
        if not math.isfinite(self.axial_force_scale):
            raise FourbarInputError(f"axial-force-scale = {self.axial_force_scale!r}: must be finite")
        object.__setattr__(self, "force_analysis_scale", force_analysis_scales(self.force_analysis_scale))

    @classmethod
    def of(cls, modal) -> ModelSettings:
        """The settings a :class:`~fem_core.modal.ModalModel` was built with."""
        return cls(
            modal.n_modes, int(modal.phi2.size), modal.derivative, modal.axial_force_scale, modal.force_analysis_scale
        )

    def with_modes(self, modes: int) -> ModelSettings:
        return replace(self, modes=modes)

    @property
    def at_physics(self) -> bool:
        """True when both research knobs are 1 (the physics)."""
        return self.axial_force_scale == 1.0 and self.force_analysis_scale == (1.0, 1.0)

    def departures(self) -> dict:
        """The derivative rule and the research knobs where they are not the default's, by the
        names the outputs use: what a record or cache key made before they could be chosen adds
        (so that its default keys stay what they were)."""
        out = {}
        if self.derivative != DERIVATIVES[0]:
            out["derivative"] = self.derivative
        if not self.at_physics:
            out["axial_force_scale"] = self.axial_force_scale
            out["force_analysis_scale"] = list(self.force_analysis_scale)
        return out

    def build(self, system, sweep=None, memory_limit: float | None = None):
        """The :class:`~fem_core.modal.ModalModel` of ``system`` (a ReducedSystem); ``sweep``: an
        eigen sweep to reuse (at least ``modes`` modes at ``n_fft`` angles)."""
        return modal_model(
            system,
            self.modes,
            self.n_fft,
            self.derivative,
            self.axial_force_scale,
            sweep=sweep,
            memory_limit=memory_limit,
            force_analysis_scale=self.force_analysis_scale,
        )


@dataclass(frozen=True)
class StabilitySettings:
    """A stability analysis (sections 8-12): the modal ``model``, ``harmonics`` N2 in the periodic
    solutions, ``coef_harmonics`` N1 in the coefficient series, the fictitious parameter ``e``
    (1 = the mechanism), and the Floquet ``scan`` of every interval between critical speeds (None:
    each interval judged by its midpoint only, which can hide a combination resonance)."""

    model: ModelSettings = field(default_factory=ModelSettings)
    harmonics: int = 33
    coef_harmonics: int = 16
    e: float = 1.0
    scan: ScanSettings | None = field(default_factory=ScanSettings)

    def __post_init__(self):
        _check_whole("harmonics", self.harmonics, 1)
        _check_whole("coef-harmonics", self.coef_harmonics, 1)
        if not (isinstance(self.e, int | float) and math.isfinite(self.e)):
            raise FourbarInputError(f"e = {self.e!r}: must be a finite number")
        if self.scan is not None and not isinstance(self.scan, ScanSettings):
            raise FourbarInputError(f"scan = {self.scan!r}: must be ScanSettings or None (no scan)")

    @property
    def modes(self) -> int:
        return self.model.modes

    def with_model(self, model: ModelSettings) -> StabilitySettings:
        return replace(self, model=model)

    def with_modes(self, modes: int, coef_harmonics: int | None = None) -> StabilitySettings:
        """The same analysis of ``modes`` modes (and N1 ``coef_harmonics`` where given)."""
        return replace(self, model=self.model.with_modes(modes), coef_harmonics=coef_harmonics or self.coef_harmonics)

    def without_scan(self) -> StabilitySettings:
        return replace(self, scan=None)

    def truncations(self) -> dict:
        """The four truncations of the modal method, by the names the outputs use."""
        return {
            "modes": self.model.modes,
            "n_fft": self.model.n_fft,
            "harmonics": self.harmonics,
            "coef_harmonics": self.coef_harmonics,
        }


@dataclass(frozen=True)
class ResponseSettings:
    """What a forced response (:func:`fem_core.response.forced_response`, section 23) was
    computed with: its modal ``model`` (as built), H ``harmonics`` (the coefficient series keeps
    2H), the quasi-static correction of the modes above the model's and the points per element."""

    model: ModelSettings
    harmonics: int
    static_correction: bool
    points_per_element: int

    @property
    def modes(self) -> int:
        return self.model.modes

    @property
    def coef_harmonics(self) -> int:
        return 2 * self.harmonics

    def as_dict(self) -> dict:
        """JSON: the keys it always had, and the model's :meth:`~ModelSettings.departures`."""
        return {
            "modes": self.model.modes,
            "harmonics": self.harmonics,
            "coef_harmonics": self.coef_harmonics,
            "nfft": self.model.n_fft,
            "static_correction": self.static_correction,
            "points_per_element": self.points_per_element,
            **self.model.departures(),
        }


def _check_whole(name: str, value, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise FourbarInputError(f"{name} = {value!r}: must be a whole number of at least {minimum}")


#: Yu & Cleghorn (2002): 2 modes, N_FFT 1024, N2 = 33, N1 = 16 (for reproducing the paper).
PAPER = StabilitySettings(ModelSettings(modes=2, n_fft=1024), harmonics=33, coef_harmonics=16)

#: The converged linear reference the Exudyn cross-check compares with: 10 modes, N1 = 64. Case 1
#: at 331.7 rad/s grows by 4.48 per revolution with 8 modes, 4.62 with 10, 4.69 with 20; cases 3
#: and 4 cannot track 12 modes 2 pi-periodically (a veering pair flips sign).
REFERENCE = StabilitySettings(ModelSettings(modes=10, n_fft=1024), harmonics=33, coef_harmonics=64)
