"""Section 4: the stability chart of case 2 (the paper's Fig. 6)."""

from __future__ import annotations

import numpy as np

from ... import plots

NUMBER = "4"
TITLE = "4 Stability chart"


def fig6(report) -> None:
    from fem_core.stability.chart import default_window, stability_chart

    system = report.analyses["case2"].system
    e = np.linspace(0.0, 1.0, report.profile.chart_e_steps)
    chart = stability_chart(system, default_window(system.lam), e)
    png = plots.stability_chart(
        chart,
        report.writer.figure("fig6_case2_chart.png"),
        "case 2: critical speeds against e (shaded: Floquet-unstable)",
        formats=report.writer.figure_formats,
    )
    md = ["### Fig. 6 analogue: stability chart of case 2", "", f"![chart]({png.name})", ""]
    report.writer.add(TITLE, "\n".join(md))
