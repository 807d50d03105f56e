"""``fourbar frequencies``, ``sweep`` and ``modes``: natural frequencies and mode shapes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fem_core.eigen import MIN_NFFT
from fem_core.elements import DEFAULT_ELEMENT

from .args import (
    add_beam,
    add_case,
    add_command,
    add_figure_format,
    add_json_csv,
    add_model,
    case_output_dir,
    checked,
    figure_formats,
    given,
    load_case,
    model_inputs,
    refuse_unused,
    writable_file,
)
from .output import note, print_json, write_csv

_ANGLE = checked("phi2", float, minimum=-360.0, maximum=360.0)  # one revolution either way


def register(sub) -> None:
    p = add_command(
        sub,
        "frequencies",
        "natural frequencies at crank angles (fem_core or Exudyn)",
        ["fourbar frequencies case1 --phi2 0 90", "fourbar frequencies my.toml --engine exudyn --modes 4 --json"],
    )
    add_case(p)
    p.add_argument("--phi2", type=_ANGLE, nargs="+", default=[0.0, 90.0], metavar="DEG", help="crank angles, degrees")
    add_model(p)
    p.add_argument("--modes", type=checked("modes", int, 1), default=10, help="number of modes")
    p.add_argument("--engine", choices=("fem_core", "exudyn"), default="fem_core", help="which model computes them")
    p.add_argument(
        "--elements-per-link",
        type=checked("elements-per-link", int, 1),
        help="beam elements per flexible link (--engine exudyn only; default 8)",
    )
    add_beam(p)
    add_json_csv(p)
    p.set_defaults(func=cmd_frequencies)

    p = add_command(
        sub,
        "sweep",
        "frequencies over the crank cycle and their harmonics (the paper's Fig. 5, Table 4)",
        ["fourbar sweep case1 --nfft 1024 --modes 3 --out results/case1"],
    )
    add_case(p)
    p.add_argument("--nfft", type=checked("nfft", int, MIN_NFFT), default=1024, help="crank angles over the cycle")
    p.add_argument("--modes", type=checked("modes", int, 1), default=10, help="number of modes")
    add_model(p)
    p.add_argument("--orders", type=checked("orders", int, 1), default=33, help="harmonic orders to write")
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default results/NAME)")
    add_figure_format(p)
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.set_defaults(func=cmd_sweep)

    p = add_command(
        sub,
        "modes",
        "mode shapes at a crank angle, as a figure and CSV (the paper's Fig. 7)",
        ["fourbar modes tests/data/steel.toml --phi2 0 --modes 4 --out results/steel"],
    )
    add_case(p)
    p.add_argument("--phi2", type=_ANGLE, default=0.0, metavar="DEG", help="crank angle, degrees")
    p.add_argument("--modes", type=checked("modes", int, 1, maximum=12), default=4, help="number of modes drawn")
    add_model(p)
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default results/NAME)")
    add_figure_format(p)
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.set_defaults(func=cmd_modes)


def cmd_frequencies(args) -> int:
    from fem_core.assembly import ReducedSystem
    from fem_core.eigen import natural_frequencies

    mech = load_case(args)
    writable_file(args.csv, "csv")
    element = given(args, "element", DEFAULT_ELEMENT)
    out = {"case": mech.name, "engine": args.engine}
    if args.engine == "exudyn":
        from exudyn_models.beams import beam_family
        from exudyn_models.frequencies import exudyn_frequencies

        from .exudyn import beam_field

        refuse_unused(args, ["--element", "--mesh"], "by --engine exudyn (it has its own beam mesh)")
        per_link, beam = given(args, "elements_per_link", 8), given(args, "beam", "ancf")
        freqs = exudyn_frequencies(mech, np.radians(args.phi2), args.modes, per_link, beam)
        out.update(elements_per_link=per_link, **beam_field(beam))
        out["mesh_check"] = _mesh_check(mech, args.phi2[0], freqs[0], per_link, beam)
        title = f"{mech.name}: Exudyn {beam_family(beam).label}, {per_link} elements per flexible link"
    else:
        refuse_unused(args, ["--elements-per-link", "--beam"], "by --engine fem_core (use --mesh, --element)")
        system = ReducedSystem(mech, element)
        omega, _ = natural_frequencies(system, np.radians(args.phi2), args.modes)
        freqs = omega / (2 * np.pi)
        out["element"] = element
        out["mesh"] = list(mech.mesh)
        title = f"{system.describe()}; element {element}"
    out.update(phi2_deg=list(args.phi2), frequencies_hz=freqs.tolist())
    rows = [
        {"phi2_deg": phi, **{f"f{j + 1}_hz": float(freqs[i, j]) for j in range(freqs.shape[1])}}
        for i, phi in enumerate(args.phi2)
    ]
    write_csv(args.csv, rows)
    if args.json:
        print_json(out)
        return 0
    print(title)
    print("mode " + "".join(f"{f'phi2 = {p:g} deg (Hz)':>22}" for p in args.phi2))
    for j in range(freqs.shape[1]):
        print(f"{j + 1:4d} " + "".join(f"{freqs[i, j]:22.6g}" for i in range(len(args.phi2))))
    return 0


#: how far a mode may move when the ANCF mesh is doubled before the frequencies are called
#: unconverged (the report's own cross-check holds fem_core and Exudyn to 0.1 %)
MESH_CHANGE_LIMIT = 0.01


def _mesh_check(mech, phi2_deg: float, freqs_hz, per_link: int, beam: str) -> dict:
    """The modes asked for, again with twice the beam elements at the first crank angle; a
    warning where one moves by more than MESH_CHANGE_LIMIT (one more eigen solve)."""
    from exudyn_models.frequencies import exudyn_frequencies

    finer = exudyn_frequencies(mech, np.radians([phi2_deg]), freqs_hz.size, 2 * per_link, beam)[0]
    change = np.abs(freqs_hz / finer - 1.0)
    worst = int(np.argmax(change))
    if change[worst] > MESH_CHANGE_LIMIT:
        note(
            f"warning: with {2 * per_link} elements per link mode {worst + 1} moves by "
            f"{100 * change[worst]:.1f} % ({freqs_hz[worst]:.5g} -> {finer[worst]:.5g} Hz at phi2 = {phi2_deg:g} deg): "
            f"{per_link} per link is too coarse for the modes asked (raise --elements-per-link until doubling it "
            f"moves no mode by more than {100 * MESH_CHANGE_LIMIT:g} %)"
        )
    return {
        "elements_per_link": 2 * per_link,
        "phi2_deg": phi2_deg,
        "max_relative_change": float(change[worst]),
        "mode": worst + 1,
        "converged": bool(change[worst] <= MESH_CHANGE_LIMIT),
    }


def cmd_sweep(args) -> int:
    from compare import plots
    from fem_core.eigen import eigen_sweep

    mech, system = model_inputs(args)
    element = system.element_name
    formats = figure_formats(args)
    out = case_output_dir(args, mech)
    sweep = eigen_sweep(system, args.nfft, args.modes)
    freqs = sweep.frequencies_hz
    phi_deg = np.degrees(sweep.phi2)
    orders = min(args.orders, args.nfft // 2 + 1)
    cos, sin = sweep.harmonics_hz(orders)
    freq_csv, harm_csv = _write_sweep_tables(out, phi_deg, freqs, cos, sin)
    png = plots.frequencies_over_cycle(
        phi_deg,
        freqs,
        out / "frequencies.png",
        f"{mech.name}: first natural frequencies over the cycle ({element}, mesh "
        f"{'/'.join(map(str, mech.mesh))}, N_FFT = {args.nfft})",
        formats=formats,
    )
    summary = {
        "case": mech.name,
        "element": element,
        "mesh": list(mech.mesh),
        "nfft": args.nfft,
        "modes": args.modes,
        "mean_hz": cos[0].tolist(),
        "min_hz": freqs.min(axis=0).tolist(),
        "max_hz": freqs.max(axis=0).tolist(),
        "tracking_min_overlap": sweep.min_overlap,
        "files": {
            "frequencies_csv": str(freq_csv),
            "harmonics_csv": str(harm_csv),
            "figure_png": str(png),
            "figures": [str(f) for f in formats.paths(png)],
        },
    }
    if args.json:
        print_json(summary)
        return 0
    print(f"{system.describe()}; N_FFT = {args.nfft}")
    print("mode   mean (Hz)    min (Hz)    max (Hz)")
    for j in range(freqs.shape[1]):
        print(f"{j + 1:4d} {cos[0, j]:11.3f} {freqs[:, j].min():11.3f} {freqs[:, j].max():11.3f}")
    print(f"wrote {', '.join(map(str, [freq_csv, harm_csv, *formats.paths(png)]))}")
    return 0


def _write_sweep_tables(out, phi_deg, freqs, cos, sin):
    """frequencies.csv (each mode over the crank angles) and harmonics.csv (their Fourier
    coefficients by order); the two paths."""
    names = [f"f{j + 1}_hz" for j in range(freqs.shape[1])]
    freq_csv = write_csv(
        out / "frequencies.csv",
        [
            {"phi2_deg": float(p), **dict(zip(names, map(float, row), strict=True))}
            for p, row in zip(phi_deg, freqs, strict=True)
        ],
    )
    harm_rows = []
    for k in range(cos.shape[0]):
        row = {"order": k}
        for j in range(freqs.shape[1]):
            row[f"f{j + 1}_cos_hz"], row[f"f{j + 1}_sin_hz"] = float(cos[k, j]), float(sin[k, j])
        harm_rows.append(row)
    return freq_csv, write_csv(out / "harmonics.csv", harm_rows)


def cmd_modes(args) -> int:
    from compare import plots
    from fem_core.eigen import natural_frequencies
    from fem_core.shapes import mode_shape_geometry

    mech, system = model_inputs(args)
    formats = figure_formats(args)
    out = case_output_dir(args, mech)
    phi2 = float(np.radians(args.phi2))
    omega, modes = natural_frequencies(system, [phi2], args.modes)
    freqs = omega[0] / (2 * np.pi)
    # drawn with the largest lateral displacement 15 % of the longest link: visible, not absurd
    scale = 0.15 * max(link.length for link in mech.links)
    shapes = [mode_shape_geometry(system, phi2, modes[0, :, k], scale) for k in range(freqs.size)]
    rows = []
    for k, shape in enumerate(shapes):
        for link_name, (base, deformed) in shape.items():
            for i, (b, d) in enumerate(zip(base, deformed, strict=True)):
                rows.append(
                    {
                        "mode": k + 1,
                        "frequency_hz": float(freqs[k]),
                        "link": link_name,
                        "point": i,
                        "x_m": float(b[0]),
                        "y_m": float(b[1]),
                        "x_deformed_m": float(d[0]),
                        "y_deformed_m": float(d[1]),
                    }
                )
    csv_path = write_csv(out / f"modes_phi2_{args.phi2:g}.csv", rows)
    png = plots.mode_shapes(
        shapes,
        freqs,
        out / f"modes_phi2_{args.phi2:g}.png",
        f"{mech.name}, phi2 = {args.phi2:g} deg: first {freqs.size} mode shapes (dashed: undeformed)",
        formats=formats,
    )
    summary = {
        "case": mech.name,
        "phi2_deg": args.phi2,
        "frequencies_hz": freqs.tolist(),
        "drawing_scale_m": scale,
        "files": {"csv": str(csv_path), "figure_png": str(png), "figures": [str(f) for f in formats.paths(png)]},
    }
    if args.json:
        print_json(summary)
        return 0
    print(f"{system.describe()}; phi2 = {args.phi2:g} deg")
    for k, f in enumerate(freqs):
        print(f"mode {k + 1}: {f:.3f} Hz")
    shown = ", ".join(map(str, [csv_path, *formats.paths(png)]))
    print(f"wrote {shown} (largest lateral displacement drawn as {1e3 * scale:.0f} mm)")
    return 0
