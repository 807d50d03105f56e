"""Figures (matplotlib, headless Agg backend). Numerics never import this module."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.colors  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402


def frequencies_over_cycle(phi2_deg, frequencies_hz, path: Path, title: str, n_curves: int = 3, markers=None) -> Path:
    """The paper's Fig. 5: the first natural frequencies over one crank cycle.

    ``markers`` (optional): (phi2_deg, frequencies_hz (N, k), label) drawn as points over the
    lines, e.g. Exudyn's frequencies.
    """
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    n_curves = min(n_curves, frequencies_hz.shape[1])
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j in range(n_curves):
        ax.plot(phi2_deg, frequencies_hz[:, j], color=colors[j % len(colors)], lw=1.5, label=f"mode {j + 1}")
    if markers is not None:
        m_phi, m_freq, m_label = markers
        for j in range(min(n_curves, m_freq.shape[1])):
            ax.plot(
                m_phi,
                m_freq[:, j],
                "o",
                mfc="none",
                color=colors[j % len(colors)],
                ms=5,
                label=m_label if j == 0 else None,
            )
    ax.set_xlabel("crank angle phi2 (deg)")
    ax.set_ylabel("natural frequency (Hz)")
    ax.set_xlim(0, 360)
    ax.set_xticks(np.arange(0, 361, 60))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def stability_chart(chart, path: Path, title: str) -> Path:
    """The paper's Fig. 6: critical speeds against e, Floquet-unstable intervals shaded."""
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    e = chart.e
    de = (e[1] - e[0]) if e.size > 1 else 0.02
    lo, hi = chart.speed_range
    grid = np.geomspace(lo, hi, 1500)
    state = chart.raster(grid)
    shade = np.where(state == 1.0, 1.0, np.nan)
    edges_w = np.geomspace(lo, hi, grid.size + 1)
    edges_e = np.concatenate([e - de / 2, [e[-1] + de / 2]])
    ax.pcolormesh(
        edges_w, edges_e, shade, cmap=matplotlib.colors.ListedColormap(["#f4b6b6"]), shading="flat", rasterized=True
    )
    for ei, (speeds, periods) in zip(e, chart.critical, strict=True):
        for per, color in (("2pi", "#1f77b4"), ("4pi", "#2ca02c")):
            sel = periods == per
            ax.plot(speeds[sel], np.full(sel.sum(), ei), ".", ms=1.5, color=color)
    ax.plot([], [], ".", color="#1f77b4", label="2 pi periodic")
    ax.plot([], [], ".", color="#2ca02c", label="4 pi periodic")
    ax.fill_between([], [], [], color="#f4b6b6", label="unstable (Floquet)")
    ax.set_xscale("log")
    ax.set_xlim(*chart.speed_range)
    ticks = [t for t in (10, 20, 50, 100, 200, 500, 1000, 2000) if lo <= t <= hi]
    ax.set_xticks(ticks, [str(t) for t in ticks])
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_ylim(e.min() - de / 2, e.max() + de / 2)
    ax.set_xlabel("crank speed w2 (rad/s, log scale)")
    ax.set_ylabel("fictitious parameter e")
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
