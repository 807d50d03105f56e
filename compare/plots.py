"""Figures (matplotlib, headless Agg backend). Numerics never import this module."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.colors  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402


def _save(fig, path: Path) -> Path:
    """Lay out, write (130 dpi) and close a figure."""
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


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
    return _save(fig, path)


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
    return _save(fig, path)


def mode_shapes(shapes, frequencies_hz, path: Path, title: str) -> Path:
    """The paper's Fig. 7: mode shapes of the mechanism (deformed over undeformed links).

    ``shapes``: one dict per mode, link -> (undeformed (P, 2), deformed (P, 2)) in metres.
    """
    n = len(shapes)
    cols = min(n, 2)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False)
    colors = {"crank": "#1f77b4", "coupler": "#d62728", "rocker": "#2ca02c"}
    for k, (shape, ax) in enumerate(zip(shapes, axes.flat, strict=False)):
        for name, (base, deformed) in shape.items():
            ax.plot(base[:, 0], base[:, 1], color="0.6", lw=1.0, ls="--")
            ax.plot(deformed[:, 0], deformed[:, 1], color=colors.get(name, "k"), lw=1.8, label=name)
        ax.plot([0.0], [0.0], "k^", ms=6)
        ground = shape["rocker"][0][0]
        ax.plot([ground[0]], [ground[1]], "k^", ms=6)
        ax.set_aspect("equal")
        ax.set_title(f"mode {k + 1}: {frequencies_hz[k]:.2f} Hz", fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        if k == 0:
            ax.legend(fontsize=7, loc="best")
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def growth_and_validity(data: dict, path: Path, title: str) -> Path:
    """Growth per revolution against crank speed: fem_core's Floquet curves (converged reference
    and the paper's 2 modes), its harmonic-balance unstable ranges shaded, Exudyn's
    linear-stability points with their convergence bars; below, the full Exudyn model's validity
    map (peak deflection over link length, axial compression over Euler load, bounded, unbounded
    or failed).

    ``data`` keys: speeds, reference, paper_method, ranges [(lo, hi)], exudyn [(w, g, spread)],
    validity [(w, deflection_ratio, compression_ratio, bounded: 1, 0 or NaN for a failed run)],
    reference_label.
    """
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(7.0, 6.4), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    lo, hi = min(data["speeds"]), max(data["speeds"])
    for a, b in data["ranges"]:
        a, b = max(a, lo), min(b if b is not None else hi, hi)
        if b > a:
            ax.axvspan(a, b, color="#f4b6b6", alpha=0.5, lw=0)
    ax.axvspan(
        np.nan,
        np.nan,
        color="#f4b6b6",
        alpha=0.5,
        label="unstable ranges, 2 modes (harmonic balance and the Floquet scan)",
    )
    ax.plot(data["speeds"], data["reference"], color="k", lw=1.4, label=data["reference_label"])
    ax.plot(
        data["speeds"], data["paper_method"], color="0.5", lw=1.0, ls="--", label="fem_core Floquet, 2 modes, N1 = 16"
    )
    if data["exudyn"]:
        w, g, spread = (np.array(c, dtype=float) for c in zip(*data["exudyn"], strict=True))
        ax.errorbar(
            w,
            g,
            yerr=np.nan_to_num(spread),
            fmt="o",
            color="#1f77b4",
            ms=5,
            capsize=3,
            label="Exudyn, linear-stability mode (bar: convergence spread)",
        )
    ax.set_ylabel("growth per revolution, ln max|mu|")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(title, fontsize=10)
    if data["validity"]:
        w, defl, comp, bounded = (np.array(c, dtype=float) for c in zip(*data["validity"], strict=True))
        ok, failed = bounded > 0.5, np.isnan(bounded)
        grown = ~ok & ~failed
        bx.semilogy(w, np.maximum(defl, 1e-9), "-", color="#d62728", lw=1.0)
        bx.semilogy(w[ok], np.maximum(defl[ok], 1e-9), "o", color="#d62728", ms=5, label="peak deflection / L, bounded")
        bx.semilogy(w[grown], np.maximum(defl[grown], 1e-9), "x", color="#d62728", ms=7, mew=2, label="... unbounded")
        bx.semilogy(
            w[failed],
            np.maximum(defl[failed], 1e-9),
            "^",
            color="0.45",
            ms=6,
            label="... solver failed (no verdict; deflection before the failure)",
        )
        bx.semilogy(
            w, np.maximum(comp, 1e-9), "s-", color="#9467bd", ms=4, lw=1.0, label="peak compression / Euler load"
        )
        bx.axhline(0.01, color="0.4", lw=0.8, ls=":")
        bx.text(lo, 0.011, " 1 % of link length", fontsize=7, color="0.3", va="bottom")
        bx.axhline(1.0, color="0.4", lw=0.8, ls="-.")
    bx.set_xlabel("crank speed w2 (rad/s)")
    bx.set_ylabel("full Exudyn model")
    bx.grid(alpha=0.3, which="both")
    bx.legend(fontsize=7, loc="lower right")
    bx.set_xlim(lo, hi)
    return _save(fig, path)


def design_map(dmap, path: Path, title: str, units: str = "rad/s", scale: float = 1.0) -> Path:
    """A design map: Floquet growth per revolution over (crank speed x parameter), white where
    stable, grey where there is no verdict; harmonic-balance critical speeds as dots; the safe
    region (stable, and under the stress and deflection limits where computed) outlined and
    shaded. ``scale`` converts rad/s into ``units``."""
    fig, ax = plt.subplots(figsize=(7.2, 4.8))
    x = dmap.speeds * scale
    y = dmap.values
    growth = np.where(dmap.unstable, dmap.growth, np.nan)
    growth = np.ma.masked_invalid(np.where(dmap.resolved, growth, np.nan))
    finite = growth.compressed()
    top = max(float(finite.max()) if finite.size else 1.0, 1e-3)
    cmap = plt.get_cmap("magma_r").with_extremes(bad="white")
    norm = matplotlib.colors.LogNorm(vmin=max(1e-4, top * 1e-4), vmax=top)
    mesh = ax.pcolormesh(x, y, growth, cmap=cmap, norm=norm, shading="nearest")
    fig.colorbar(mesh, ax=ax, label="growth per revolution, ln max|mu| (unstable cells)")
    blank = np.ma.masked_where(dmap.resolved, np.ones_like(dmap.growth))
    ax.pcolormesh(x, y, blank, cmap=matplotlib.colors.ListedColormap(["0.8"]), shading="nearest")
    safe = dmap.safe.astype(float)
    if 0.0 < safe.mean() < 1.0 and len(y) > 1:
        ax.contourf(x, y, safe, levels=[0.5, 1.5], colors=["tab:green"], alpha=0.15)
        ax.contour(x, y, safe, levels=[0.5], colors=["tab:green"], linewidths=1.0)
    for ratio, level, color, label in (
        (dmap.stress_ratio, 1.0, "tab:red", "stress = yield"),
        (
            dmap.deflection_ratio,
            dmap.deflection_limit,
            "tab:blue",
            f"deflection = {100 * dmap.deflection_limit:g} % of length",
        ),
    ):
        if ratio is not None and len(y) > 1 and np.isfinite(ratio).any():
            ax.contour(x, y, ratio, levels=[level], colors=[color], linewidths=1.2)
            ax.plot([], [], color=color, label=label)
    for v, c in zip(y, dmap.critical, strict=True):
        for period, marker in (("2pi", "tab:blue"), ("4pi", "tab:cyan")):
            w = np.asarray(c[period]) * scale
            ax.plot(w, np.full(w.size, v), ".", ms=2.0, color=marker)
    ax.plot([], [], ".", color="tab:blue", label="2 pi critical speeds")
    ax.plot([], [], ".", color="tab:cyan", label="4 pi critical speeds")
    ax.plot([], [], "s", color="tab:green", alpha=0.3, label="safe (stable, within limits)")
    ax.set_xlabel(f"crank speed ({units})")
    ax.set_ylabel(dmap.parameter)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="upper right")
    return _save(fig, path)


def _unstable_spans(speeds: np.ndarray, flags: np.ndarray):
    """(lo, hi) of each run of flagged speeds, each reaching half-way to its unflagged neighbours."""
    edges = np.concatenate([[speeds[0]], 0.5 * (speeds[1:] + speeds[:-1]), [speeds[-1]]])
    spans, start = [], None
    for i, flag in enumerate(list(flags) + [False]):
        if flag and start is None:
            start = i
        elif not flag and start is not None:
            spans.append((edges[start], edges[i]))
            start = None
    return spans


def forced_response(response, stability, path: Path, title: str, units: str = "rad/s") -> Path:
    """Peak deflection from the chord and peak bending stress of each flexible link against crank
    speed (:class:`fem_core.response.ForcedResponse`), log scale; where the Floquet verdict of the
    periodic solution at the sampled speeds is unstable, shaded (grey: not judged); the links'
    1 % of length and yield strengths as dotted lines."""
    scale = 60.0 / (2.0 * np.pi) if units == "rpm" else 1.0
    speeds = response.speeds * scale
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(7.0, 6.4), sharex=True)
    colors = {"crank": "#1f77b4", "coupler": "#d62728", "rocker": "#2ca02c"}
    unstable = stability.unstable
    unjudged = np.array([v == "not judged" for v in stability.verdicts])
    for a in (ax, bx):
        if speeds.size > 1:
            for lo, hi in _unstable_spans(speeds, unstable):
                a.axvspan(lo, hi, color="#f4b6b6", alpha=0.6, lw=0)
            for lo, hi in _unstable_spans(speeds, unjudged):
                a.axvspan(lo, hi, color="0.85", alpha=0.6, lw=0)
    for name, pk in response.links.items():
        color = colors.get(name, "k")
        ax.semilogy(speeds, 1e3 * pk.deflection, "-", color=color, lw=1.3, label=name)
        ax.axhline(10.0 * pk.length, color=color, lw=0.8, ls=":")
        bx.semilogy(speeds, 1e-6 * pk.stress, "-", color=color, lw=1.3, label=name)
        if pk.yield_strength is not None:
            bx.axhline(1e-6 * pk.yield_strength, color=color, lw=0.8, ls=":")
    ax.fill_between([], [], [], color="#f4b6b6", label="periodic solution unstable (Floquet at these speeds)")
    if unjudged.any():
        ax.fill_between([], [], [], color="0.85", label="stability not judged")
    ax.plot([], [], ":", color="0.4", label="1 % of link length")
    if any(pk.yield_strength is not None for pk in response.links.values()):
        bx.plot([], [], ":", color="0.4", label="yield strength")
    ax.set_ylabel("peak deflection from chord (mm)")
    bx.set_ylabel("peak bending stress (MPa)")
    bx.set_xlabel(f"crank speed w2 ({units})")
    for a in (ax, bx):
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize=7, loc="upper left")
    if speeds.size > 1:
        bx.set_xlim(speeds[0], speeds[-1])
    ax.set_title(f"{title} ({response.settings['modes']} modes, damping: {response.damping})", fontsize=10)
    return _save(fig, path)
