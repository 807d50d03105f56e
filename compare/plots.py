"""Figures (matplotlib, headless Agg backend). Numerics never import this module."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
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
