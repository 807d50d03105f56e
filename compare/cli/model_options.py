"""fem_core's model options shared by the commands (mesh, element, modal reduction, research
knobs), the Exudyn run options, and the option sets one method refuses of another."""

from __future__ import annotations

from pathlib import Path

from fem_core.eigen import MIN_NFFT
from fem_core.errors import FourbarInputError

from .args import add_beam, add_executor, add_model, checked, model_settings
from .caveats import resolution_warning

#: Options of the Exudyn growth runs, refused by fem_core's methods.
EXUDYN_ONLY = ["--results", "--revolutions", "--workers", "--scheduler", "--elements-per-link", "--beam"]
#: Options of the modal reduction, refused by the nodal route.
MODAL_ONLY = ["--modes", "--nfft", "--coef-harmonics", "--derivative", "--check-modes", "--paper"]
#: ... and fem_core's, refused by --method exudyn (its model is the ANCF mesh).
FEM_CORE_ONLY = [
    "--mesh",
    "--element",
    "--modes",
    "--nfft",
    "--coef-harmonics",
    "--derivative",
    "--axial-force-scale",
    "--force-analysis-scale",
    "--max-seconds",
    "--check-modes",
    "--paper",
]


def add_stability_model(
    p, modes: int | None = 2, modes_help: str = "modal coordinates (the paper: 2)", coef_harmonics=True
):
    """fem_core's model options: mesh, element, the modal reduction (``modes`` by default; None:
    chosen by convergence, with ``--paper``) and, with ``coef_harmonics``, N1 (a command that
    sets it itself leaves it out)."""
    add_model(p)
    if modes is None:
        modes_help = "modal coordinates (default: chosen by modal convergence; the paper: 2)"
    p.add_argument("--modes", type=checked("modes", int, 1), default=modes, help=modes_help)
    p.add_argument("--nfft", type=checked("nfft", int, MIN_NFFT), default=1024, help="crank angles of the eigen sweep")
    if coef_harmonics:
        p.add_argument(
            "--coef-harmonics",
            type=checked("coef-harmonics", int, 1),
            default=16 if modes is not None else None,
            help="N1, harmonics kept in Lambda, C, P (the paper: 16"
            + ("; default: the convergence's, 64 with --modes)" if modes is None else ")"),
        )
    p.add_argument(
        "--derivative", choices=("five-point", "spectral"), default="five-point", help="phi2-derivatives of the modes"
    )
    p.add_argument(
        "--axial-force-scale",
        type=checked("axial-force-scale", float),
        default=1.0,
        metavar="S",
        help="research knob: scale the rigid-body axial force N(x) by S (1 = the physics)",
    )
    p.add_argument(
        "--force-analysis-scale",
        type=checked("force-analysis-scale", float, 0.0),
        default=1.0,
        metavar="S",
        help="research knob: scale only the force analysis' parts of N(x), the joint force P_o and the "
        "axial-acceleration term, by S; centrifugal, mass and gyroscopic terms unchanged (1 = the physics; "
        "`fourbar paper-fit` fits S to the paper's Table 7)",
    )


def add_exudyn_options(p, revolutions: int, multipliers: bool = False) -> None:
    p.add_argument(
        "--elements-per-link",
        type=checked("elements-per-link", int, 1),
        help="beam elements per flexible link (Exudyn only; default 8)",
    )
    add_beam(p)
    p.add_argument(
        "--revolutions",
        type=checked("revolutions", int, 1),
        help=f"measured crank revolutions per Exudyn run (Exudyn only; default {revolutions}, stable speeds "
        "extend to 40"
        + ("; exudyn-multipliers: its Krylov revolutions, default 2, extending to 5)" if multipliers else ")"),
    )
    add_executor(p)
    p.add_argument(
        "--results",
        type=Path,
        metavar="FILE.jsonl",
        help="Exudyn only: append each speed's result as it finishes; a rerun reuses the records whose "
        "mechanism and settings are identical",
    )


def modal_of(args, system):
    """The modal model of the command line's settings (:func:`~compare.cli.args.model_settings`)."""
    return model_settings(args).build(system)


def modal_from_args(args, system):
    """:func:`modal_of`, with the warning where its coefficients are not resolved
    (docs/formulation.md section 7.1)."""
    modal = modal_of(args, system)
    resolution_warning(modal, args.coef_harmonics)
    return modal


def knobs_text(axial_force_scale: float, force_analysis_scale) -> str:
    """The research knobs that are not at the physics, for the summary line ('' when none);
    ``force_analysis_scale`` a number or the model's pair (S_P, S_a), one number where they agree."""
    scales = tuple(force_analysis_scale) if isinstance(force_analysis_scale, tuple | list) else (force_analysis_scale,)
    knobs = [f"axial-force scale {axial_force_scale:g}"] if axial_force_scale != 1.0 else []
    if any(v != 1.0 for v in scales):
        knobs.append(f"force-analysis scale {'/'.join(f'{v:g}' for v in dict.fromkeys(scales))}")
    return f"; research knobs (not the physics): {', '.join(knobs)}" if knobs else ""


def check_coefficient_resolution(args, default_coef_harmonics: int) -> None:
    """Before anything is computed: N1 <= N_FFT / 2, since N_FFT crank angles resolve harmonics
    up to N_FFT / 2 (docs/formulation.md section 7.1); the error names both options. With
    ``--modes`` and no ``--coef-harmonics`` N1 is ``default_coef_harmonics``; the model sequence
    (no ``--modes``) caps its own N1 at N_FFT / 2 and says so in its output."""
    nfft, n1 = getattr(args, "nfft", None), getattr(args, "coef_harmonics", None)
    if nfft is None or not hasattr(args, "coef_harmonics") or getattr(args, "paper", False):
        return  # a command without N1 (sweep), or the paper's setting
    default = n1 is None
    if default:
        if getattr(args, "modes", None) is None:
            return
        n1 = default_coef_harmonics
    if n1 > nfft // 2:
        written = "--coef-harmonics" in getattr(args, "given_options", set())
        which = " (the default with --modes)" if default else "" if written else " (the default)"
        raise FourbarInputError(
            f"coef-harmonics = {n1}{which}: must be at most nfft / 2 = {nfft // 2} ({nfft} crank angles resolve "
            f"harmonics up to {nfft // 2}); give --coef-harmonics {nfft // 2} or less, or --nfft {2 * n1} or more"
        )
