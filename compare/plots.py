"""Figures (matplotlib, headless Agg backend). Numerics never import this module.

Each figure is drawn in the project's style and written in the formats asked for, with its data
beside it as ``<name>_data.csv`` (:mod:`compare.figures`). Axes carry quantities with units."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.colors  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

from .figures import ONE_COLUMN, PNG, TWO_COLUMN, FigureFormats, save, styled, write_data  # noqa: E402

RPM = 60.0 / (2.0 * np.pi)
#: How a design parameter's SI unit is shown on an axis: (unit shown, factor from SI).
_AXIS_UNITS = {"m": ("mm", 1e3), "Pa": ("GPa", 1e-9), "kg": ("g", 1e3), "kg/m^3": ("kg/m^3", 1.0)}


def _save(fig, path: Path, formats: FigureFormats) -> Path:
    """Lay out, write in every format and close a figure."""
    fig.tight_layout()
    return save(fig, path, formats)


def _title(ax, text: str, width_in: float) -> None:
    """A title wrapped to the axes' width (about 15 characters per inch at 8 pt)."""
    import textwrap

    ax.set_title("\n".join(textwrap.wrap(text, max(30, int(15 * width_in)))))


def _legend_below(ax, ncol: int = 3) -> None:
    """The legend under the axes, where it hides no data."""
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=ncol)


def parameter_unit(name: str) -> tuple[str, float]:
    """(unit shown, factor from SI) of a design parameter: ``coupler.thickness`` -> ("mm", 1000)."""
    from fem_core.design import DesignParameter

    return _AXIS_UNITS[DesignParameter.parse(name).unit]


def parameter_axis(name: str) -> tuple[str, float]:
    """(axis label with unit, factor from SI) of a design parameter: ``coupler.thickness`` ->
    ("coupler thickness (mm)", 1000)."""
    unit, factor = parameter_unit(name)
    return f"{name.replace('.', ' ').replace('_', ' ')} ({unit})", factor


@styled
def frequencies_over_cycle(
    phi2_deg, frequencies_hz, path: Path, title: str, n_curves: int = 3, markers=None, formats: FigureFormats = PNG
) -> Path:
    """The paper's Fig. 5: the first natural frequencies over one crank cycle.

    ``markers`` (optional): (phi2_deg, frequencies_hz (N, k), label) drawn as points over the
    lines, e.g. Exudyn's frequencies.
    """
    fig, ax = plt.subplots(figsize=ONE_COLUMN)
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
                ms=4,
                label=m_label if j == 0 else None,
            )
    ax.set_xlabel("crank angle phi2 (deg)")
    ax.set_ylabel("natural frequency (Hz)")
    ax.set_xlim(0, 360)
    ax.set_xticks(np.arange(0, 361, 60))
    ax.legend(loc="best")
    _title(ax, title, ONE_COLUMN[0])
    rows = [
        {"series": f"mode {j + 1}", "crank_angle_deg": float(a), "frequency_hz": float(f)}
        for j in range(n_curves)
        for a, f in zip(phi2_deg, frequencies_hz[:, j], strict=True)
    ]
    if markers is not None:
        rows += [
            {"series": f"{m_label}, mode {j + 1}", "crank_angle_deg": float(a), "frequency_hz": float(f)}
            for j in range(min(n_curves, m_freq.shape[1]))
            for a, f in zip(m_phi, m_freq[:, j], strict=True)
        ]
    write_data(path, rows)
    return _save(fig, path, formats)


@styled
def stability_chart(chart, path: Path, title: str, units: str = "rad/s", formats: FigureFormats = PNG) -> Path:
    """The paper's Fig. 6: critical speeds against e, Floquet-unstable intervals shaded; speeds
    in ``units`` (rad/s or rpm)."""
    scale = RPM if units == "rpm" else 1.0
    fig, ax = plt.subplots(figsize=(ONE_COLUMN[0] * 1.4, ONE_COLUMN[1] * 1.3))
    e = chart.e
    de = (e[1] - e[0]) if e.size > 1 else 0.02
    lo, hi = chart.speed_range
    grid = np.geomspace(lo, hi, 1500)
    state = chart.raster(grid)
    shade = np.where(state == 1.0, 1.0, np.nan)
    edges_w = np.geomspace(lo, hi, grid.size + 1) * scale
    edges_e = np.concatenate([e - de / 2, [e[-1] + de / 2]])
    ax.pcolormesh(
        edges_w, edges_e, shade, cmap=matplotlib.colors.ListedColormap(["#f4b6b6"]), shading="flat", rasterized=True
    )
    for ei, (speeds, periods) in zip(e, chart.critical, strict=True):
        for per, color in (("2pi", "#0072B2"), ("4pi", "#009E73")):
            sel = periods == per
            ax.plot(speeds[sel] * scale, np.full(sel.sum(), ei), ".", ms=1.5, color=color)
    ax.plot([], [], ".", color="#0072B2", label="2 pi periodic")
    ax.plot([], [], ".", color="#009E73", label="4 pi periodic")
    ax.fill_between([], [], [], color="#f4b6b6", label="unstable (Floquet)")
    ax.set_xscale("log")
    ax.set_xlim(lo * scale, hi * scale)
    ticks = [t for t in (10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000) if lo * scale <= t <= hi * scale]
    ax.set_xticks(ticks, [str(t) for t in ticks])
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_ylim(e.min() - de / 2, e.max() + de / 2)
    ax.set_xlabel(f"crank speed w2 ({units}, log scale)")
    ax.set_ylabel("fictitious parameter e (1)")
    _legend_below(ax)
    _title(ax, title, ONE_COLUMN[0] * 1.4)
    tag = units.replace("/", "_")
    rows = [
        {"kind": "critical speed", "e": float(ei), f"speed_{tag}": float(w * scale), "period": str(per)}
        for ei, w, per in chart.rows_critical()
    ]
    rows += [
        {"kind": f"interval, {st}", "e": float(ei), f"lower_{tag}": float(a * scale), f"upper_{tag}": float(b * scale)}
        for ei, a, b, _, st in chart.rows_intervals()
    ]
    write_data(path, rows)
    return _save(fig, path, formats)


@styled
def mode_shapes(shapes, frequencies_hz, path: Path, title: str, formats: FigureFormats = PNG) -> Path:
    """The paper's Fig. 7: mode shapes of the mechanism (deformed over undeformed links), in mm.

    ``shapes``: one dict per mode, link -> (undeformed (P, 2), deformed (P, 2)) in metres.
    """
    n = len(shapes)
    cols = min(n, 2)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(TWO_COLUMN[0] * cols / 2, 2.4 * rows), squeeze=False)
    colors = {"crank": "#0072B2", "coupler": "#D55E00", "rocker": "#009E73"}
    data = []
    for k, (shape, ax) in enumerate(zip(shapes, axes.flat, strict=False)):
        for name, (base, deformed) in shape.items():
            ax.plot(1e3 * base[:, 0], 1e3 * base[:, 1], color="0.6", lw=0.8, ls="--")
            ax.plot(1e3 * deformed[:, 0], 1e3 * deformed[:, 1], color=colors.get(name, "k"), lw=1.5, label=name)
            for state, pts in (("undeformed", base), ("deformed", deformed)):
                data += [
                    {"mode": k + 1, "link": name, "shape": state, "x_mm": 1e3 * x, "y_mm": 1e3 * y} for x, y in pts
                ]
        ax.plot([0.0], [0.0], "k^", ms=5)
        ground = shape["rocker"][0][0]
        ax.plot([1e3 * ground[0]], [1e3 * ground[1]], "k^", ms=5)
        ax.set_aspect("equal")
        ax.set_title(f"mode {k + 1}: {frequencies_hz[k]:.2f} Hz")
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        if k == 0:
            ax.legend(loc="best")
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle(title, fontsize=8)
    write_data(path, data)
    return _save(fig, path, formats)


@dataclass(frozen=True)
class GrowthFigure:
    """What :func:`growth_and_validity` draws (rad/s, growth per revolution): fem_core's two Floquet
    curves at ``speeds``, the harmonic-balance unstable ``ranges`` (lower, upper or None), Exudyn's
    linear-stability points (speed, growth, convergence spread) and the full model's ``validity``
    points (speed, deflection ratio, compression ratio, bounded: 1, 0 or NaN for a failed run)."""

    speeds: list
    reference: list
    paper_method: list
    reference_label: str
    ranges: list = field(default_factory=list)
    exudyn: list = field(default_factory=list)
    validity: list = field(default_factory=list)


@styled
def growth_and_validity(data: GrowthFigure, path: Path, title: str, formats: FigureFormats = PNG) -> Path:
    """Growth per revolution against crank speed: fem_core's Floquet curves (converged reference
    and the paper's 2 modes), its harmonic-balance unstable ranges shaded, Exudyn's
    linear-stability points with their convergence bars; below, the full Exudyn model's validity
    map (peak deflection over link length, axial compression over Euler load, bounded, unbounded
    or failed).
    """
    fig, (ax, bx) = plt.subplots(
        2, 1, figsize=(TWO_COLUMN[0], TWO_COLUMN[1] * 1.25), sharex=True, gridspec_kw={"height_ratios": [3, 2]}
    )
    lo, hi = min(data.speeds), max(data.speeds)
    for a, b in data.ranges:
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
    ax.plot(data.speeds, data.reference, color="k", lw=1.4, label=data.reference_label)
    ax.plot(data.speeds, data.paper_method, color="0.5", lw=1.0, ls="--", label="fem_core Floquet, 2 modes, N1 = 16")
    if data.exudyn:
        w, g, spread = (np.array(c, dtype=float) for c in zip(*data.exudyn, strict=True))
        ax.errorbar(
            w,
            g,
            yerr=np.nan_to_num(spread),
            fmt="o",
            color="#1f77b4",
            ms=4,
            capsize=2,
            label="Exudyn, linear-stability mode (bar: convergence spread)",
        )
    ax.set_ylabel("growth per revolution, ln max|mu| (1)")
    ax.tick_params(labelbottom=True)  # the upper panel's own speed ticks
    ax.legend(loc="upper left")
    _title(ax, title, TWO_COLUMN[0])
    if data.validity:
        w, defl, comp, bounded = (np.array(c, dtype=float) for c in zip(*data.validity, strict=True))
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
    ax.set_xlabel("crank speed w2 (rad/s)")
    bx.set_xlabel("crank speed w2 (rad/s)")
    bx.set_ylabel("full Exudyn model: ratio (1)")
    bx.grid(which="both")
    bx.legend(loc="lower right")
    bx.set_xlim(lo, hi)
    write_data(path, _growth_rows(data))
    return _save(fig, path, formats)


def _growth_rows(data: GrowthFigure) -> list[dict]:
    """What :func:`growth_and_validity` draws, one row per point (rad/s, per revolution)."""
    rows = [
        {"series": label, "speed_rad_s": float(w), "growth_per_revolution": float(g)}
        for label, curve in (("fem_core reference", data.reference), ("fem_core 2 modes, N1 = 16", data.paper_method))
        for w, g in zip(data.speeds, curve, strict=True)
    ]
    rows += [
        {"series": "Exudyn linear-stability", "speed_rad_s": float(w), "growth_per_revolution": float(g), "spread": s}
        for w, g, s in data.exudyn
    ]
    rows += [
        {"series": "unstable range, 2 modes", "lower_rad_s": float(a), "upper_rad_s": None if b is None else float(b)}
        for a, b in data.ranges
    ]
    rows += [
        {
            "series": "full Exudyn model",
            "speed_rad_s": float(w),
            "deflection_ratio": float(d),
            "compression_ratio": float(c),
            "bounded": "failed" if b != b else bool(b > 0.5),
        }
        for w, d, c, b in data.validity
    ]
    return rows


@styled
def design_map(
    dmap, path: Path, title: str, units: str = "rad/s", scale: float = 1.0, formats: FigureFormats = PNG
) -> Path:
    """A design map: Floquet growth per revolution over (crank speed x parameter), white where
    stable, grey where there is no verdict; harmonic-balance critical speeds as dots; the safe
    region (stable, and under the stress and deflection limits where computed) outlined and
    shaded. ``scale`` converts rad/s into ``units``; the parameter is shown in the unit designers
    read it in (mm for a length, GPa for a modulus)."""
    fig, ax = plt.subplots(figsize=TWO_COLUMN)
    axis_label, factor = parameter_axis(dmap.parameter)
    x = dmap.speeds * scale
    y = dmap.values * factor
    growth = np.where(dmap.unstable, dmap.growth, np.nan)
    growth = np.ma.masked_invalid(np.where(dmap.resolved, growth, np.nan))
    finite = growth.compressed()
    top = max(float(finite.max()) if finite.size else 1.0, 1e-3)
    cmap = plt.get_cmap("magma_r").with_extremes(bad="white")  # perceptually uniform, readable in grey
    norm = matplotlib.colors.LogNorm(vmin=max(1e-4, top * 1e-4), vmax=top)
    mesh = ax.pcolormesh(x, y, growth, cmap=cmap, norm=norm, shading="nearest")
    fig.colorbar(mesh, ax=ax, label="growth per revolution, ln max|mu| (1; unstable cells)")
    blank = np.ma.masked_where(dmap.resolved, np.ones_like(dmap.growth))
    ax.pcolormesh(x, y, blank, cmap=matplotlib.colors.ListedColormap(["0.8"]), shading="nearest")
    safe = dmap.safe.astype(float)
    if 0.0 < safe.mean() < 1.0 and len(y) > 1:
        ax.contourf(x, y, safe, levels=[0.5, 1.5], colors=["#009E73"], alpha=0.15)
        ax.contour(x, y, safe, levels=[0.5], colors=["#009E73"], linewidths=1.0)
    for ratio, level, color, label in (
        (dmap.stress_ratio, 1.0, "#D55E00", "stress = yield"),
        (
            dmap.deflection_ratio,
            dmap.deflection_limit,
            "#0072B2",
            f"deflection = {100 * dmap.deflection_limit:g} % of length",
        ),
    ):
        if ratio is not None and len(y) > 1 and np.isfinite(ratio).any():
            ax.contour(x, y, ratio, levels=[level], colors=[color], linewidths=1.2)
            ax.plot([], [], color=color, label=label)
    for v, c in zip(y, dmap.critical, strict=True):
        for period, marker in (("2pi", "#0072B2"), ("4pi", "#56B4E9")):
            w = np.asarray(c[period]) * scale
            ax.plot(w, np.full(w.size, v), ".", ms=2.0, color=marker)
    ax.plot([], [], ".", color="#0072B2", label="2 pi critical speeds")
    ax.plot([], [], ".", color="#56B4E9", label="4 pi critical speeds")
    ax.plot([], [], "s", color="#009E73", alpha=0.3, label="safe (stable, within limits)")
    ax.set_xlabel(f"crank speed w2 ({units})")
    ax.set_ylabel(axis_label)
    ax.grid(False)
    _title(ax, title, TWO_COLUMN[0])
    _legend_below(ax)
    write_data(path, _map_rows(dmap, units, scale))
    return _save(fig, path, formats)


def _map_rows(dmap, units: str, scale: float) -> list[dict]:
    """What :func:`design_map` draws: every cell (growth, safe) and every critical speed dot, the
    parameter in the unit on the axis."""
    from .design_map import column_name

    unit, factor = parameter_unit(dmap.parameter)
    name, tag = column_name(dmap.parameter, unit), units.replace("/", "_")
    rows = []
    for i, v in enumerate(dmap.values):
        for j, w in enumerate(dmap.speeds):
            rows.append(
                {
                    "kind": "cell",
                    name: float(v * factor),
                    f"speed_{tag}": float(w * scale),
                    "growth_per_revolution": float(dmap.growth[i, j]),
                    "unstable": bool(dmap.unstable[i, j]),
                    "judged": bool(dmap.resolved[i, j]),
                    "safe": bool(dmap.safe[i, j]),
                }
            )
        for period in ("2pi", "4pi"):
            rows += [
                {"kind": f"critical speed {period}", name: float(v * factor), f"speed_{tag}": float(w * scale)}
                for w in dmap.critical[i][period]
            ]
    return rows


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


@styled
def forced_response(
    response, stability, path: Path, title: str, units: str = "rad/s", formats: FigureFormats = PNG
) -> Path:
    """Peak deflection from the chord and peak bending stress of each flexible link against crank
    speed (:class:`fem_core.response.ForcedResponse`), log scale; where the Floquet verdict of the
    periodic solution at the sampled speeds is unstable, shaded (grey: not judged); the links'
    1 % of length and yield strengths as dotted lines."""
    scale = RPM if units == "rpm" else 1.0
    speeds = response.speeds * scale
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(TWO_COLUMN[0], TWO_COLUMN[1] * 1.25), sharex=True)
    colors = {"crank": "#0072B2", "coupler": "#D55E00", "rocker": "#009E73"}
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
    ax.set_xlabel(f"crank speed w2 ({units})")
    bx.set_xlabel(f"crank speed w2 ({units})")
    ax.tick_params(labelbottom=True)
    for a in (ax, bx):
        a.grid(which="both")
        a.legend(loc="upper left", ncol=2)
    if speeds.size > 1:
        bx.set_xlim(speeds[0], speeds[-1])
    _title(ax, f"{title} ({response.settings.modes} modes, damping: {response.damping})", TWO_COLUMN[0])
    tag = units.replace("/", "_")
    write_data(
        path,
        [
            {
                "link": name,
                f"speed_{tag}": float(w),
                "peak_deflection_mm": float(1e3 * d),
                "peak_stress_mpa": float(1e-6 * s),
                "solution": verdict,
                "one_percent_of_length_mm": 10.0 * pk.length,
                "yield_strength_mpa": None if pk.yield_strength is None else 1e-6 * pk.yield_strength,
            }
            for name, pk in response.links.items()
            for w, d, s, verdict in zip(speeds, pk.deflection, pk.stress, stability.verdicts, strict=True)
        ],
    )
    return _save(fig, path, formats)
