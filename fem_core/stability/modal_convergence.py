"""How many modes does a verdict need? Modal convergence over a speed window
(docs/formulation.md section 12.2).

The paper keeps 2 modes. Wherever a higher mode takes part (a combination resonance of modes 1
and 3, a tongue of mode 4) that truncation calls unstable speeds stable: case 1 at 114.7 and
195.7 rad/s is stable with 2 modes and grows by 0.854 and 2.79 per revolution with 10 modes
(Exudyn: 0.8545 and 2.798). So the number of modes is chosen by convergence: models of
``first``, ``first + step``, ... modes (N1 = :data:`COEF_HARMONICS`, the chosen one then checked
against twice that) judge the same geometric grid of the window with fixed-step Floquet
multipliers (the symplectic step keeps stable multipliers on the unit circle whatever the step,
section 12), and the answer is the smallest model whose verdicts agree with those of the next two
within :class:`ConvergenceTolerance`. Requiring two agreements, not one, matters: on an aluminium
crank-rocker 2 and 4 modes both see nothing in a window where 5 modes and more find a band.

Weak spots, stated in every result: a band narrower than a grid cell (``resolution``) is not
seen by the comparison; modes above the largest model tried cannot be excluded (a model whose
modes do not track around the cycle, or one over the time budget, ends the sequence, and the
result then says it did not converge); speeds below a model's lowest resolved speed are not
compared.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ModeTrackingError, ResourceLimitError
from ..settings import ModelSettings
from .floquet import Floquet
from .kernel import kernel_name
from .periodic import PeriodicSystem
from .results import stability_tolerance
from .scan import fixed_step_multipliers, grid

#: N1 of every model beyond the paper's (raised where the coefficients need more).
COEF_HARMONICS = 64
#: Relative spacing of the comparison grid.
RESOLUTION = 2e-3
#: The models tried: FIRST_MODES, FIRST_MODES + MODE_STEP, ... up to MAX_MODES.
FIRST_MODES = 2
MODE_STEP = 2
MAX_MODES = 16
#: Measured cost of one Magnus step per speed at 10 modes (numba kernel, 2 threads, 2-core
#: machine): the budget's estimate, scaled by (modes / 10)^3, 2.5 times for the numpy kernel.
STEP_SECONDS_10_MODES = 1.5e-5


@dataclass(frozen=True)
class ConvergenceTolerance:
    """When two models agree: the unstable share of the grid differs by at most ``measure``,
    each disagreement is a bound that moved by at most ``bound_cells`` grid cells (a run of
    differing speeds next to a range both call unstable; a band that appears or vanishes never
    agrees), and the peak growth per revolution (``pointwise``: the growth at every speed, for a few
    chosen speeds) differs by at most ``growth_rtol`` relative or ``growth_atol`` absolute."""

    measure: float = 0.01
    bound_cells: int = 2
    growth_rtol: float = 0.05
    growth_atol: float = 0.01
    pointwise: bool = False

    def describe(self) -> str:
        if self.pointwise:
            return (
                f"the same verdict and the growth within {100 * self.growth_rtol:g} % or {self.growth_atol:g}/rev "
                "at every speed"
            )
        return (
            f"unstable share within {100 * self.measure:g} % of the window, bounds within {self.bound_cells} "
            f"grid cells, peak growth within {100 * self.growth_rtol:g} % or {self.growth_atol:g}/rev"
        )


@dataclass(frozen=True)
class ModelVerdicts:
    """One model's fixed-step Floquet verdicts on the comparison grid."""

    modes: int
    coef_harmonics: int
    judged: np.ndarray  # bool per grid speed: at or above the model's lowest resolved speed
    unstable: np.ndarray  # bool per grid speed (False where not judged)
    growth: np.ndarray  # ln max|mu| per revolution (nan where not judged)
    seconds: float

    @property
    def unstable_share(self) -> float:
        return float(np.mean(self.unstable[self.judged])) if np.any(self.judged) else float("nan")

    def peak(self, speeds: np.ndarray, where=None) -> tuple[float, float]:
        """(speed, growth per revolution) of the fastest growth among the judged speeds."""
        mask = self.judged if where is None else self.judged & where
        if not np.any(mask):
            return float("nan"), float("nan")
        k = int(np.nanargmax(np.where(mask, self.growth, -np.inf)))
        return float(speeds[k]), float(max(self.growth[k], 0.0))


@dataclass(frozen=True)
class ModelChange:
    """What differs between two models' verdicts where both judge."""

    coarse: int  # modes of the first
    fine: int  # modes of the second
    speeds_compared: int
    share_change: float  # unstable share, fine minus coarse
    appearing: tuple  # (lower, upper) rad/s runs unstable only in the finer model, not at a bound
    vanishing: tuple  # runs unstable only in the coarser model, not at a bound
    moved_cells: int  # the longest run of differing speeds at a bound both share
    growth_change: float  # peak growth per revolution (pointwise: where it changes most), fine - coarse
    agrees: bool

    def describe(self, units: str = "rad/s", scale: float = 1.0) -> str:
        def runs(items):
            shown = ", ".join(f"{lo * scale:.4g}-{hi * scale:.4g}" for lo, hi in items[:3])
            return shown + (f" and {len(items) - 3} more" if len(items) > 3 else "")

        parts = [
            f"unstable share {100 * self.share_change:+.2g} %",
            f"growth {self.growth_change:+.3g}/rev",
        ]
        if self.appearing:
            parts.append(f"{len(self.appearing)} band(s) appear ({runs(self.appearing)} {units})")
        if self.vanishing:
            parts.append(f"{len(self.vanishing)} vanish ({runs(self.vanishing)} {units})")
        if self.moved_cells:
            parts.append(f"bounds move by up to {self.moved_cells} grid cell(s)")
        verdict = "agree" if self.agrees else "differ"
        return f"{self.coarse} -> {self.fine} modes {verdict}: " + ", ".join(parts)

    def as_dict(self) -> dict:
        return {
            "coarse_modes": self.coarse,
            "fine_modes": self.fine,
            "speeds_compared": self.speeds_compared,
            "unstable_share_change": self.share_change,
            "appearing_rad_s": [list(r) for r in self.appearing],
            "vanishing_rad_s": [list(r) for r in self.vanishing],
            "bound_moved_cells": self.moved_cells,
            "growth_change_per_revolution": self.growth_change,
            "agrees": self.agrees,
        }


@dataclass(frozen=True)
class ModalConvergence:
    """The model sequence over a window and the model it chose."""

    speeds: np.ndarray  # the comparison grid (rad/s), or the speeds asked for
    resolution: float | None  # the grid's relative spacing (None: speeds asked for)
    models: tuple  # ModelVerdicts, in the order tried
    changes: tuple  # ModelChange between consecutive models
    chosen: ModelVerdicts  # the model the answer uses
    converged: bool
    tolerance: ConvergenceTolerance
    notes: tuple = field(default_factory=tuple)
    coef_harmonics_change: ModelChange | None = None  # the chosen model against twice its N1

    @property
    def modes(self) -> int:
        return self.chosen.modes

    @property
    def coef_harmonics(self) -> int:
        return self.chosen.coef_harmonics

    @property
    def finest(self) -> ModelVerdicts:
        return self.models[-1]

    def describe(self, units: str = "rad/s", scale: float = 1.0) -> str:
        """One paragraph: the sequence, what changed between the last two, the modes used."""
        sequence = ", ".join(f"{m.modes}" for m in self.models)
        if not self.speeds.size:
            head = f"modal convergence: models of {sequence} modes, no speeds to compare"
        elif self.resolution is None:
            head = f"modal convergence: models of {sequence} modes at the {self.speeds.size} speeds asked for"
        else:
            head = (
                f"modal convergence: models of {sequence} modes on {self.speeds.size} speeds "
                f"{self.speeds[0] * scale:.4g}-{self.speeds[-1] * scale:.4g} {units} "
                f"({100 * self.resolution:.2g} % apart)"
            )
        last = f"; {self.changes[-1].describe(units, scale)}" if self.changes else ""
        if self.converged:
            tail = (
                f"; converged: {self.modes} modes (N1 = {self.coef_harmonics}) agree with the next two models "
                f"({self.tolerance.describe()})"
            )
        else:
            tail = (
                f"; NOT converged within {self.finest.modes} modes: the answer uses {self.modes} (N1 = "
                f"{self.coef_harmonics}), and more modes may change it"
            )
        n1 = self.coef_harmonics_change
        if n1 is not None:
            tail += f"; N1 checked against twice as many harmonics: {'agree' if n1.agrees else 'differ, so N1 = '}" + (
                "" if n1.agrees else f"{self.coef_harmonics}"
            )
        notes = "".join(f"; {n}" for n in self.notes)
        return head + last + tail + notes

    def needs(self, lower: float, upper: float) -> int | None:
        """The fewest modes from which on every model's verdicts on [lower, upper] are the
        finest model's (None if no model reproduces them)."""
        inside = (self.speeds >= lower) & (self.speeds <= upper)
        target = self.finest.unstable[inside]
        need = None
        for model in reversed(self.models):
            ok = model.judged[inside]
            if not np.array_equal(model.unstable[inside][ok], target[ok]):
                break
            need = model.modes
        return need

    def as_dict(self) -> dict:
        return {
            "modes": self.modes,
            "coef_harmonics": self.coef_harmonics,
            "converged": self.converged,
            "resolution": self.resolution,
            "speeds_compared": int(self.speeds.size),
            "tolerance": self.tolerance.describe(),
            "models": [
                {
                    "modes": m.modes,
                    "coef_harmonics": m.coef_harmonics,
                    "unstable_share": m.unstable_share,
                    "peak_growth_per_revolution": m.peak(self.speeds)[1],
                    "peak_speed_rad_s": m.peak(self.speeds)[0],
                    "seconds": m.seconds,
                }
                for m in self.models
            ],
            "changes": [c.as_dict() for c in self.changes],
            "coef_harmonics_check": None
            if self.coef_harmonics_change is None
            else self.coef_harmonics_change.as_dict(),
            "notes": list(self.notes),
        }


def model_verdicts(periodic: PeriodicSystem, modes: int, n1: int, speeds, e=1.0, progress=None, damping_ratio=0.0):
    """Fixed-step verdicts of one model on ``speeds`` (see the module docstring), with the modal
    damping ratio ``damping_ratio`` of every mode (section 22)."""
    start = time.perf_counter()
    floquet = Floquet()
    judged = speeds >= floquet.min_speed(periodic, e)
    unstable = np.zeros(speeds.size, dtype=bool)
    growth = np.full(speeds.size, np.nan)
    if np.any(judged):
        mult = fixed_step_multipliers(
            floquet, periodic, speeds[judged], e, 1, progress=progress, damping_ratio=damping_ratio
        )
        modulus = np.max(np.abs(mult), axis=1)
        unstable[judged] = modulus > 1.0 + stability_tolerance(periodic)
        growth[judged] = np.log(modulus)
    return ModelVerdicts(modes, n1, judged, unstable, growth, time.perf_counter() - start)


def compare_models(coarse: ModelVerdicts, fine: ModelVerdicts, speeds, tolerance: ConvergenceTolerance) -> ModelChange:
    """The :class:`ModelChange` from ``coarse`` to ``fine`` where both judge."""
    both = coarse.judged & fine.judged
    a, b = coarse.unstable & both, fine.unstable & both
    differ = a != b
    shared = a & b
    appearing, vanishing, moved = [], [], 0
    for i, j in _runs(differ):
        at_bound = (i > 0 and shared[i - 1]) or (j + 1 < speeds.size and shared[j + 1])
        if at_bound and j - i + 1 <= tolerance.bound_cells:
            moved = max(moved, j - i + 1)
        elif b[i]:
            appearing.append((float(speeds[i]), float(speeds[j])))
        else:
            vanishing.append((float(speeds[i]), float(speeds[j])))
    count = int(np.sum(both))
    share = float(np.mean(b[both]) - np.mean(a[both])) if count else 0.0
    growth_change, growth_ok = _growth_change(coarse, fine, speeds, both, tolerance)
    agrees = bool(count) and abs(share) <= tolerance.measure and not appearing and not vanishing and growth_ok
    return ModelChange(
        coarse.modes, fine.modes, count, share, tuple(appearing), tuple(vanishing), moved, growth_change, agrees
    )


def _growth_change(coarse, fine, speeds, both, tolerance) -> tuple[float, bool]:
    """The change of the peak growth (or, ``tolerance.pointwise``, of the growth where it
    changes most) and whether it is within the tolerance."""
    if not np.any(both):
        return 0.0, True
    if tolerance.pointwise:
        g_coarse, g_fine = np.maximum(coarse.growth[both], 0.0), np.maximum(fine.growth[both], 0.0)
    else:
        g_coarse, g_fine = np.array([coarse.peak(speeds, both)[1]]), np.array([fine.peak(speeds, both)[1]])
    allowed = np.maximum(tolerance.growth_atol, tolerance.growth_rtol * np.maximum(g_coarse, g_fine))
    worst = int(np.argmax(np.abs(g_fine - g_coarse) - allowed))
    change = float(g_fine[worst] - g_coarse[worst])
    return change, bool(abs(change) <= allowed[worst])


def _runs(mask: np.ndarray):
    """(first, last) index of every run of True in ``mask``."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1, strict=True))


@dataclass(frozen=True)
class ModelFamily:
    """How each model of the sequence is built: the mechanism's reduced system and everything
    of the modal reduction but the number of modes (``model``'s N_FFT, derivative and research
    knobs; its own ``modes`` is replaced by each model's)."""

    system: object  # fem_core.assembly.ReducedSystem
    model: ModelSettings = field(default_factory=ModelSettings)
    coef_harmonics: int = COEF_HARMONICS  # the least N1 of a model

    @property
    def n_fft(self) -> int:
        return self.model.n_fft

    def build(self, modes: int, coef_harmonics: int | None = None):
        """(ModalModel, PeriodicSystem) of ``modes`` modes truncated after ``coef_harmonics``
        (default :attr:`coef_harmonics`)."""
        modal = self.model.with_modes(modes).build(self.system)
        n1 = min(coef_harmonics or self.coef_harmonics, self.n_fft // 2)
        return modal, PeriodicSystem.from_modal(modal, n1)


@dataclass(frozen=True)
class ConvergenceSettings:
    """The sequence of models (``first``, ``first + step``, ... up to ``max_modes``), the grid,
    the tolerance and the time budget of :func:`converge_modes`."""

    first: int = FIRST_MODES
    step: int = MODE_STEP
    max_modes: int = MAX_MODES
    resolution: float = RESOLUTION
    tolerance: ConvergenceTolerance = field(default_factory=ConvergenceTolerance)
    #: The sequence ends before a model whose estimated cost would take the estimated cost of the
    #: models so far beyond this (s, :func:`estimate_seconds` at the compiled kernel's rate): an
    #: estimate, not the clock, so that where the sequence ends, and so the answer, depends
    #: neither on the machine's load nor on whether numba is installed.
    budget_s: float = 120.0
    #: End the sequence after the first model that leaves some speed unjudged (its floor, section
    #: 9, is above it): for a caller that needs every speed judged by one model (a design map),
    #: finer models cannot be used, only compared.
    whole_window: bool = False
    #: The modal damping ratio of every mode of every model (section 22; a damped design map's).
    damping_ratio: float = 0.0


def converge_modes(family: ModelFamily, window=None, settings=None, e: float = 1.0, progress=None, speeds=None):
    """The model sequence over ``window`` (lo, hi rad/s; or at the given ``speeds``) and the
    model chosen (module docstring). Returns (:class:`ModalConvergence`, {modes:
    (ModalModel, PeriodicSystem)} of every model built). ``progress(label, total)`` returns an
    update callable for one model's speeds."""
    settings = settings or ConvergenceSettings()
    resolution = None if speeds is not None else settings.resolution
    if speeds is None:
        lo, hi = (float(v) for v in window)
        speeds = grid(lo, hi, settings.resolution)
    speeds = np.asarray(speeds, dtype=float)
    models, changes, notes, built = [], [], [], {}
    spent, converged = 0.0, False
    top = min(settings.max_modes, family.system.n)
    for modes in range(max(1, settings.first), top + 1, settings.step):
        try:
            modal, periodic = family.build(modes)
        except (ModeTrackingError, ResourceLimitError) as exc:
            if not models:
                raise
            notes.append(f"{modes} modes cannot be used ({exc}); the sequence ends at {models[-1].modes}")
            if isinstance(exc, ModeTrackingError):  # what it means, and what is left
                notes.append(
                    "a mode that is not 2 pi-periodic cannot enter the modal reduction, so more modes cannot be "
                    "checked this way; `fourbar growth --method floquet-nodal` integrates every nodal DOF "
                    "without it"
                )
            break
        estimate = estimate_seconds(periodic, speeds, e, kernel="numba")
        if models and spent + estimate > settings.budget_s:
            notes.append(
                f"{modes} modes would take about {estimate:.3g} s more, over the {settings.budget_s:g} s budget; "
                f"the sequence ends at {models[-1].modes}"
            )
            break
        update = progress(f"{modes} modes", int(speeds.size)) if progress is not None and speeds.size else None
        verdicts = model_verdicts(periodic, modes, periodic.n_harmonics, speeds, e, update, settings.damping_ratio)
        if models and not np.any(verdicts.judged):
            notes.append(f"{modes} modes resolve none of these speeds; the sequence ends at {models[-1].modes}")
            break
        spent += estimate
        models.append(verdicts)
        built[modes] = (modal, periodic)
        if len(models) > 1:
            changes.append(compare_models(models[-2], models[-1], speeds, settings.tolerance))
        if len(changes) >= 2 and changes[-1].agrees and changes[-2].agrees:
            converged = True
            break
        if settings.whole_window and not np.all(verdicts.judged):
            floor = float(np.min(speeds[verdicts.judged]))
            notes.append(f"{modes} modes judge only from {floor:.4g} rad/s; the sequence ends there")
            break
    if not converged and len(models) < 3 and not notes:
        notes.append(f"the linkage's model has only {family.system.n} DOF" if top < settings.max_modes else "")
    if converged:
        chosen = models[-3]
    else:  # the finest model tried that judges every speed (a finer one may start above the window)
        whole = [m for m in models if np.all(m.judged)]
        chosen = whole[-1] if whole else models[-1]
        if chosen is not models[-1]:
            notes.append(f"{chosen.modes} modes are the most that resolve every speed of the window")
    n1_change = None
    if converged and 2 * chosen.coef_harmonics <= family.n_fft // 2:
        chosen, n1_change = _check_coef_harmonics(family, chosen, built, speeds, settings, e, progress)
    result = ModalConvergence(
        speeds,
        resolution,
        tuple(models),
        tuple(changes),
        chosen,
        converged,
        settings.tolerance,
        tuple(n for n in notes if n),
        n1_change,
    )
    return result, built


def _check_coef_harmonics(family, chosen, built, speeds, settings, e, progress):
    """The chosen model against itself with twice the harmonics N1: the N1 it keeps (the finer
    one where they differ) and the change."""
    n1 = 2 * chosen.coef_harmonics
    modal, periodic = family.build(chosen.modes, n1)
    update = progress(f"{chosen.modes} modes, N1 = {n1}", int(speeds.size)) if progress is not None else None
    finer = model_verdicts(periodic, chosen.modes, n1, speeds, e, update, settings.damping_ratio)
    change = compare_models(chosen, finer, speeds, settings.tolerance)
    if change.agrees:
        return chosen, change
    built[chosen.modes] = (modal, periodic)
    return finer, change


def estimate_seconds(periodic: PeriodicSystem, speeds: np.ndarray, e: float = 1.0, kernel: str | None = None) -> float:
    """About how long fixed-step Floquet takes at ``speeds`` on this machine (the measured cost
    per Magnus step at 10 modes, :data:`STEP_SECONDS_10_MODES`, scaled by (n / 10)^3), with the
    ``kernel`` in use (default: the one that runs; the numpy one is 2.5 times slower)."""
    floquet = Floquet()
    judged = speeds[speeds >= floquet.min_speed(periodic, e)]
    if not judged.size:
        return 0.0
    per_step = STEP_SECONDS_10_MODES * (periodic.n / 10.0) ** 3 * (1.0 if (kernel or kernel_name()) == "numba" else 2.5)
    return per_step * float(np.sum(floquet.steps(periodic, judged, e)))
