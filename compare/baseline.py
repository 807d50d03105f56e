"""Regression baselines for element formulations: ``fourbar baseline save`` and ``fourbar regress``.

A baseline holds the numbers the report checks that an element formulation determines,
computed on a fine regression mesh (:data:`REGRESSION_MESH`, where discretisations agree closely):

* ``frequencies``: the first four natural frequencies (Hz) of every paper case at phi2 = 0, 90 deg;
* ``harmonics``: cosine and sine harmonics (orders 0-8, Hz) of case 1's first two frequencies;
* ``critical_speeds``: case 2's critical speeds of period 2 pi and 4 pi in Table 5's window
  (rad/s; harmonic balance with the paper's settings);
* ``growth_rates``: Floquet growth per revolution (paper's settings) at fixed speeds of cases 1, 3, 4.

``regress`` recomputes them with an element from the registry and compares them with the baseline
of that element if there is one, else with the reference baseline (the paper's element). The
tolerances are per quantity (:data:`TOLERANCES`): ``same`` when the element is the baseline's own
(round-off only: any change to the formulation shows), ``other`` when a different formulation is
compared with the reference (its discretisation difference on the regression mesh; the two-node
Hermite element measures 2.6e-4, 5.1e-5 Hz, 1.0e-6 and 3.2e-5 against 3e-4, 1e-4 Hz, 1e-5 and
1e-4). A new element registered in :mod:`fem_core.elements` needs nothing else.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fem_core.assembly import ReducedSystem
from fem_core.eigen import eigen_sweep, natural_frequencies
from fem_core.elements import DEFAULT_ELEMENT, get_element
from fem_core.errors import FourbarInputError
from fem_core.mechanism import BUILTIN_CASES, load_mechanism
from fem_core.modal import modal_model
from fem_core.stability import Floquet, PeriodicSystem
from fem_core.stability.analysis import stability_analysis

REGRESSION_MESH = (8, 16, 16)
#: Where ``fourbar baseline save`` writes, relative to the working folder; ``regress`` looks
#: there first, then in the baselines shipped with the package (the paper element's).
DEFAULT_BASELINE_DIR = Path("results") / "baseline"
TABLE5_WINDOW = (28.0, 48.0)  # rad/s
GROWTH_SPEEDS = {"case1": (119.5, 181.2, 241.6), "case3": (102.6, 177.6), "case4": (110.0, 120.0, 132.4)}
N_FFT = 512

#: (relative, absolute) tolerance per quantity; a value passes if |now - baseline| <= abs + rel |baseline|.
TOLERANCES = {
    "same": {
        "frequencies": (1e-9, 0.0),
        "harmonics": (0.0, 1e-8),
        "critical_speeds": (1e-8, 0.0),
        "growth_rates": (1e-7, 1e-9),
    },
    "other": {
        "frequencies": (3e-4, 0.0),
        "harmonics": (0.0, 1e-4),
        "critical_speeds": (1e-5, 0.0),
        "growth_rates": (0.0, 1e-4),
    },
}


def compute_quantities(element: str = DEFAULT_ELEMENT) -> dict:
    """Every baseline quantity with ``element``, as {quantity: {label: [values]}}."""
    get_element(element)
    out = {"frequencies": {}, "harmonics": {}, "critical_speeds": {}, "growth_rates": {}}
    for name in BUILTIN_CASES:
        system = ReducedSystem(load_mechanism(name).with_mesh(REGRESSION_MESH), element)
        omega, _ = natural_frequencies(system, np.radians([0.0, 90.0]), 4)
        for angle, row in zip((0, 90), omega / (2.0 * np.pi), strict=True):
            out["frequencies"][f"{name} phi2 = {angle} deg"] = row.tolist()
        if name == "case1":
            cos, sin = eigen_sweep(system, N_FFT, 2).harmonics_hz(9)
            for j in range(2):
                out["harmonics"][f"case1 f{j + 1} cos"] = cos[:, j].tolist()
                out["harmonics"][f"case1 f{j + 1} sin"] = sin[:, j].tolist()
        if name == "case2":
            critical = stability_analysis(system, n_fft=N_FFT, scan=False).critical
            lo, hi = TABLE5_WINDOW
            for label, values in (("2pi", critical.period_2pi), ("4pi", critical.period_4pi)):
                out["critical_speeds"][f"case2 {label}"] = values[(values >= lo) & (values <= hi)].tolist()
        if name in GROWTH_SPEEDS:
            periodic = PeriodicSystem.from_modal(modal_model(system, 2, N_FFT), 16)
            speeds = GROWTH_SPEEDS[name]
            growth = Floquet().stability(periodic, speeds).growth_per_revolution
            for w, g in zip(speeds, growth, strict=True):
                out["growth_rates"][f"{name} at {w:g} rad/s"] = [float(g)]
    return out


def save_baseline(element: str = DEFAULT_ELEMENT, out: Path = DEFAULT_BASELINE_DIR) -> Path:
    """Compute and write ``out/ELEMENT.json``."""
    data = {
        "element": element,
        "mesh": list(REGRESSION_MESH),
        "n_fft": N_FFT,
        "quantities": compute_quantities(element),
    }
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{element}.json"
    path.write_text(json.dumps(data, indent=1) + "\n")
    return path


def packaged_baseline_dir():
    """The baselines that ship with the package (the paper element's, committed)."""
    from importlib import resources

    return resources.files("compare").joinpath("data/baseline")


def load_baseline(element: str, directory: Path | None = None) -> dict:
    """The element's own baseline if there is one, else the reference (paper element) baseline.

    ``directory`` None looks in :data:`DEFAULT_BASELINE_DIR` (if it exists) and then in the
    packaged baselines, so that ``fourbar regress`` works from any folder; a given directory
    is the only place looked in."""
    folders = [Path(directory)] if directory is not None else [DEFAULT_BASELINE_DIR, packaged_baseline_dir()]
    names = list(dict.fromkeys([f"{element}.json", f"{DEFAULT_ELEMENT}.json"]))
    for name in names:
        for folder in folders:
            candidate = folder / name
            if candidate.is_file():
                try:
                    data = json.loads(candidate.read_text())
                except json.JSONDecodeError as exc:
                    raise FourbarInputError(f"baseline = {str(candidate)!r}: not valid JSON ({exc})") from None
                data["path"] = str(candidate)
                return data
    where = str(directory) if directory is not None else f"{DEFAULT_BASELINE_DIR} or the packaged baselines"
    raise FourbarInputError(
        f"baseline = {where!r}: no {' or '.join(names)} there (run `fourbar baseline save --element {element}`)"
    )


@dataclass
class Difference:
    quantity: str
    label: str
    index: int
    baseline: float | None
    now: float | None
    difference: float
    allowed: float

    @property
    def passed(self) -> bool:
        return self.baseline is not None and self.now is not None and self.difference <= self.allowed


def regress(element: str = DEFAULT_ELEMENT, directory: Path | None = None) -> dict:
    """Recompute with ``element`` and compare with the baseline: {"baseline", "tolerance_set",
    "differences": [Difference], "regressions": count}."""
    base = load_baseline(element, directory)
    kind = "same" if base["element"] == element else "other"
    now = compute_quantities(element)
    diffs = []
    for quantity, (rel, abs_tol) in TOLERANCES[kind].items():
        for label, ref_values in base["quantities"].get(quantity, {}).items():
            values = now[quantity].get(label, [])
            count = max(len(ref_values), len(values))
            for i in range(count):
                b = ref_values[i] if i < len(ref_values) else None
                v = values[i] if i < len(values) else None
                if b is None or v is None:  # a critical speed appeared or vanished
                    diffs.append(Difference(quantity, label, i, b, v, float("inf"), 0.0))
                    continue
                diffs.append(Difference(quantity, label, i, b, v, abs(v - b), abs_tol + rel * abs(b)))
    return {
        "element": element,
        "baseline": base["path"],
        "baseline_element": base["element"],
        "tolerance_set": kind,
        "tolerances": TOLERANCES[kind],
        "differences": diffs,
        "regressions": sum(not d.passed for d in diffs),
    }
