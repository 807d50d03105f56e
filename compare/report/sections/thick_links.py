"""Section 10: thick links, where shear deformation and the sections' rotary inertia matter: the
shipped thick-link case in fem_core's three elements and Exudyn's two beams side by side
(:mod:`compare.shear_study`, docs/formulation.md 3.1)."""

from __future__ import annotations

import numpy as np

from ... import shear_study
from ..rows import ThickLinkFrequencyRow, ThickLinkTongueRow

NUMBER = "10"
TITLE = "10 Thick links: shear deformation and rotary inertia"
#: both engines' converged meshes agree to 1.2e-5; 0.1 % is what the issue asks of them
FREQUENCY_TOLERANCE = 1e-3
#: the shear effect (0.8 to 5.2 %) measured on both sides agrees to 1.1e-5; held to 1e-4
EFFECT_TOLERANCE = 1e-4


def comparison(report) -> None:
    result = shear_study.shear_comparison()
    report.data["thick_links"] = result.as_dict()
    rows = _frequency_rows(result)
    tongues = [
        ThickLinkTongueRow(t.element, t.lower, t.upper, t.midpoint, t.midpoint_growth_per_revolution)
        for t in result.tongues
    ]
    report.writer.write_csv("thick_links_frequencies.csv", ThickLinkFrequencyRow, rows)
    report.writer.write_csv("thick_links_tongue.csv", ThickLinkTongueRow, tongues)
    shear_vs_exact = result.largest_difference("timoshenko", "geometrically-exact")
    plain_vs_ancf = result.largest_difference("yu-cleghorn-3node", "ancf")
    effect = float(np.max(np.abs(result.shear_effect("fem_core") - result.shear_effect("exudyn"))))
    report.check(
        "thick links: Timoshenko (fem_core) vs geometrically exact beam (Exudyn), modes 1-5",
        f"{100 * FREQUENCY_TOLERANCE:g} %",
        f"{shear_vs_exact:.2e}",
        shear_vs_exact <= FREQUENCY_TOLERANCE,
        NUMBER,
    )
    report.check(
        "thick links: paper element (fem_core) vs ANCF (Exudyn), modes 1-5",
        f"{100 * FREQUENCY_TOLERANCE:g} %",
        f"{plain_vs_ancf:.2e}",
        plain_vs_ancf <= FREQUENCY_TOLERANCE,
        NUMBER,
    )
    report.check(
        "thick links: shear effect fem_core vs Exudyn, modes 1-5",
        f"{EFFECT_TOLERANCE:g} (effect {100 * result.shear_effect('fem_core').min():.1f}-"
        f"{100 * result.shear_effect('fem_core').max():.1f} %)",
        f"{effect:.2e}",
        effect <= EFFECT_TOLERANCE,
        NUMBER,
    )
    report.writer.add(TITLE, "\n".join(_markdown(rows, tongues, shear_vs_exact, plain_vs_ancf, effect)))


def _frequency_rows(result) -> list[ThickLinkFrequencyRow]:
    columns = [result.frequencies(m) for m in ("yu-cleghorn-3node", "hermite-2node", "timoshenko", "ancf")]
    exact = result.frequencies("geometrically-exact")
    fem_effect, exudyn_effect = result.shear_effect("fem_core"), result.shear_effect("exudyn")
    return [
        ThickLinkFrequencyRow(
            k + 1, *(float(c[k]) for c in columns), float(exact[k]), 100 * fem_effect[k], 100 * exudyn_effect[k]
        )
        for k in range(exact.size)
    ]


def _markdown(rows, tongues, shear_vs_exact, plain_vs_ancf, effect) -> list[str]:
    md = [
        "### Frequencies of the thick-link case",
        "",
        f"`{shear_study.THICK_CASE}`: steel, h / L = 1/8 on every link (Poisson ratio 0.3, shear correction 5/6). "
        f"fem_core on {'/'.join(map(str, shear_study.FEM_CORE_MESH))} elements, Exudyn on "
        f"{shear_study.EXUDYN_ELEMENTS} elements per link, phi2 = 0. The Euler-Bernoulli models agree to "
        f"{plain_vs_ancf:.1e}, the shear-deformable ones (fem_core's Timoshenko element, Exudyn's quadratic "
        f"geometrically exact beam) to {shear_vs_exact:.1e}, and the shear effect measured on each side to "
        f"{effect:.1e}.",
        "",
        "| mode | paper element | Hermite | Timoshenko | ANCF | geometrically exact | shear effect fem_core % | "
        "shear effect Exudyn % |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        md.append(
            f"| {r.mode} | {r.paper_element_hz:.4f} | {r.hermite_hz:.4f} | {r.timoshenko_hz:.4f} | "
            f"{r.exudyn_ancf_hz:.4f} | {r.exudyn_geometrically_exact_hz:.4f} | {r.shear_effect_fem_core_pct:.3f} | "
            f"{r.shear_effect_exudyn_pct:.3f} |"
        )
    md += [
        "",
        "### What shear does to the first 2 pi tongue",
        "",
        "Harmonic balance with the paper's settings (2 modes, N1 = 16; a fast model, stated, not the converged one) "
        "and Floquet's growth at each tongue's midpoint with the same model. No Exudyn growth here (1.5 to 6 minutes "
        "a run); measured once, Exudyn's leading multipliers at these midpoints agree with fem_core's 4-mode ones to "
        "6.3 % (ANCF) and 3.2 % (geometrically exact), and Benettin's growth is too low by half there "
        "(docs/formulation.md 18.1).",
        "",
        "| element | lower (rad/s) | upper (rad/s) | midpoint (rad/s) | growth per revolution |",
        "|---|---:|---:|---:|---:|",
    ]
    for t in tongues:
        md.append(
            f"| {t.element} | {t.lower_rad_s:.3f} | {t.upper_rad_s:.3f} | {t.midpoint_rad_s:.3f} | "
            f"{t.growth_per_revolution:.4f} |"
        )
    md += ["", "Tables: `thick_links_frequencies.csv`, `thick_links_tongue.csv`.", ""]
    return md
