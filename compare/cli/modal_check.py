"""Which modal model a command answers with (docs/formulation.md section 12.2).

By default the number of modes is chosen by convergence over the question asked (the window of
``critical-speeds``, the speeds of ``growth``): models of 2, 4, 6, ... modes until three in a row
agree. ``--modes M`` answers with M modes and still runs the sequence from M to say where more
modes change the verdicts and how many each change needs; ``--paper`` is the paper's setting
(2 modes, N1 = 16, N_FFT 1024), checked the same way. ``--check-modes N`` caps the sequence at N
modes (0: no sequence; only with ``--modes`` or ``--paper``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fem_core.elements import DEFAULT_ELEMENT
from fem_core.errors import FourbarInputError
from fem_core.settings import PAPER, ModelSettings
from fem_core.stability.modal_convergence import (
    FIRST_MODES,
    MAX_MODES,
    ConvergenceSettings,
    ConvergenceTolerance,
    ModalConvergence,
    ModelFamily,
    converge_modes,
)

from .args import checked, given, model_settings, refuse_unused
from .output import Progress, note

#: The paper's setting (Yu & Cleghorn 2002: 2 modes, N1 = 16, N_FFT 1024).
PAPER_MODES, PAPER_COEF_HARMONICS, PAPER_NFFT = PAPER.modes, PAPER.coef_harmonics, PAPER.model.n_fft
#: N1 where --modes is given without --coef-harmonics: the converged sequence's.
DEFAULT_COEF_HARMONICS = 64
#: Time budget of the model sequence without --max-seconds (s).
DEFAULT_BUDGET_S = 120.0


@dataclass(frozen=True)
class ModelChoice:
    """The modal model a command answers with, and how it was chosen."""

    kind: str  # "converged", "given" (--modes) or "paper" (--paper)
    modes: int
    coef_harmonics: int
    convergence: ModalConvergence | None = None  # the sequence that chose it ("converged")
    modal: object = None  # its ModalModel where the sequence built it (reused)
    periodic: object = None  # its PeriodicSystem likewise
    built: dict | None = None  # {modes: (ModalModel, PeriodicSystem)} of every model the sequence built

    def describe(self, harmonics: str = "N1 =") -> str:
        """One line; ``harmonics`` names the coefficient harmonics as the command does."""
        what = {
            "converged": "chosen by modal convergence",
            "given": "as given by --modes",
            "paper": "the paper's setting, --paper",
        }[self.kind]
        return f"model: {self.modes} modes, {harmonics} {self.coef_harmonics} ({what})"


def add_model_choice(p, coefficients: str | None = None) -> None:
    """--paper and --check-modes; ``coefficients``: what --paper does to the coefficient series
    where that is not the paper's N1 (the forced response keeps 2H)."""
    n1 = coefficients or f"N1 = {PAPER_COEF_HARMONICS}"
    p.add_argument(
        "--paper",
        action="store_true",
        help=f"the paper's setting: {PAPER_MODES} modes, {n1}, N_FFT {PAPER_NFFT} "
        "(default: the number of modes chosen by convergence)",
    )
    p.add_argument(
        "--check-modes",
        type=checked("check-modes", int, 0),
        default=MAX_MODES,
        metavar="N",
        help=f"the largest model the convergence tries (default {MAX_MODES}); 0: none (with --modes or --paper: "
        "no check of whether more modes change the verdicts)",
    )


def settle_paper_options(args) -> None:
    """--paper sets --modes, --coef-harmonics and --nfft: refuse them beside it."""
    if not getattr(args, "paper", False):
        return
    refuse_unused(
        args,
        ["--modes", "--coef-harmonics", "--nfft"],
        "with --paper (it sets the paper's 2 modes, N1 = 16, N_FFT 1024)",
    )
    args.modes, args.coef_harmonics, args.nfft = PAPER_MODES, PAPER_COEF_HARMONICS, PAPER_NFFT


def family_of(args, system) -> ModelFamily:
    # every model of the family replaces the modes: the options' N_FFT, derivative and knobs count
    return ModelFamily(system, model_settings(args, modes=FIRST_MODES))


def sequence_settings(args, first: int = FIRST_MODES, pointwise: bool = False) -> ConvergenceSettings:
    tolerance = ConvergenceTolerance(pointwise=pointwise, bound_cells=0 if pointwise else 2)
    return ConvergenceSettings(
        first=first,
        max_modes=max(first, args.check_modes or MAX_MODES),
        tolerance=tolerance,
        budget_s=given(args, "max_seconds", DEFAULT_BUDGET_S),
    )


def run_sequence(args, system, label: str, first: int, window=None, speeds=None, pointwise=False):
    """The model sequence from ``first`` modes over ``window`` (or at ``speeds``), with
    progress bars: (ModalConvergence, models built)."""
    with Progress(f"{label}: modal convergence") as bar:
        return converge_modes(
            family_of(args, system),
            window,
            sequence_settings(args, first, pointwise),
            progress=lambda _what, total: bar.start(total),
            speeds=speeds,
        )


def choose_model(args, system, label: str, window=None, speeds=None, pointwise=False) -> ModelChoice:
    """The model of the command line: --paper, --modes, or converged over ``window`` / at
    ``speeds``. Sets ``args.modes`` and ``args.coef_harmonics`` to the choice."""
    settle_paper_options(args)
    if args.paper:
        return ModelChoice("paper", args.modes, args.coef_harmonics)
    if args.modes is not None:
        args.coef_harmonics = given(args, "coef_harmonics", DEFAULT_COEF_HARMONICS)
        return ModelChoice("given", args.modes, args.coef_harmonics)
    if not args.check_modes:
        raise FourbarInputError("check-modes = 0: without --modes or --paper the modes are chosen by convergence")
    convergence, built = run_sequence(args, system, label, FIRST_MODES, window, speeds, pointwise)
    modal, periodic = built[convergence.modes]
    args.modes = convergence.modes
    if given(args, "coef_harmonics", None) is None:
        args.coef_harmonics = convergence.coef_harmonics
    else:
        periodic = None  # another N1 than the sequence's: built again
    return ModelChoice("converged", args.modes, args.coef_harmonics, convergence, modal, periodic, built)


def wanted(args, choice: ModelChoice) -> bool:
    """Is the check of a given model against more modes wanted?"""
    return choice.kind != "converged" and args.check_modes > args.modes


def critical_speeds_check(args, system, analysis, choice: ModelChoice, label: str):
    """The check of a given (--modes / --paper) critical-speeds analysis against the model
    sequence from its modes over its window (None: not wanted)."""
    from fem_core.stability.convergence import analysed_window, modal_check

    if not wanted(args, choice):
        return None
    lo, hi = analysed_window(analysis)
    if not hi > lo:
        return None
    convergence, _ = run_sequence(args, system, label, args.modes, (lo, hi))
    return modal_check(analysis, convergence)


def growth_check(args, system, speeds, result, choice: ModelChoice) -> dict | None:
    """Where a given (--modes / --paper) model's growth at ``speeds`` differs from the model
    sequence's choice (verdicts, or growth beyond its tolerance); None where not wanted."""
    if not wanted(args, choice):
        return None
    if args.damping or args.damping_ratio:
        return {"checked": False, "notes": ["not checked with damping (the sequence is undamped)"]}
    convergence, _ = run_sequence(args, system, "growth", args.modes, speeds=speeds, pointwise=True)
    if convergence.finest.modes <= args.modes:  # the next model could not be built or was over budget
        notes = [*convergence.notes, f"no model with more than {args.modes} modes could be compared"]
        note(f"warning: whether more than {args.modes} modes change these growth rates is not known")
        return {"checked": False, "holds": None, "notes": notes, "modal_convergence": convergence.as_dict()}
    ref = convergence.chosen
    tol = convergence.tolerance
    ours = np.maximum(result.growth_per_revolution, 0.0)
    theirs = np.maximum(ref.growth, 0.0)
    moved = np.abs(theirs - ours) > np.maximum(tol.growth_atol, tol.growth_rtol * np.maximum(ours, theirs))
    changed = ref.judged & ((ref.unstable != ~result.stable) | moved)
    notes = list(convergence.notes)
    if not np.all(ref.judged):
        notes.append(f"speeds below the {ref.modes}-mode model's lowest resolved speed are not checked")
    return {
        "checked": bool(np.any(ref.judged)),
        "check_modes": ref.modes,
        "check_coef_harmonics": ref.coef_harmonics,
        "converged": convergence.converged,
        "growth_per_revolution": [float(g) if k else None for g, k in zip(ref.growth, ref.judged, strict=True)],
        "stable": [bool(not u) if k else None for u, k in zip(ref.unstable, ref.judged, strict=True)],
        "changed_speeds_rad_s": [float(w) for w in speeds[changed]],
        "holds": not bool(np.any(changed)),
        "notes": notes,
        "modal_convergence": convergence.as_dict(),
    }


def print_growth_check(args, check: dict | None, speeds, scale: float) -> None:
    """The check's sentence under the growth table (and a note on stderr where verdicts change)."""
    if check is None:
        return
    notes = "".join(f"; {n}" for n in check["notes"])
    if not check["checked"]:
        print(f"modal check: not done{notes}")
        return
    head = f"modal check: {check['check_modes']} modes (N1 = {check['check_coef_harmonics']}) at the same speeds{notes}"
    if check["holds"]:
        print(f"{head}: every verdict and growth rate holds (within the convergence tolerance)")
        return
    index = {float(w): i for i, w in enumerate(speeds)}
    parts = []
    for w in check["changed_speeds_rad_s"]:
        i = index[w]
        g, s = check["growth_per_revolution"][i], check["stable"][i]
        parts.append(f"{w * scale:.4g}: {'stable' if s else f'growth {g:.3g}/rev'}")
    print(
        f"{head}: {len(parts)} speed(s) change with more modes ({args.units}): {', '.join(parts)}; "
        f"leave out --modes (converged) or use --modes {check['check_modes']}"
    )
    note(f"warning: {args.modes} modes are not enough at {len(parts)} of these speeds (see 'modal check')")


def print_convergence(choice: ModelChoice, units: str, scale: float) -> None:
    """The model line and, for a converged choice, the sequence (a note where it did not converge)."""
    print(choice.describe())
    if choice.convergence is not None:
        print(choice.convergence.describe(units, scale))
        if not choice.convergence.converged:
            note(f"warning: the modes did not converge (see 'modal convergence'); {choice.modes} modes used")


def model_json(choice: ModelChoice | None) -> dict:
    if choice is None:
        return {}
    return {
        "model": {"modes": choice.modes, "coef_harmonics": choice.coef_harmonics, "chosen": choice.kind},
        "modal_convergence": None if choice.convergence is None else choice.convergence.as_dict(),
    }


def map_model(args, mech, vary, speeds):
    """The model of a design map: --paper, --modes, or the most modes the model sequence chooses at
    the sampled designs (:func:`fem_core.design.converge_map_modes`) on the map's speeds. Returns
    (ModelChoice, MapModel or None where no sequence ran); sets ``args.modes``."""
    from fem_core.design import converge_map_modes

    settle_paper_options(args)
    choice = None
    if args.paper:
        choice = ModelChoice("paper", args.modes, args.coef_harmonics)
    elif args.modes is not None:
        choice = ModelChoice("given", args.modes, DEFAULT_COEF_HARMONICS)
    elif not args.check_modes:
        raise FourbarInputError("check-modes = 0: without --modes or --paper the modes are chosen by convergence")
    if choice is not None and not wanted(args, choice):
        return choice, None
    first = FIRST_MODES if choice is None else choice.modes
    with Progress("design map: modal convergence") as bar:
        result = converge_map_modes(
            mech,
            vary,
            speeds,
            sequence_settings(args, first),
            ModelSettings(n_fft=args.nfft),
            args.damping_ratio or 0.0,
            progress=lambda _what, total: bar.start(total),
            element=given(args, "element", DEFAULT_ELEMENT),
        )
    choice = choice or ModelChoice("converged", result.modes, result.coef_harmonics)
    args.modes = choice.modes
    return choice, result


def print_map_model(choice: ModelChoice, result, units: str, scale: float, text: bool = True) -> None:
    """The map's model line, each sampled design's sequence (``text``), and a warning on stderr
    where the map's model is not converged or (``--modes`` / ``--paper``) has fewer modes than a
    design needs."""
    if text:
        print(choice.describe())
    if result is None:
        return
    for d in result.designs if text else ():
        line = f"not analysed: {d.error}" if d.convergence is None else d.convergence.describe(units, scale)
        extra = d.note(scale, units)
        print(f"  at {d.label()}: {line}" + (f"; {extra}" if extra else ""))
    done = [d for d in result.designs if d.convergence is not None]
    short = [d for d in done if d.convergence.modes > choice.modes]
    if choice.kind != "converged" and short:
        worst = max(short, key=lambda d: d.convergence.modes)
        note(
            f"warning: {choice.modes} modes are not enough for this map: at {worst.label()} the verdicts need "
            f"{worst.convergence.modes} (leave out --modes and --paper for the converged model)"
        )
    elif choice.kind == "converged" and not result.converged:
        note(
            f"warning: the map's {choice.modes} modes are not converged at every sampled design (see 'at ...' "
            "above: more modes change verdicts, or resolve only higher speeds)"
        )
