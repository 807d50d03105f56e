"""Section 9: for the designer. The forced response of case 1 and of the steel crank-rocker
against the full Exudyn model, a design map of the steel crank-rocker over its coupler thickness,
the ranges that survive 1 % damping, and how to read a map (docs/formulation.md sections 21-23)."""

from __future__ import annotations

import numpy as np

from ... import plots
from ..rows import ForcedResponseRow

NUMBER = "9"
TITLE = "9 For the designer"

STEEL = "steel-crank-rocker"
#: the forced-response cross-check passes where the deflection is below this share of the link's
#: length (the linear theory's range), within :data:`RESPONSE_TOLERANCE`
SMALL_DEFLECTION = 0.005
RESPONSE_TOLERANCE = 0.05
MAP_DAMPING_RATIO = 0.01


def _response_tasks(report) -> dict:
    """The full Exudyn model's forced-response runs of the profile's points, by case: [(speed,
    beta, SpeedTask)]."""
    from compare.crosscheck import forced_settings
    from exudyn_models.tasks import SpeedTask
    from fem_core.mechanism import load_mechanism

    out = {}
    for name, points in report.profile.designer_response_points.items():
        if name not in report.cases and name != STEEL:
            continue
        mech = report.mechs.get(name) or load_mechanism(name)
        settings = {
            beta: forced_settings(beta, revolutions=2, ramp_revolutions=2.0, settle_revolutions=1.0)
            for beta in {b for _, b in points}
        }
        out[name] = [(float(w), beta, SpeedTask(mech, float(w), settings[beta])) for w, beta in points]
    return out


def response_runs(report, stop) -> dict:
    """The forced-response runs of every case in one sweep through the report's executor
    (records in ``designer_sweep.jsonl``, resumable): their records by case, in the points'
    order. Needs nothing of the other stages, so the report starts it first."""
    from compare.sweep import run_sweep
    from exudyn_models.tasks import run_task

    by_case = _response_tasks(report)
    tasks = [task for runs in by_case.values() for _, _, task in runs]
    records = iter(
        run_sweep(
            run_task,
            tasks,
            results=report.writer.results_file("designer_sweep.jsonl"),
            executor=report.executor,
            stop=stop,
        )
    )
    return {name: [next(records) for _ in runs] for name, runs in by_case.items()}


def _fem_core_responses(inputs) -> list:
    """fem_core's periodic response (10 modes, H = 64) of one case at its points [(speed, beta)]:
    per point (the response, the same measured at the full model's nodes). A task for the
    executor: it needs nothing of the other stages."""
    from compare.crosscheck import exudyn_nodes
    from fem_core.assembly import ReducedSystem
    from fem_core.response import ViscousDamping, forced_response, response_model
    from fem_core.settings import REFERENCE

    _, mech, points = inputs  # (the case's name in the report, its mechanism, its points)
    system = ReducedSystem(mech)
    model = response_model(system, REFERENCE.model, 64, sample_points=exudyn_nodes(mech))
    fine = response_model(system, modal=model.modal, harmonics=64)
    out = []
    for w, beta in points:
        damping = ViscousDamping.stiffness_proportional(model.modal, beta) if beta else None
        out.append((forced_response(fine, [w], damping), forced_response(model, [w], damping)))
    return out


def response_models(report, stop) -> dict:
    """:func:`_fem_core_responses` of every case through the report's executor, by case."""
    from compare.sweep import TaskError

    inputs = [
        (name, runs[0][2].mechanism, tuple((w, beta) for w, beta, _ in runs))
        for name, runs in _response_tasks(report).items()
    ]
    out = {}
    for (name, _, _), result in report.executor.map_unordered(_fem_core_responses, inputs):
        if isinstance(result, TaskError):
            raise RuntimeError(f"fem_core's forced response of {name}: {result.message}")
        out[name] = result
    return out


def _response_rows(name: str, runs, records, responses) -> list[ForcedResponseRow]:
    """fem_core's ``responses`` (:func:`_fem_core_responses`) against the full Exudyn model's
    per-link peaks at ``runs`` [(speed, beta, task)], whose ``records`` are done."""
    from compare.crosscheck import forced_comparison
    from exudyn_models.records import SpeedRecord

    rows = []
    for (_, beta, _), record, (fine, at_nodes) in zip(runs, records, responses, strict=True):
        for c in forced_comparison(fine, at_nodes, [SpeedRecord.from_json(record)]):
            rows.append(
                ForcedResponseRow(
                    case=name,
                    speed_rad_s=c.speed,
                    damping_beta_s=beta,
                    link=c.link,
                    fem_core_m=c.fem_core_at_nodes,
                    exudyn_m=c.exudyn,
                    difference_pct=100.0 * c.difference,
                    exudyn_deflection_pct_of_length=100.0 * c.deflection_ratio,
                    status=c.status,
                )
            )
    return rows


def _response_markdown(rows: list[ForcedResponseRow]) -> list[str]:
    md = [
        "### Forced response against the full Exudyn model",
        "",
        "The periodic elastic response of the linear equations to the rigid-body inertia loading (section 23 "
        "of docs/formulation.md: 10 modes, H = 64 harmonics, measured at the full model's nodes) against the "
        "full nonlinear Exudyn model's peak deflection from each link's chord (512 samples per revolution, "
        "after the ramp-up). Where the ramp-up's free vibration would not decay, both sides carry the same "
        "beta K damping.",
        "",
        "| case | rad/s | beta (s) | link | fem_core (mm) | Exudyn (mm) | difference | deflection / length |",
        "|---|---:|---:|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        md.append(
            f"| {r.case} | {r.speed_rad_s:g} | {r.damping_beta_s:g} | {r.link} | {1e3 * r.fem_core_m:.4g} | "
            f"{1e3 * r.exudyn_m:.4g} | {r.difference_pct:+.2f} % | {r.exudyn_deflection_pct_of_length:.3f} % |"
        )
    md += [
        "",
        f"Below {100 * SMALL_DEFLECTION:g} % of a link's length the two agree within the check's "
        f"{100 * RESPONSE_TOLERANCE:g} %; beyond it the difference grows with the deflection: that is the "
        "geometric nonlinearity the linear theory leaves out.",
        "",
    ]
    return md


def forced_response_check(report, runs, models) -> None:
    """``runs``, ``models``: the :class:`~compare.report.background.Background` of
    :func:`response_runs` and :func:`response_models`."""
    by_case, records, responses = _response_tasks(report), runs.result(), models.result()
    rows = []
    for name, case_runs in by_case.items():
        rows += _response_rows(name, case_runs, records[name], responses[name])
    report.writer.write_csv("forced_response_crosscheck.csv", ForcedResponseRow, rows)
    small = [r for r in rows if r.status == "ok" and r.exudyn_deflection_pct_of_length < 100 * SMALL_DEFLECTION]
    failed = [r for r in rows if r.status != "ok"]
    worst = max((abs(r.difference_pct) for r in small), default=float("nan"))
    report.check(
        "Forced response: peak deflection per link against the full Exudyn model (below 0.5 % of length)",
        f"{100 * RESPONSE_TOLERANCE:g} %",
        f"max {worst:.2f} % over {len(small)} link-speeds" + (f"; {len(failed)} failed runs" if failed else ""),
        bool(small) and worst <= 100 * RESPONSE_TOLERANCE and not failed,
        NUMBER,
    )
    report.writer.add(TITLE, "\n".join(_response_markdown(rows)))


def _map_inputs(report):
    from fem_core.mechanism import load_mechanism

    values, speeds = report.profile.designer_map
    grid = np.linspace(speeds[0], speeds[1], report.profile.designer_map_speeds)
    vary = [("coupler.thickness", np.linspace(values[0], values[1], report.profile.designer_map_values))]
    return load_mechanism(STEEL), vary, grid


def _map_model(inputs):
    """The map's modal model, as ``fourbar design-map`` chooses it (a task for the executor)."""
    from fem_core.design import converge_map_modes

    mech, vary, grid = inputs
    return converge_map_modes(mech, vary, grid, damping_ratio=MAP_DAMPING_RATIO)


def map_runs(report, stop):
    """The design map's model (one task) and then its designs, through the report's executor
    (records in ``design_map.jsonl``, resumable): (its inputs (mechanism, vary, speeds), MapModel,
    DesignMap). Needs nothing of the other stages, so the report starts it first."""
    from compare.design_map import design_maps
    from compare.sweep import SweepStopped, TaskError
    from fem_core.design import MAP_ANALYSIS, MapSettings

    inputs = _map_inputs(report)
    done = list(report.executor.map_unordered(_map_model, [inputs]))
    if stop.is_set() or not done:  # cancelled meanwhile (an error or Ctrl-C elsewhere): no designs
        raise SweepStopped("stopped before the design map's designs")
    ((_, model),) = done
    if isinstance(model, TaskError):
        raise RuntimeError(f"the design map's modal model: {model.message}")
    analysis = MAP_ANALYSIS.with_modes(model.modes, model.coef_harmonics)
    settings = MapSettings(analysis, damping_ratio=MAP_DAMPING_RATIO)
    mech, vary, grid = inputs
    (dmap,), _ = design_maps(
        mech, vary, grid, settings, report.executor, report.writer.results_file("design_map.jsonl"), stop=stop
    )
    return inputs, model, dmap


def design_map(report, runs) -> None:
    """``runs``: the :class:`~compare.report.background.Background` of :func:`map_runs`."""
    (mech, _, grid), model, dmap = runs.result()
    values, (lo, hi) = report.profile.designer_map
    png = plots.design_map(
        dmap,
        report.writer.figure("design_map_steel.png"),
        f"{STEEL}: growth with {100 * MAP_DAMPING_RATIO:g} % modal damping, coupler thickness 2-8 mm",
        formats=report.writer.figure_formats,
    )
    report.writer.write_json("design_map_steel.json", dmap.to_json())
    judged = dmap.resolved
    limits = dmap.safe_limits()
    report.data["design_map_steel"] = {
        "coupler_thickness_m": dmap.values.tolist(),
        "safe_up_to_rad_s": limits,
        "damping_ratio": MAP_DAMPING_RATIO,
        "model": model.as_dict(),
    }
    candidates = [(v, lim) for v, lim in zip(dmap.values, limits, strict=True) if lim is not None]
    best = max(candidates, key=lambda t: t[1], default=None)
    report.info(
        "Design map, steel crank-rocker over coupler thickness (1 % damping)",
        "-",
        f"{dmap.values.size} x {grid.size} cells, {100 * np.mean(dmap.safe):.1f} % safe"
        + ("" if best is None else f"; safe from {lo:g} up to {best[1]:.0f} rad/s at {1e3 * best[0]:.2f} mm"),
        NUMBER,
    )
    report.info("Design map's modal model (the model sequence, as `fourbar design-map`)", "-", model.describe(), NUMBER)
    strengths = sorted({link.yield_strength for link in mech.links if getattr(link, "yield_strength", None)})
    yield_text = " / ".join(f"{y / 1e6:g} MPa" for y in strengths) or "(no)"
    md = [
        "### Design map: the steel crank-rocker over its coupler thickness",
        "",
        f"![design map]({png.name})",
        "",
        f"Floquet growth per revolution with a modal damping ratio of {100 * MAP_DAMPING_RATIO:g} % over crank "
        f"speed ({lo:g}-{hi:g} rad/s, {grid.size} speeds) and coupler thickness ({1e3 * values[0]:g}-"
        f"{1e3 * values[1]:g} mm, {dmap.values.size} designs), each design analysed anew "
        f"(`fourbar design-map {STEEL} --vary coupler.thickness={values[0]:g}:{values[1]:g}:"
        f"{dmap.values.size} --speed-range {lo:g}:{hi:g}:{grid.size} --damping-ratio {MAP_DAMPING_RATIO:g}`). "
        f"Its model: {model.describe()}. "
        f"{int((~judged).sum())} cells have no verdict. The highest speed up to which each design stays safe "
        f"(stable, peak stress below the {yield_text} yield strength, deflection below 1 % of every link's "
        "length) is in `design_map_steel.json`.",
        "",
        "**How to read a map.** White is stable at that speed and design; colour is the growth of a small "
        "disturbance per crank revolution (ln max|mu|; 0.1 means 10 % per revolution), on a log scale, so the "
        "faint narrow tongues matter little and the dark regions are violent. The dots are the undamped "
        "harmonic-balance critical speeds, the exact edges of the tongues, of period 2 pi (dark) and 4 pi "
        "(light); with damping the coloured region shrinks inside them. The red contour is where the forced "
        "response's bending stress reaches the yield strength, the blue one where a link deflects by 1 % of "
        "its length (the linear theory's edge); the green region is safe on all three counts. A design is good "
        "for a speed range when a horizontal line through it stays green over that range. The colours are "
        "samples: a band narrower than the speed spacing can fall between them, so check a chosen design with "
        "`fourbar critical-speeds`, which scans every interval.",
        "",
    ]
    report.writer.add(TITLE, "\n".join(md))


def surviving_ranges(report) -> None:
    rows = report.suppression_rows or []
    md = ["### Unstable ranges that survive 1 % damping", ""]
    if not rows:
        report.writer.add(TITLE, "\n".join(md + ["(section 8 did not run)", ""]))
        return
    md += ["| case | ranges | survive 1 % | the widest survivors (rad/s) |", "|---|---:|---:|---|"]
    for name in report.cases:
        mine = [r for r in rows if r.case == name]
        survive = [r for r in mine if r.survives_1_pct]
        widest = sorted(survive, key=lambda r: -((np.inf if r.upper_rad_s is None else r.upper_rad_s) - r.lower_rad_s))
        text = (
            ", ".join(
                f"{r.lower_rad_s:.1f}-{'unbounded' if r.upper_rad_s is None else f'{r.upper_rad_s:.1f}'}"
                for r in widest[:3]
            )
            or "none"
        )
        md.append(f"| {name} | {len(mine)} | {len(survive)} | {text} |")
    md += ["", "Section 8 lists every range with the damping ratio that suppresses it (`damping_thresholds.csv`).", ""]
    report.writer.add(TITLE, "\n".join(md))
