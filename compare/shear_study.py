"""Thick links side by side (issue 21, docs/formulation.md 3.1): the shipped thick-link case
(``thick-crank-rocker``, h / L = 1/8) with fem_core's three elements (the paper's, Hermite,
Timoshenko) and Exudyn's two beams (ANCF, geometrically exact), each on a converged mesh.

What it measures: the first five frequencies at phi2 = 0 of every model; the shear effect
1 - f_Timoshenko / f_Euler-Bernoulli on each engine's side; and what shear does to stability:
the bounds of the first 2 pi tongue of each fem_core element (harmonic balance with the paper's
settings, 2 modes and N1 = 16: a fast model stated as such, not the converged one) and Floquet's
growth per revolution at each tongue's midpoint (the same model).

Weak spot: no Exudyn growth rate here; each Exudyn run on this case takes 1.5 to 6 minutes.
Measured once (docs/formulation.md 18.1): Exudyn's leading multipliers at the tongues' midpoints
agree with fem_core's 4-mode ones to 6.3 % (ANCF) and 3.2 % (geometrically exact), while
Benettin's growth there is too low by half: a weak instability among many neutral multipliers.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from exudyn_models.frequencies import exudyn_frequencies
from fem_core.assembly import ReducedSystem
from fem_core.eigen import natural_frequencies
from fem_core.mechanism import Mechanism, load_mechanism
from fem_core.settings import PAPER
from fem_core.stability import Floquet, PeriodicSystem
from fem_core.stability.analysis import stability_analysis

THICK_CASE = "thick-crank-rocker"
FEM_CORE_ELEMENTS = ("yu-cleghorn-3node", "hermite-2node", "timoshenko")
FEM_CORE_MESH = (8, 16, 16)  # converged to 1e-6 on the first five (the paper element's 4/8/8 is within 1e-9)
EXUDYN_BEAMS = ("ancf", "geometrically-exact")
EXUDYN_ELEMENTS = 32  # per link: within 1.2e-5 of 16 (docs/formulation.md 18.1)
N_MODES = 5
#: the window of the first 2 pi tongue (the coupler's, harmonic order 8; 285.6-287.5 rad/s with
#: the Euler-Bernoulli elements, 283.2-285.5 with Timoshenko)
TONGUE_WINDOW = (270.0, 300.0)


@dataclass(frozen=True)
class ModelFrequencies:
    """One model's first frequencies (Hz) at phi2 = 0."""

    engine: str  # "fem_core" or "exudyn"
    model: str  # the element or the beam
    mesh: str
    shear_deformable: bool
    frequencies_hz: tuple


@dataclass(frozen=True)
class Tongue:
    """The first 2 pi tongue of one fem_core element (rad/s) and Floquet's growth at its middle."""

    element: str
    lower: float
    upper: float
    midpoint_growth_per_revolution: float

    @property
    def midpoint(self) -> float:
        return 0.5 * (self.lower + self.upper)


@dataclass(frozen=True)
class ShearComparison:
    """The side-by-side numbers of the module docstring."""

    case: str
    models: tuple  # of ModelFrequencies
    tongues: tuple  # of Tongue

    def frequencies(self, model: str) -> np.ndarray:
        return np.array(next(m.frequencies_hz for m in self.models if m.model == model))

    def shear_effect(self, engine: str) -> np.ndarray:
        """1 - f_shear / f_Euler-Bernoulli per mode: Timoshenko against the paper element, or the
        geometrically exact beam against ANCF."""
        shear, plain = ("timoshenko", "yu-cleghorn-3node") if engine == "fem_core" else ("geometrically-exact", "ancf")
        return 1.0 - self.frequencies(shear) / self.frequencies(plain)

    def largest_difference(self, a: str, b: str) -> float:
        """Largest relative difference of two models' frequencies."""
        return float(np.max(np.abs(self.frequencies(a) / self.frequencies(b) - 1.0)))

    def as_dict(self) -> dict:
        return {
            "case": self.case,
            "models": [asdict(m) for m in self.models],
            "shear_effect": {e: self.shear_effect(e).tolist() for e in ("fem_core", "exudyn")},
            "tongues": [dict(asdict(t), midpoint=t.midpoint) for t in self.tongues],
            "tongue_model": {"modes": PAPER.modes, "n_fft": PAPER.model.n_fft, "coef_harmonics": PAPER.coef_harmonics},
        }


def shear_comparison(mech: Mechanism | None = None) -> ShearComparison:
    """The comparison on ``mech`` (default the shipped thick-link case)."""
    mech = mech or load_mechanism(THICK_CASE)
    models, tongues = [], []
    for element in FEM_CORE_ELEMENTS:
        system = ReducedSystem(mech.with_mesh(FEM_CORE_MESH), element)
        hz = natural_frequencies(system, [0.0], N_MODES, method="dense")[0][0] / (2.0 * np.pi)
        mesh = "/".join(map(str, FEM_CORE_MESH))
        models.append(
            ModelFrequencies("fem_core", element, mesh, system.links[1].element.shear_deformable, tuple(map(float, hz)))
        )
        tongues.append(_first_tongue(ReducedSystem(mech, element), element))
    for beam in EXUDYN_BEAMS:
        hz = exudyn_frequencies(mech, [0.0], N_MODES, EXUDYN_ELEMENTS, beam)[0]
        models.append(
            ModelFrequencies("exudyn", beam, f"{EXUDYN_ELEMENTS} per link", beam != "ancf", tuple(map(float, hz)))
        )
    return ShearComparison(mech.name, tuple(models), tuple(tongues))


def _first_tongue(system: ReducedSystem, element: str) -> Tongue:
    """The lowest pair of 2 pi critical speeds in :data:`TONGUE_WINDOW` and the growth between."""
    modal = PAPER.model.build(system)
    analysis = stability_analysis(system, PAPER.without_scan(), modal=modal)
    speeds = analysis.critical.period_2pi
    lo, hi = TONGUE_WINDOW
    inside = np.sort(speeds[(speeds >= lo) & (speeds <= hi)])
    if inside.size < 2:
        raise RuntimeError(f"{element}: no 2 pi tongue in {lo}-{hi} rad/s (critical speeds {inside.tolist()})")
    lower, upper = float(inside[0]), float(inside[1])
    growth = Floquet().stability(PeriodicSystem.from_modal(modal, PAPER.coef_harmonics), [0.5 * (lower + upper)])
    return Tongue(element, lower, upper, float(growth.growth_per_revolution[0]))
