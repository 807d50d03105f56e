"""Section 1: natural frequencies. Table 3 (case 1, both element formulations, Exudyn, ANSYS),
Table 4 (harmonics over the cycle, the sine column's shift shown) and Fig. 5 (frequencies over
the cycle with Exudyn markers)."""

from __future__ import annotations

import numpy as np

from fem_core.assembly import ReducedSystem
from fem_core.eigen import eigen_sweep, natural_frequencies

from ... import crosscheck, plots
from ..rows import Table3Row, Table4Row

NUMBER = "1"
TITLE = "1 Natural frequencies"

#: Table 3's fem_core columns: (label, elements per link, element formulation)
TABLE3_MESHES = (
    ("ours_mesh1", (1, 2, 2), "yu-cleghorn-3node"),
    ("ours_mesh2", (2, 4, 4), "yu-cleghorn-3node"),
    ("hermite_mesh1", (1, 2, 2), "hermite-2node"),
    ("hermite_mesh2", (2, 4, 4), "hermite-2node"),
    ("ours_10_10_10", (10, 10, 10), "yu-cleghorn-3node"),
)


def _table3_columns(case1) -> dict:
    from exudyn_models.frequencies import exudyn_frequencies

    angles = np.radians([0.0, 90.0])
    cols = {}
    for label, mesh, element in TABLE3_MESHES:
        omega, _ = natural_frequencies(ReducedSystem(case1.with_mesh(mesh), element), angles, 10)
        cols[label] = omega / (2 * np.pi)
    cols["exudyn_8"] = exudyn_frequencies(case1, angles, 10, 8)
    return cols


def _table3_rows(tables, cols) -> list[Table3Row]:
    rows = []
    for i, key in enumerate(("phi2_deg_0", "phi2_deg_90")):
        t = tables["table3"][key]
        for m in range(10):
            p1, p2, an = t["mesh1"][m], t["mesh2"][m], t["ansys"][m]
            o1, o2 = cols["ours_mesh1"][i, m], cols["ours_mesh2"][i, m]
            h2, o10, ex = cols["hermite_mesh2"][i, m], cols["ours_10_10_10"][i, m], cols["exudyn_8"][i, m]
            rows.append(
                Table3Row(
                    phi2_deg=int(key.split("_")[-1]),
                    mode=m + 1,
                    paper_mesh1=p1,
                    ours_mesh1=o1,
                    paper_mesh2=p2,
                    ours_mesh2=o2,
                    hermite_mesh1=cols["hermite_mesh1"][i, m],
                    hermite_mesh2=h2,
                    ansys=an,
                    ours_10_10_10=o10,
                    exudyn_8=ex,
                    d_ours_mesh2_pct=100 * (o2 / p2 - 1),
                    d_hermite_mesh2_pct=100 * (h2 / p2 - 1),
                    d_ours10_ansys_pct=100 * (o10 / an - 1),
                    d_exudyn_ours10_pct=100 * (ex / o10 - 1),
                )
            )
    return rows


def table3(report, tables) -> None:
    rows = _table3_rows(tables, _table3_columns(report.mechs["case1"]))
    report.writer.write_csv("table3.csv", Table3Row, rows)
    max_dev = max(
        max(abs(r.ours_mesh1 - r.paper_mesh1) for r in rows),
        max(abs(r.ours_mesh2 - r.paper_mesh2) for r in rows),
    )
    max_ansys = max(abs(r.ours_10_10_10 / r.ansys - 1) for r in rows)
    herm = max(abs(r.d_hermite_mesh2_pct) for r in rows)
    report.check(
        "Table 3, mesh 1 and mesh 2 (20 values each)",
        "printed digit, 0.0005 Hz",
        f"max {max_dev:.4f} Hz",
        max_dev <= 0.0005 + 1e-9,
        NUMBER,
    )
    report.check(
        "Table 3 against ANSYS (10/10/10 elements)",
        "1 % (different element)",
        f"max {100 * max_ansys:.2f} %",
        max_ansys <= 0.01,
        NUMBER,
    )
    md = [
        "### Table 3: natural frequencies of case 1 (Hz)",
        "",
        "fem_core with the paper's element on the paper's meshes reproduces every printed value; the "
        "two-node Hermite element on the same meshes shows what the quintic element buys (up to "
        f"{herm:.1f} % at mesh 2); Exudyn (8 ANCF elements per link) is compared with fem_core on 10/10/10.",
        "",
        "| phi2 | mode | paper mesh 2 | ours mesh 2 | Hermite mesh 2 | ANSYS | ours 10/10/10 | Exudyn 8 | "
        "ours-paper % | Hermite-paper % | ours10-ANSYS % | Exudyn-ours10 % |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        md.append(
            f"| {r.phi2_deg} | {r.mode} | {r.paper_mesh2:.3f} | {r.ours_mesh2:.3f} | {r.hermite_mesh2:.3f} | "
            f"{r.ansys:.3f} | {r.ours_10_10_10:.3f} | {r.exudyn_8:.3f} | {r.d_ours_mesh2_pct:+.4f} | "
            f"{r.d_hermite_mesh2_pct:+.3f} | {r.d_ours10_ansys_pct:+.3f} | {r.d_exudyn_ours10_pct:+.4f} |"
        )
    md += ["", "Mesh 1 columns and everything else: `table3.csv`.", ""]
    report.writer.add(TITLE, "\n".join(md))


def _table4_rows(t4, cos, sin) -> list[Table4Row]:
    rows = []
    for m in range(33):
        values = {"order": m}
        for j, key in enumerate(("f1", "f2")):
            values |= {
                f"{key}_cos_paper": t4[f"{key}_cos"][m],
                f"{key}_cos_ours": abs(cos[m, j]),
                f"{key}_sin_paper": t4[f"{key}_sin"][m],
                f"{key}_sin_ours_same_order": abs(sin[m, j]),
                f"{key}_sin_ours_next_order": abs(sin[m + 1, j]),
            }
        rows.append(Table4Row(**values))
    return rows


def _max_dev(rows, a: str, b: str) -> float:
    return max(abs(r.harmonic(k, a) - r.harmonic(k, b)) for r in rows for k in ("f1", "f2"))


def table4(report, tables) -> None:
    sweep = eigen_sweep(ReducedSystem(report.mechs["case1"]), report.profile.table4_samples, 2)
    cos, sin = sweep.harmonics_hz(34)
    rows = _table4_rows(tables["table4"], cos, sin)
    report.writer.write_csv("table4.csv", Table4Row, rows)
    cos_dev = _max_dev(rows[1:], "cos_paper", "cos_ours")
    mean_dev = _max_dev(rows[:1], "cos_paper", "cos_ours")
    shifted = _max_dev(rows[1:], "sin_paper", "sin_ours_next_order")
    same = _max_dev(rows[1:], "sin_paper", "sin_ours_same_order")
    report.check(
        "Table 4 cosine harmonics, orders 1-32",
        "0.006 Hz (printed 3 decimals)",
        f"max {cos_dev:.4f} Hz",
        cos_dev <= 0.006,
        NUMBER,
    )
    report.check(
        "Table 4 means (order 0)", "0.03 Hz (printed to 0.1 Hz)", f"max {mean_dev:.3f} Hz", mean_dev <= 0.03, NUMBER
    )
    report.check(
        "Table 4 sine column = our next order (shifted by one)",
        "0.0035 Hz",
        f"max {shifted:.4f} Hz (same order: {same:.2f} Hz off)",
        shifted <= 0.0035 and same > 0.9,
        NUMBER,
    )
    md = [
        "### Table 4: harmonics of the first two frequencies over the cycle (case 1, Hz)",
        "",
        f"The cosine column matches order by order (max {cos_dev:.4f} Hz). The printed sine column is shifted "
        f"by one order: the paper's row m is our order m + 1 (max {shifted:.4f} Hz), and our first sine "
        f"harmonics, {abs(sin[1, 0]):.3f} Hz (f1) and {abs(sin[1, 1]):.3f} Hz (f2), are missing from it.",
        "",
        "| order | f1 cos paper | f1 cos ours | f1 sin paper | f1 sin ours, same order | f1 sin ours, next order |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows[:11]:
        md.append(
            f"| {r.order} | {r.f1_cos_paper:.3f} | {r.f1_cos_ours:.3f} | {r.f1_sin_paper:.3f} | "
            f"{r.f1_sin_ours_same_order:.3f} | {r.f1_sin_ours_next_order:.3f} |"
        )
    md += ["", "Orders 0-32 for both frequencies: `table4.csv`.", ""]
    report.writer.add(TITLE, "\n".join(md))


def fig5(report) -> None:
    prof = report.profile
    md = ["### Fig. 5 analogue: natural frequencies over the crank cycle", ""]
    for name in report.cases:
        curves = crosscheck.frequency_curves(report.mechs[name], prof.fig5_modes, prof.fig5_samples, prof.marker_angles)
        png = plots.frequencies_over_cycle(
            np.array(curves["phi2_deg"]),
            np.array(curves["fem_core_hz"]),
            report.writer.figure(f"fig5_{name}.png"),
            f"{name}: fem_core (lines, 8 elements per link) and Exudyn (markers, 8 ANCF per link)",
            markers=(np.array(curves["exudyn_phi2_deg"]), np.array(curves["exudyn_hz"]), "Exudyn"),
            formats=report.writer.figure_formats,
        )
        report.data.setdefault("frequency_curves", {})[name] = curves
        md.append(f"![{name}]({png.name})")
    md.append("")
    report.writer.add(TITLE, "\n".join(md))
