"""Figures for reports (issue 22): every figure kind renders in PNG, PDF (fonts embedded) and SVG
(glyphs as paths), and its ``_data.csv`` holds the numbers it plotted, in the units on its axes."""

import csv

import numpy as np
import pytest

from compare import plots
from compare.cli import main
from compare.design_map import DesignMap
from compare.figures import FigureFormats, data_path
from fem_core.assembly import ReducedSystem
from fem_core.mechanism import load_mechanism
from fem_core.settings import ModelSettings

ALL = FigureFormats(("png", "pdf", "svg"))


def _check_formats(path):
    """Each format is what its name says: PNG's signature, a PDF with an embedded TrueType font,
    an SVG whose text is drawn as paths (no font needed to show it)."""
    assert path.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    pdf = path.with_suffix(".pdf").read_bytes()
    assert pdf[:5] == b"%PDF-" and b"/FontFile2" in pdf
    svg = path.with_suffix(".svg").read_text()
    assert "<svg" in svg and "<text" not in svg


def _rows(path):
    with data_path(path).open() as f:
        return list(csv.DictReader(f))


def test_frequencies_figure(tmp_path):
    phi = np.linspace(0.0, 360.0, 9)
    freqs = np.column_stack([10.0 + np.sin(np.radians(phi)), 30.0 + phi / 360.0])
    path = plots.frequencies_over_cycle(phi, freqs, tmp_path / "f.png", "t", n_curves=2, formats=ALL)
    _check_formats(path)
    rows = _rows(path)
    mode2 = [float(r["frequency_hz"]) for r in rows if r["series"] == "mode 2"]
    np.testing.assert_allclose(mode2, freqs[:, 1], rtol=1e-9)  # written to 10 digits
    assert set(rows[0]) == {"series", "crank_angle_deg", "frequency_hz"}


def test_mode_shapes_figure_is_drawn_in_mm(tmp_path):
    base = np.array([[0.0, 0.0], [0.1, 0.0]])
    shape = {name: (base, base + [[0.0, 0.0], [0.0, 0.01]]) for name in ("crank", "coupler", "rocker")}
    path = plots.mode_shapes([shape], np.array([12.5]), tmp_path / "m.png", "t", formats=ALL)
    _check_formats(path)
    deformed = [r for r in _rows(path) if r["link"] == "coupler" and r["shape"] == "deformed"]
    assert [float(r["y_mm"]) for r in deformed] == pytest.approx([0.0, 10.0])  # 0.01 m


def test_growth_figure(tmp_path):
    data = plots.GrowthFigure(
        speeds=[100.0, 110.0, 120.0],
        reference=[0.0, 0.5, 0.0],
        paper_method=[0.0, 0.0, 0.0],
        reference_label="reference",
        ranges=[(105.0, 115.0)],
        exudyn=[(110.0, 0.49, 0.01)],
        validity=[(100.0, 1e-3, 0.2, 1.0), (120.0, 2e-2, 0.5, float("nan"))],
    )
    path = plots.growth_and_validity(data, tmp_path / "g.png", "t", formats=ALL)
    _check_formats(path)
    rows = _rows(path)
    exudyn = [r for r in rows if r["series"] == "Exudyn linear-stability"]
    assert float(exudyn[0]["growth_per_revolution"]) == 0.49 and float(exudyn[0]["spread"]) == 0.01
    ranges = [r for r in rows if r["series"].startswith("unstable range")]
    assert (float(ranges[0]["lower_rad_s"]), float(ranges[0]["upper_rad_s"])) == (105.0, 115.0)
    assert [r["bounded"] for r in rows if r["series"] == "full Exudyn model"] == ["True", "failed"]


def test_design_map_figure_reads_the_thickness_in_mm(tmp_path):
    values, speeds = np.array([2e-3, 3e-3]), np.array([10.0, 20.0, 30.0])
    growth = np.array([[0.0, 0.2, 0.0], [0.0, 0.0, 0.1]])
    dmap = DesignMap(
        parameter="coupler.thickness",
        values=values,
        speeds=speeds,
        growth=growth,
        max_multiplier=np.exp(growth),
        critical=[{"2pi": np.array([20.0]), "4pi": np.array([])}, {"2pi": np.array([]), "4pi": np.array([30.0])}],
        lowest_resolved_speed=np.array([5.0, 5.0]),
        failures=[],
    )
    assert plots.parameter_axis("coupler.thickness") == ("coupler thickness (mm)", 1000.0)
    path = plots.design_map(dmap, tmp_path / "d.png", "t", "rpm", 60 / (2 * np.pi), formats=ALL)
    _check_formats(path)
    rows = _rows(path)
    cells = [r for r in rows if r["kind"] == "cell"]
    assert len(cells) == 6 and float(cells[1]["coupler.thickness_mm"]) == pytest.approx(2.0)
    assert float(cells[1]["speed_rpm"]) == pytest.approx(20.0 * 60 / (2 * np.pi))
    assert [r["unstable"] for r in cells] == ["False", "True", "False", "False", "False", "True"]
    assert [r["kind"] for r in rows if r["kind"] != "cell"] == ["critical speed 2pi", "critical speed 4pi"]


def test_chart_and_response_figures_from_the_models(tmp_path):
    from fem_core.modal import modal_model
    from fem_core.response import forced_response, response_model
    from fem_core.response_stability import response_stability
    from fem_core.stability import PeriodicSystem
    from fem_core.stability.chart import stability_chart

    system = ReducedSystem(load_mechanism("steel-crank-rocker"))
    periodic = PeriodicSystem.from_modal(modal_model(system, 2), 16)
    chart = stability_chart(periodic, (150.0, 250.0), np.array([0.5, 1.0]), 33)
    path = plots.stability_chart(chart, tmp_path / "c.png", "t", formats=ALL)
    _check_formats(path)
    rows = _rows(path)
    assert sorted(float(r["speed_rad_s"]) for r in rows if r["kind"] == "critical speed") == pytest.approx(
        sorted(w for _, w, _ in chart.rows_critical()), rel=1e-9
    )
    model = response_model(system, ModelSettings(modes=2))
    speeds = np.array([20.0, 40.0])
    response = forced_response(model, speeds)
    path = plots.forced_response(response, response_stability(model, speeds), tmp_path / "r.png", "t", formats=ALL)
    _check_formats(path)
    coupler = [r for r in _rows(path) if r["link"] == "coupler"]
    np.testing.assert_allclose(
        [float(r["peak_deflection_mm"]) for r in coupler], 1e3 * response.links["coupler"].deflection, rtol=1e-9
    )


def test_commands_take_the_figure_formats_and_refuse_unknown_ones(tmp_path, capsys):
    out = tmp_path / "chart"
    argv = ["chart", "steel-crank-rocker", "--e-steps", "2", "--speed-range", "150:250", "--out", str(out)]
    assert main([*argv, "--figure-format", "pdf,svg", "--json"]) == 0
    capsys.readouterr()
    assert {p.name for p in out.iterdir()} >= {"chart.pdf", "chart.svg", "chart_data.csv"}
    assert not (out / "chart.png").exists()
    assert main([*argv, "--figure-format", "gif"]) == 2
    err = capsys.readouterr().err
    assert "figure-format = 'gif'" in err and "png, pdf, svg" in err and "Traceback" not in err
    assert main([*argv, "--figure-format", "png,"]) == 2  # an empty entry is a typo, not a choice
    assert "figure-format = 'png,'" in capsys.readouterr().err
