"""Section 2: mode shapes (the paper's Fig. 7, case 3 at phi2 = 0)."""

from __future__ import annotations

import numpy as np

from fem_core.assembly import ReducedSystem
from fem_core.eigen import natural_frequencies

from ... import plots

NUMBER = "2"
TITLE = "2 Mode shapes"


def fig7(report) -> None:
    from fem_core.shapes import mode_shape_geometry

    system = ReducedSystem(report.mechs["case3"])
    omega, modes = natural_frequencies(system, [0.0], 4)
    scale = 0.15 * report.mechs["case3"].coupler.length
    shapes = [mode_shape_geometry(system, 0.0, modes[0, :, k], scale) for k in range(4)]
    png = plots.mode_shapes(
        shapes,
        omega[0] / (2 * np.pi),
        report.writer.figure("fig7_case3_modes.png"),
        "case 3, phi2 = 0: first four mode shapes (dashed: undeformed)",
        formats=report.writer.figure_formats,
    )
    md = ["### Fig. 7 analogue: mode shapes of case 3 at phi2 = 0", "", f"![mode shapes]({png.name})", ""]
    report.writer.add(TITLE, "\n".join(md))
