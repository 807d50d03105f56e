"""``fourbar response``: the forced steady-state response of every flexible link against crank
speed (peak deflection and bending stress, where and when, against the yield strength), with the
Floquet verdict on that periodic solution, optionally next to the full Exudyn model
(:mod:`fem_core.response`; docs/formulation.md section 23)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .args import (
    UNITS,
    add_case,
    add_command,
    add_figure_format,
    add_json_csv,
    add_max_seconds,
    add_speeds,
    add_units,
    checked,
    figure_formats,
    given,
    model_inputs,
    model_settings,
    refuse_unused,
    results_file,
    sampled_speeds,
    writable_dir,
    writable_file,
)
from .modal_check import ModelChoice, add_model_choice, choose_model, model_json, run_sequence, wanted
from .model_options import knobs_text
from .output import note, print_json, print_table, write_csv

#: Options of the Exudyn cross-check, refused without --exudyn.
EXUDYN_ONLY = ["--elements-per-link", "--beam", "--revolutions", "--workers", "--scheduler", "--results"]
#: Share of the top quarter of the harmonics above which the harmonic balance is reported as not
#: converged at a speed.
TRUNCATION_WARNING = 1e-2
#: The linear theory's small-deflection limit used across the project (peak over link length).
SMALL_DEFLECTION = 0.01

ASSUMPTIONS = (
    "deflection: distance from the chord through the link's deformed ends (the full Exudyn model's measure); "
    "stress: bending only, E (h/2) |v''| (the rigid-body axial stress N/A is not included); stress ratio: peak "
    "bending stress over the link's yield_strength, none (null) where the link's TOML gives none (nothing is "
    "assumed); x: from the link's reference end (crank O12, coupler O23, rocker O41)"
)


def register(sub) -> None:
    from .model_options import add_exudyn_options, add_stability_model

    p = add_command(
        sub,
        "response",
        "forced steady-state response: peak deflection and bending stress of each flexible link per speed",
        [
            "fourbar response case1 --speed-range 5:30:6",
            "fourbar response steel-crank-rocker --speed-range 5:600:200 --out results/steel-crank-rocker",
            "fourbar response my.toml --speeds 100 200 --damping 1e-4 --json",
            "fourbar response case1 --speeds 5 12.5 20 --damping 2e-4 --exudyn",
        ],
        exit_status="0 done, 1 some Exudyn run failed (--exudyn; reported per speed), 2 bad input, 130 interrupted",
    )
    add_case(p)
    add_speeds(p, default_count=50)
    add_units(p)
    add_stability_model(
        p,
        modes=None,
        modes_help="modal coordinates (the modes above: quasi-static correction; default: chosen by modal "
        "convergence of the verdicts and the peaks; the paper: 2)",
        coef_harmonics=False,
    )
    add_model_choice(p, "the coefficients kept to 2H as always in the response")
    add_max_seconds(
        p,
        "time budget of the model sequence (s; default 120)",
    )
    p.add_argument(
        "--harmonics",
        type=checked("harmonics", int, 1),
        default=32,  # fem_core.response.DEFAULT_HARMONICS (not imported: the parser stays light)
        help="H, harmonics of the periodic response (the coefficients keep 2H)",
    )
    p.add_argument(
        "--damping",
        type=checked("damping", float, 0.0),
        default=0.0,
        metavar="BETA",
        help="stiffness-proportional material damping D = BETA K, seconds (also in the Exudyn runs)",
    )
    p.add_argument("--out", type=Path, metavar="DIR", help="write response.png and response.csv to this folder")
    add_figure_format(p)
    p.add_argument(
        "--exudyn",
        action="store_true",
        help="also run the full (nonlinear) Exudyn model at the speeds and compare each link's peak deflection",
    )
    add_exudyn_options(p, revolutions=8)
    add_json_csv(p)
    p.set_defaults(func=cmd_response)


def cmd_response(args) -> int:
    from fem_core.response import ViscousDamping, check_harmonics, forced_response, response_model
    from fem_core.response_convergence import judge_with_fewer_modes_below

    from .caveats import warn_where_doubtful

    if not args.exudyn:
        refuse_unused(args, EXUDYN_ONLY, "without --exudyn (options of the full model's runs)")
    mech, system = model_inputs(args)
    writable_file(args.csv, "csv")
    out_dir = writable_dir(args.out) if args.out is not None else None
    formats = figure_formats(args)
    if args.exudyn:
        results_file(args.results)
    speeds = sampled_speeds(args, default_count=50)
    check_harmonics(args.harmonics, 1024 if args.paper else args.nfft)  # before the model sequence
    choice, peaks = _model_choice(args, system, speeds)
    model = response_model(system, model_settings(args, choice.modes), args.harmonics, modal=choice.modal)
    damping = ViscousDamping.stiffness_proportional(model.modal, args.damping) if args.damping else None
    response = forced_response(model, speeds, damping)
    judged = judge_with_fewer_modes_below(
        model,
        speeds,
        args.damping or 0.0,
        lambda m: response_model(system, model_settings(args, m), args.harmonics),
    )
    stability = judged.stability
    comparison = _exudyn_comparison(args, mech, system, model, response, damping) if args.exudyn else None
    u, tag = UNITS[args.units], args.units.replace("/", "_")
    rows = _rows(response, stability, u, tag)
    write_csv(args.csv, rows)
    files = {}
    if out_dir is not None:
        from compare import plots

        files["csv"] = str(write_csv(out_dir / "response.csv", rows))
        png = plots.forced_response(
            response, stability, out_dir / "response.png", f"{mech.name}: forced response", args.units, formats
        )
        files["figure_png"] = str(png)
        files["figures"] = [str(f) for f in formats.paths(png)]
    failed = comparison is not None and any(c.status != "ok" for c in comparison)
    if args.json:
        out = _json(mech, response, stability, comparison, files)
        out["stability"]["modes"] = list(judged.modes)  # per speed, the model its verdict came from
        print_json({**out, **_model_json(choice, peaks)})
    else:
        _print(system, response, stability, rows, comparison, args.units, files)
        _print_model(choice, peaks, args.units)
    _warn_model(choice, peaks)
    _warn(response, stability, speeds, args.units)
    warn_where_doubtful(mech, speeds, args.units, [getattr(args, "results", None)])
    return 1 if failed else 0


def _model_choice(args, system, speeds) -> tuple[ModelChoice, object]:
    """The response's model: --paper, --modes, or converged (the stability sequence at the speeds,
    pointwise, then the most modes the peaks need among its models: fem_core.response_convergence);
    with --modes / --paper the same sequence from its modes checks it. Returns (ModelChoice,
    PeakConvergence or None)."""
    from fem_core.response_convergence import converge_peaks

    from .modal_check import family_of, sequence_settings

    choice = choose_model(args, system, "response", speeds=speeds, pointwise=True)
    convergence, built = choice.convergence, choice.built
    if choice.kind != "converged":
        if not wanted(args, choice):
            return choice, None
        convergence, built = run_sequence(args, system, "response", args.modes, speeds=speeds, pointwise=True)
    settings = sequence_settings(args, choice.modes)
    peaks = converge_peaks(family_of(args, system), built, choice.modes, speeds, args.harmonics, args.damping, settings)
    if choice.kind != "converged":
        return ModelChoice(choice.kind, choice.modes, 2 * args.harmonics, convergence), peaks
    args.modes = max(choice.modes, peaks.chosen)
    return ModelChoice("converged", args.modes, 2 * args.harmonics, convergence, built[args.modes][0]), peaks


def _model_json(choice: ModelChoice, peaks) -> dict:
    return {**model_json(choice), "peak_convergence": None if peaks is None else peaks.as_dict()}


def _print_model(choice: ModelChoice, peaks, units: str) -> None:
    print(choice.describe(harmonics="coefficients to"))
    if choice.convergence is not None:
        print(choice.convergence.describe(units, UNITS[units]))
    if peaks is not None:
        print(peaks.describe())


def _warn_model(choice: ModelChoice, peaks) -> None:
    """A warning where more modes change the verdicts or the peaks of the model used."""
    if choice.convergence is None:
        return
    if choice.kind == "converged":
        if not choice.convergence.converged:
            note(f"warning: the modes did not converge (see 'modal convergence'); {choice.modes} modes used")
        return
    need = max(choice.convergence.modes, peaks.chosen)
    if need > choice.modes:
        note(
            f"warning: {choice.modes} modes are not enough at these speeds: the verdicts or the peaks need {need} "
            "(see 'modal convergence'; leave out --modes and --paper for the converged model)"
        )


def _exudyn_comparison(args, mech, system, model, response, damping):
    """The full model at the same speeds (per-link peaks at its nodes, 512 samples per
    revolution) against fem_core's response measured at those nodes."""
    from compare.crosscheck import FORCED_RUN, exudyn_nodes, forced_comparison
    from fem_core.response import forced_response, response_model

    from .exudyn import exudyn_sweep

    elements = given(args, "elements_per_link", 8)
    nodes = response_model(
        system,
        modal=model.modal,
        harmonics=model.harmonics,
        sample_points=exudyn_nodes(mech, elements, given(args, "beam", "ancf")),
    )
    at_nodes = forced_response(nodes, response.speeds, damping)
    records, _ = exudyn_sweep(
        args,
        mech,
        response.speeds,
        False,
        f"{mech.name} Exudyn full model",
        **FORCED_RUN,
    )
    for r in records:
        if r.status != "ok":
            note(f"failed at {r.speed_rad_s:.6g} rad/s: {r.status}")
    return forced_comparison(response, at_nodes, records)


def _rows(response, stability, u: float, tag: str) -> list[dict]:
    rows = []
    for i, w in enumerate(response.speeds):
        for name, pk in response.links.items():
            ratio = pk.stress_ratio
            rows.append(
                {
                    f"speed_{tag}": float(w * u),
                    "link": name,
                    "peak_deflection_mm": 1e3 * float(pk.deflection[i]),
                    "deflection_x_mm": 1e3 * float(pk.deflection_x[i]),
                    "deflection_phi2_deg": math.degrees(float(pk.deflection_phi2[i])),
                    "deflection_percent_of_length": 100.0 * float(pk.deflection_ratio[i]),
                    "peak_stress_mpa": 1e-6 * float(pk.stress[i]),
                    "stress_x_mm": 1e3 * float(pk.stress_x[i]),
                    "stress_phi2_deg": math.degrees(float(pk.stress_phi2[i])),
                    "stress_ratio": None if ratio is None else float(ratio[i]),
                    "solution": stability.verdicts[i],
                    "max_multiplier": float(stability.max_multiplier[i]),
                }
            )
    return rows


def _json(mech, response, stability, comparison, files) -> dict:
    links = {}
    for name, pk in response.links.items():
        ratio = pk.stress_ratio
        links[name] = {
            "length_m": pk.length,
            "yield_strength_pa": pk.yield_strength,
            "peak_deflection_m": pk.deflection.tolist(),
            "peak_deflection_x_m": pk.deflection_x.tolist(),
            "peak_deflection_phi2_deg": np.degrees(pk.deflection_phi2).tolist(),
            "peak_deflection_ratio": pk.deflection_ratio.tolist(),
            "peak_stress_pa": pk.stress.tolist(),
            "peak_stress_x_m": pk.stress_x.tolist(),
            "peak_stress_phi2_deg": np.degrees(pk.stress_phi2).tolist(),
            "stress_ratio": None if ratio is None else ratio.tolist(),
        }
    out = {
        "case": mech.name,
        "settings": {**response.settings.as_dict(), "damping": response.damping},
        "assumptions": ASSUMPTIONS,
        "speeds_rad_s": response.speeds.tolist(),
        "links": links,
        "stability": {
            "verdict": list(stability.verdicts),
            "max_multiplier": stability.max_multiplier.tolist(),
            "checked": _checked(stability),
        },
        "harmonic_truncation": response.truncation.tolist(),
    }
    if comparison is not None:
        out["exudyn"] = [c.as_dict() for c in comparison]
    if files:
        out["files"] = files
    return out


def _checked(stability) -> str:
    text = (
        "the periodic solution's stability: Floquet multipliers of the same equations at each speed (one "
        "integration with the first-guess step count, as the Floquet scan); unstable where max|mu| > 1 + "
        f"{stability.tolerance:.0e} ({_why_tolerance(stability.tolerance)}): the solution exists there but small "
        "disturbances about it grow"
    )
    return text + (f"; {stability.reason}" if stability.reason else "")


def _why_tolerance(tolerance: float) -> str:
    from fem_core.stability.results import STABILITY_TOLERANCE

    if tolerance == STABILITY_TOLERANCE:
        return "undamped: the multipliers of these Lagrangian equations stay on the unit circle to round-off"
    return "with damping or a non-Lagrangian model the margin is looser, as in every Floquet verdict of fem_core"


def _print(system, response, stability, rows, comparison, units, files) -> None:
    print(_header(system, response))
    print(ASSUMPTIONS)
    print(_checked(stability))
    tag = units.replace("/", "_")
    print_table(
        [
            (f"speed_{tag}", ".4f", 12),
            ("link", "s", 8),
            ("peak_deflection_mm", ".4g", 18),
            ("deflection_x_mm", ".1f", 15),
            ("deflection_phi2_deg", ".1f", 19),
            ("deflection_percent_of_length", ".3g", 12),
            ("peak_stress_mpa", ".4g", 15),
            ("stress_x_mm", ".1f", 11),
            ("stress_phi2_deg", ".1f", 15),
            ("stress_ratio", ".3g", 12),
            ("solution", "s", 10),
        ],
        rows,
    )
    if comparison is not None:
        print("\nagainst the full (nonlinear) Exudyn model, peak deflection from the chord at its nodes (mm):")
        print_table(
            [
                (f"speed_{tag}", ".4f", 12),
                ("link", "s", 8),
                ("fem_core", ".5g", 10),
                ("fem_core_at_nodes", ".5g", 17),
                ("exudyn", ".5g", 10),
                ("difference_percent", "+.2f", 18),
                ("exudyn_percent_of_length", ".3g", 24),
                ("status", "s", 8),
            ],
            [
                {
                    f"speed_{tag}": c.speed * UNITS[units],
                    "link": c.link,
                    "fem_core": 1e3 * c.fem_core,
                    "fem_core_at_nodes": 1e3 * c.fem_core_at_nodes,
                    "exudyn": 1e3 * c.exudyn,
                    "difference_percent": 100.0 * c.difference,
                    "exudyn_percent_of_length": 100.0 * c.deflection_ratio,
                    "status": c.status if c.status == "ok" else "failed",
                }
                for c in comparison
            ],
        )
    if files:
        print(f"wrote {', '.join([files['csv'], *files['figures']])}")


def _header(system, response) -> str:
    """The model the response was computed with, its research knobs where they are not 1."""
    s, model = response.settings, response.settings.model
    knobs = knobs_text(model.axial_force_scale, model.force_analysis_scale)
    return (
        f"{system.describe()}; {s.modes} modes (the modes above: quasi-static correction), H = {s.harmonics} "
        f"harmonics, coefficients to {s.coef_harmonics}, N_FFT {model.n_fft}, {model.derivative} "
        f"derivative; damping: {response.damping}{knobs}"
    )


def _warn(response, stability, speeds, units: str) -> None:
    u = UNITS[units]
    bad = np.nonzero(response.truncation > TRUNCATION_WARNING)[0]
    if bad.size:
        worst = int(bad[np.argmax(response.truncation[bad])])
        note(
            f"warning: the harmonic balance is not converged at {bad.size} speed(s) (the top quarter of the "
            f"harmonics carries {100 * response.truncation[worst]:.2g} % of the response at "
            f"{speeds[worst] * u:.4g} {units}): raise --harmonics, or add damping (--damping) where high-order "
            "forced resonances of the undamped theory dominate"
        )
    for name, pk in response.links.items():
        large = np.nonzero(pk.deflection_ratio > SMALL_DEFLECTION)[0]
        if large.size:
            note(
                f"warning: at {large.size} speed(s) the {name} deflects by more than {100 * SMALL_DEFLECTION:g} % of "
                f"its length (the lowest: {speeds[large].min() * u:.4g} {units}): beyond the small-deflection theory "
                "(see --exudyn)"
            )
    unstable = np.nonzero(stability.unstable)[0]
    if unstable.size:
        note(
            f"note: at {unstable.size} of {speeds.size} speeds the periodic solution is unstable (column solution): "
            "the numbers are the periodic solution's, which small disturbances leave"
        )
