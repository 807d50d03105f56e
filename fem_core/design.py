"""Design maps over (crank speed x a design parameter), and critical-speed sensitivities
(docs/formulation.md section 21).

A design parameter is one numeric field of the mechanism description, named as in the TOML
file: ``coupler.thickness``, ``rocker.youngs_modulus``, ``pin_masses.crank_coupler``,
``ground_length``. For each value the whole pipeline runs again (eigen sweep, modal reduction,
harmonic balance, Floquet), so a map column is exactly what ``fourbar critical-speeds`` and
``fourbar growth`` would say for that design.

Weak points, stated plainly: a map is sampled, so a band narrower than the speed spacing can
fall between samples (the harmonic-balance boundaries drawn on it are exact, the colours are
samples); speeds below the lowest speed Floquet resolves for a design are left blank, not
judged.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .assembly import ReducedSystem
from .elements import DEFAULT_ELEMENT, element_fingerprint, get_element
from .errors import FourbarInputError, ModeTrackingError
from .mechanism import LINK_NAMES, Link, Mechanism, PinMasses
from .response import ViscousDamping, forced_response, response_model
from .settings import PAPER, ModelSettings, StabilitySettings
from .stability import Floquet, HarmonicBalance, PeriodicSystem
from .stability.damping import check_damping_ratio
from .stability.modal_convergence import COEF_HARMONICS, ConvergenceSettings, ModelFamily, converge_modes
from .stability.resolution import UnresolvedCoefficientsError, adequate_coef_harmonics, series_resolution
from .stability.scan import fixed_step_multipliers
from .threads import single_threaded_blas

_TOP_LEVEL = ("ground_length",)
_UNITS = {
    "ground_length": "m",
    "length": "m",
    "thickness": "m",
    "width": "m",
    "youngs_modulus": "Pa",
    "yield_strength": "Pa",
    "density": "kg/m^3",
}
#: The fewest modes a design falls back to where the map's modes do not track (the paper's).
MIN_MAP_MODES = 2
#: A map's analysis unless told: the paper's truncations (the command line converges its modes).
MAP_ANALYSIS = PAPER.without_scan()


def _numeric_fields(cls) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls) if f.type in ("float", float, "float | None"))


@dataclass(frozen=True)
class DesignParameter:
    """One numeric field of the mechanism description, ``group.field`` or a top-level name."""

    group: str | None  # a link name, "pin_masses", or None (top level)
    field: str

    @property
    def name(self) -> str:
        return self.field if self.group is None else f"{self.group}.{self.field}"

    @property
    def unit(self) -> str:
        """The field's SI unit, as in the TOML."""
        if self.group == "pin_masses":
            return "kg"
        return _UNITS[self.field]

    @classmethod
    def parse(cls, text: str) -> DesignParameter:
        """``"coupler.thickness"`` -> DesignParameter("coupler", "thickness"), checked."""
        text = text.strip()
        if "." not in text:
            if text in _TOP_LEVEL:
                return cls(None, text)
            raise FourbarInputError(
                f"parameter = {text!r}: expected LINK.FIELD (e.g. coupler.thickness), pin_masses.FIELD or "
                f"{', '.join(_TOP_LEVEL)}"
            )
        group, field = text.split(".", 1)
        allowed = {**{name: _numeric_fields(Link) for name in LINK_NAMES}, "pin_masses": _numeric_fields(PinMasses)}
        if group not in allowed:
            raise FourbarInputError(f"parameter = {text!r}: {group!r} is not one of {', '.join(allowed)}")
        if field not in allowed[group]:
            raise FourbarInputError(
                f"parameter = {text!r}: {group}.{field} is not a numeric field; one of {', '.join(allowed[group])}"
            )
        return cls(group, field)

    def value(self, mech: Mechanism) -> float:
        owner = mech if self.group is None else getattr(mech, self.group)
        return float(getattr(owner, self.field))

    def apply(self, mech: Mechanism, value: float) -> Mechanism:
        """A copy of ``mech`` with this field set to ``value``; the description's own checks run
        (a crank that can no longer turn fully, a negative length: MechanismError naming it)."""
        value = float(value)
        if self.group is None:
            return dataclasses.replace(mech, **{self.field: value})
        if self.group == "pin_masses":
            return dataclasses.replace(mech, pin_masses=dataclasses.replace(mech.pin_masses, **{self.field: value}))
        return mech.replace_link(self.group, **{self.field: value})


def apply_changes(mech: Mechanism, changes) -> Mechanism:
    """``mech`` with every (parameter name, value) of ``changes`` applied in turn
    (:meth:`DesignParameter.apply`: MechanismError naming a value the description refuses)."""
    for name, value in changes:
        mech = DesignParameter.parse(name).apply(mech, value)
    return mech


@dataclass(frozen=True)
class MapSettings:
    """What determines a map column besides the mechanism (all of it enters the resume key).

    ``analysis`` is the stability analysis of every design (its scan is not used: the map's own
    grid judges). Its N_FFT and N1 are where each design starts: a design whose coefficients
    they do not resolve (a sharp veering of two retained modes) is refined, N1 doubled up to
    N_FFT / 4 and then N_FFT quadrupled up to ``max_fft``, until the coefficients' content above
    N1 is within :data:`fem_core.stability.resolution.RESOLUTION_TOLERANCE`
    (docs/formulation.md section 7.1); if that fails, the column fails with the reason.
    """

    analysis: StabilitySettings = MAP_ANALYSIS
    step_factor: int = 1
    max_fft: int = 16384
    damping_ratio: float = 0.0  # modal damping ratio zeta of every retained mode (section 22)
    element: str = DEFAULT_ELEMENT  # the fem_core element formulation of every design

    def __post_init__(self):
        check_damping_ratio(self.damping_ratio)
        get_element(self.element)  # an unknown name is refused here, by name

    @property
    def modes(self) -> int:
        return self.analysis.modes

    def as_dict(self) -> dict:
        """The settings as a plain dict, the element by :func:`element_fingerprint` (its name, and
        for a plug-in the hash of its code): what a map's cache key is made from. The derivative
        and the research knobs enter only where they are not the default's (the keys of maps made
        before they could be chosen stay valid)."""
        model, analysis = self.analysis.model, self.analysis
        out = {
            "n_modes": model.modes,
            "n_fft": model.n_fft,
            "n_harmonics": analysis.harmonics,
            "n_coef_harmonics": analysis.coef_harmonics,
            "step_factor": self.step_factor,
            "max_fft": self.max_fft,
            "damping_ratio": self.damping_ratio,
            "element": element_fingerprint(self.element),
        }
        out.update(model.departures())
        if analysis.e != 1.0:
            out["e"] = analysis.e
        return out


@dataclass
class MapColumn:
    """One design's stability at the map's speeds.

    ``growth_per_revolution`` and ``max_multiplier`` are NaN below ``lowest_resolved_speed``
    (no verdict there) and everywhere when ``error`` says why the design could not be analysed
    (an invalid geometry, a mode-tracking failure): a failure, never a verdict.
    """

    value: float
    speeds: np.ndarray
    growth_per_revolution: np.ndarray
    max_multiplier: np.ndarray
    critical_2pi: np.ndarray
    critical_4pi: np.ndarray
    lowest_resolved_speed: float
    error: str | None = None
    n_fft: int = 0  # what resolved this design's coefficients (0: not analysed)
    n_coef_harmonics: int = 0
    n_modes: int = 0  # the modes used: the map's, or fewer where its modes do not track (0: not analysed)
    deflection_ratio: np.ndarray | None = None  # (S,) largest peak deflection / length of any flexible link
    stress_ratio: np.ndarray | None = None  # (S,) largest peak bending stress / yield (links with one)

    def to_json(self) -> dict:
        def floats(a):
            return [None if not np.isfinite(v) else float(v) for v in np.asarray(a, dtype=float)]

        return {
            "value": self.value,
            "speeds_rad_s": floats(self.speeds),
            "growth_per_revolution": floats(self.growth_per_revolution),
            "max_multiplier": floats(self.max_multiplier),
            "critical_2pi_rad_s": floats(self.critical_2pi),
            "critical_4pi_rad_s": floats(self.critical_4pi),
            "lowest_resolved_speed_rad_s": self.lowest_resolved_speed,
            "error": self.error,
            "n_fft": self.n_fft,
            "n_coef_harmonics": self.n_coef_harmonics,
            "n_modes": self.n_modes,
            "deflection_ratio": None if self.deflection_ratio is None else floats(self.deflection_ratio),
            "stress_ratio": None if self.stress_ratio is None else floats(self.stress_ratio),
        }

    @classmethod
    def from_json(cls, record: dict) -> MapColumn:
        def arr(key):
            return np.array([np.nan if v is None else v for v in record[key]], dtype=float)

        return cls(
            value=float(record["value"]),
            speeds=arr("speeds_rad_s"),
            growth_per_revolution=arr("growth_per_revolution"),
            max_multiplier=arr("max_multiplier"),
            critical_2pi=arr("critical_2pi_rad_s"),
            critical_4pi=arr("critical_4pi_rad_s"),
            lowest_resolved_speed=np.nan
            if record["lowest_resolved_speed_rad_s"] is None
            else float(record["lowest_resolved_speed_rad_s"]),
            error=record.get("error"),
            n_fft=int(record.get("n_fft", 0)),
            n_coef_harmonics=int(record.get("n_coef_harmonics", 0)),
            n_modes=int(record.get("n_modes", 0)),
            deflection_ratio=None if record.get("deflection_ratio") is None else arr("deflection_ratio"),
            stress_ratio=None if record.get("stress_ratio") is None else arr("stress_ratio"),
        )

    @classmethod
    def failed(cls, value: float, speeds, reason: str) -> MapColumn:
        nan = np.full(np.shape(speeds), np.nan)
        speeds = np.asarray(speeds, dtype=float)
        return cls(float(value), speeds, nan, nan.copy(), np.zeros(0), np.zeros(0), np.nan, reason)


@single_threaded_blas
def map_column(mech: Mechanism, speeds, settings: MapSettings | None = None, value: float = np.nan) -> MapColumn:
    """Floquet growth per revolution at ``speeds`` (rad/s), with the modal damping ratio of
    ``settings`` (docs/formulation.md section 22), and the harmonic-balance critical speeds of one
    design (undamped: the boundaries of the undamped tongues; sections 8, 9, 21).

    Each speed is integrated with a fixed step count (the scan's rule, section 12): a symplectic
    step keeps stable multipliers on the unit circle, so the verdicts are exact and the growth is
    accurate to the step's O(h^6). Invalid input for this design (FourbarInputError: a geometry
    that cannot turn, a tracking failure) gives a failed column with the reason.
    """
    speeds = np.asarray(speeds, dtype=float)
    settings = settings or MapSettings()
    try:
        system = ReducedSystem(mech, settings.element)
        modal, n1, periodic, floor = _judging_model(system, settings, float(np.min(speeds)))
        floquet = Floquet()
        critical = HarmonicBalance(settings.analysis.harmonics, n1).critical_speeds(periodic, settings.analysis.e)
    except FourbarInputError as exc:
        return MapColumn.failed(value, speeds, str(exc))
    resolved = speeds >= floor
    growth = np.full(speeds.shape, np.nan)
    max_mult = np.full(speeds.shape, np.nan)
    if np.any(resolved):
        mult = fixed_step_multipliers(
            floquet,
            periodic,
            speeds[resolved],
            settings.analysis.e,
            settings.step_factor,
            damping_ratio=settings.damping_ratio,
        )
        modulus = np.max(np.abs(mult), axis=1)
        max_mult[resolved] = modulus
        growth[resolved] = np.log(modulus)
    deflection, stress = _response_ratios(system, modal, speeds, settings.damping_ratio)
    lo, hi = speeds.min(), speeds.max()

    def inside(w):
        return w[(w >= lo) & (w <= hi)]

    return MapColumn(
        value=float(value),
        speeds=speeds,
        growth_per_revolution=growth,
        max_multiplier=max_mult,
        critical_2pi=inside(critical.period_2pi),
        critical_4pi=inside(critical.period_4pi),
        lowest_resolved_speed=float(floor),
        n_fft=int(modal.phi2.size),
        n_coef_harmonics=int(n1),
        n_modes=int(modal.n_modes),
        deflection_ratio=deflection,
        stress_ratio=stress,
    )


def _response_ratios(system: ReducedSystem, modal, speeds: np.ndarray, damping_ratio: float):
    """The forced periodic response's largest deflection / length and bending stress / yield over
    the flexible links at ``speeds`` (docs/formulation.md section 23); stress None when no link
    has a yield strength. At a 2 pi critical speed the undamped response is unbounded (inf)."""
    model = response_model(system, modal=modal)
    damping = ViscousDamping.modal_ratio(modal, damping_ratio) if damping_ratio else None
    links = forced_response(model, speeds, damping).links.values()
    deflection = np.max([pk.deflection_ratio for pk in links], axis=0) if links else None
    stresses = [pk.stress_ratio for pk in links if pk.stress_ratio is not None]
    return deflection, (np.max(stresses, axis=0) if stresses else None)


def _judging_model(system: ReducedSystem, settings: MapSettings, lowest: float):
    """(modal, N1, PeriodicSystem, lowest resolved speed) of the design: the map's modes, or 2
    fewer at a time (down to :data:`MIN_MAP_MODES`) while their lowest resolved speed (section 9)
    is above the map's ``lowest`` speed, so that every map speed gets a verdict."""
    while True:
        modal, n1 = resolved_modal_model(system, settings)
        periodic = PeriodicSystem.from_modal(modal, n1)
        floor = Floquet().min_speed(periodic, settings.analysis.e)
        if floor <= lowest or modal.n_modes <= MIN_MAP_MODES:
            return modal, n1, periodic, floor
        settings = dataclasses.replace(settings, analysis=settings.analysis.with_modes(modal.n_modes - 2))


def resolved_modal_model(system: ReducedSystem, settings: MapSettings):
    """The modal model and N1 that resolve this design's coefficients (see :class:`MapSettings`);
    UnresolvedCoefficientsError if even ``max_fft`` angles do not. Where the map's modes do not
    track around the cycle for this design (section 6), 2 fewer, down to :data:`MIN_MAP_MODES`
    (the column records the modes it used)."""
    n_fft, modes = settings.analysis.model.n_fft, settings.modes
    while True:
        try:
            modal = dataclasses.replace(settings.analysis.model, modes=modes, n_fft=n_fft).build(system)
        except ModeTrackingError:
            if modes <= MIN_MAP_MODES:
                raise
            modes -= 2  # the map's modes do not all track for this design: the most that do
            continue
        n1 = adequate_coef_harmonics(modal, minimum=settings.analysis.coef_harmonics)
        if n1 is not None:
            return modal, n1
        if 4 * n_fft > settings.max_fft:
            res = series_resolution(modal, n_fft // 4)
            raise UnresolvedCoefficientsError(
                f"the coefficients of eq. (32) are not resolved even by {n_fft} crank angles "
                f"({100 * res.truncation_tail:.3g} % of their content above harmonic {n_fft // 4}): two retained modes "
                "veer too sharply; no verdict for this design"
            )
        n_fft *= 4


@dataclass(frozen=True)
class DesignConvergence:
    """The model sequence at one design of a map (or why that design could not be analysed), and
    the model it gives the map: the sequence's choice where that judges every map speed, else the
    most modes that do (more modes raise the lowest speed Floquet resolves, section 9)."""

    changes: tuple  # ((parameter name, value), ...) applied to the base mechanism
    convergence: object = None  # fem_core.stability.modal_convergence.ModalConvergence
    error: str | None = None

    def label(self) -> str:
        return ", ".join(f"{name} = {value:.6g}" for name, value in self.changes)

    @property
    def model(self):
        """The ModelVerdicts the map takes from this design (None if not analysed)."""
        if self.convergence is None:
            return None
        if np.all(self.convergence.chosen.judged):
            return self.convergence.chosen
        whole = [m for m in self.convergence.models if np.all(m.judged)]
        return whole[-1] if whole else self.convergence.models[0]

    @property
    def converged(self) -> bool:
        return self.convergence is not None and self.convergence.converged and self.model is self.convergence.chosen

    def note(self, scale: float = 1.0, units: str = "rad/s") -> str:
        """Why the map takes fewer modes than the sequence chose ('' where it does not)."""
        if self.convergence is None or self.model is self.convergence.chosen:
            return ""
        chosen = self.convergence.chosen
        floor = float(np.min(self.convergence.speeds[chosen.judged])) if np.any(chosen.judged) else float("nan")
        return (
            f"{chosen.modes} modes judge only from {floor * scale:.4g} {units}; the map takes {self.model.modes}, "
            "the most that judge its lowest speed (start the map higher for more)"
        )


@dataclass(frozen=True)
class MapModel:
    """The modal model a whole map uses: the most modes (and N1) any sampled design gives it.

    Weak point, stated in every map: the sequence runs at a few designs (the ends and the middle
    of the parameter range, :func:`sampled_designs`), not at each; a design between them that
    needs more modes is judged with the map's."""

    modes: int
    coef_harmonics: int
    designs: tuple  # DesignConvergence per sampled design

    @property
    def converged(self) -> bool:
        done = [d for d in self.designs if d.convergence is not None]
        return bool(done) and all(d.converged for d in done)

    def describe(self, units: str = "rad/s", scale: float = 1.0) -> str:
        """One sentence: the map's model and whether the sampled designs' sequences converged."""
        done = [d for d in self.designs if d.convergence is not None]
        head = f"{self.modes} modes, N1 = {self.coef_harmonics}, from the model sequence at {len(self.designs)} designs"
        if self.converged:
            return head + ": converged at every one"
        short = [d for d in done if not d.converged]
        why = "; ".join(f"{d.label()}: {self._why(d, units, scale)}" for d in short[:2]) or "no design analysed"
        return head + f": NOT converged at {len(short)} of {len(done)} ({why})"

    @staticmethod
    def _why(design, units: str, scale: float) -> str:
        """Why one design's sequence did not settle the map's model: the map's note, else the
        sequence's own notes (where it ended), else its last change."""
        convergence = design.convergence
        reasons = [design.note(scale, units)] + list(convergence.notes)
        text = "; ".join(r for r in reasons if r)
        return text or (convergence.changes[-1].describe(units, scale) if convergence.changes else "one model only")

    def as_dict(self) -> dict:
        return {
            "modes": self.modes,
            "coef_harmonics": self.coef_harmonics,
            "converged": self.converged,
            "designs": [
                {
                    "design": {name: value for name, value in d.changes},
                    "error": d.error,
                    "map_modes": None if d.model is None else d.model.modes,
                    "converged": d.converged,
                    "note": d.note(),
                    "sequence": None if d.convergence is None else d.convergence.as_dict(),
                }
                for d in self.designs
            ],
        }


def sampled_designs(vary: list) -> list[tuple]:
    """The designs a map's model sequence runs at: the first, middle and last value of the first
    parameter, paired with the first, middle and last of the second (the diagonal), if any."""
    (first, values), *rest = vary
    n = len(values)
    out = []
    for i in sorted({0, (n - 1) // 2, n - 1}):
        changes = ((first, float(values[i])),)
        if rest:  # the same fraction of the second parameter's range
            second, values2 = rest[0]
            changes += ((second, float(values2[round(i / (n - 1) * (len(values2) - 1))])),)
        out.append(changes)
    return out


def converge_map_modes(
    mech: Mechanism,
    vary: list,
    speeds,
    settings=None,
    model: ModelSettings | None = None,
    damping_ratio=0.0,
    progress=None,
    element: str = DEFAULT_ELEMENT,
):
    """The model sequence (docs/formulation.md section 12.2) at each of :func:`sampled_designs`
    on the map's ``speeds`` (rad/s) with ``settings`` (:class:`ConvergenceSettings`; it ends at the
    first model that leaves a map speed unjudged, since the map cannot use it; every model with the
    map's modal ``damping_ratio``), each model built with ``model`` (its N_FFT, derivative and
    knobs; default :class:`~fem_core.settings.ModelSettings`), and the
    :class:`MapModel` of the most modes and N1 any of them chose. A design that cannot be analysed
    (invalid geometry, a tracking failure at the first model) is listed with the reason; if none
    can be, the map uses the first model of the sequence."""
    settings = dataclasses.replace(settings or ConvergenceSettings(), whole_window=True, damping_ratio=damping_ratio)
    speeds = np.asarray(speeds, dtype=float)
    designs = []
    for changes in sampled_designs(vary):
        try:
            family = ModelFamily(ReducedSystem(apply_changes(mech, changes), element), model or ModelSettings())
            convergence, _ = converge_modes(family, settings=settings, progress=progress, speeds=speeds)
        except FourbarInputError as exc:
            designs.append(DesignConvergence(changes, error=str(exc)))
        else:
            designs.append(DesignConvergence(changes, convergence))
    done = [d.model for d in designs if d.convergence is not None]
    if not done:
        return MapModel(settings.first, COEF_HARMONICS, tuple(designs))
    return MapModel(max(m.modes for m in done), max(m.coef_harmonics for m in done), tuple(designs))
