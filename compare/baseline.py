"""Regression baselines for element formulations: ``fourbar baseline save`` and ``fourbar regress``.

A baseline holds the numbers the report checks that an element formulation determines,
computed on a fine regression mesh (:data:`REGRESSION_MESH`, where discretisations agree closely):

* ``frequencies``: the first four natural frequencies (Hz) of every paper case at phi2 = 0, 90 deg;
* ``harmonics``: cosine and sine harmonics (orders 0-8, Hz) of case 1's first two frequencies;
* ``critical_speeds``: case 2's critical speeds of period 2 pi and 4 pi in Table 5's window
  (rad/s; harmonic balance with the paper's settings);
* ``growth_rates``: Floquet growth per revolution (paper's settings) at fixed speeds of cases 1, 3, 4.

Each value carries its measured round-off (docs/formulation.md section 6.2): ``baseline save``
computes every quantity again under :data:`PERTURBATIONS`, changes that move nothing but
round-off (the other eigensolver for every eigen sweep and frequency; two BLAS threads, another
reduction order; the other Floquet kernel), and stores the largest difference per value as its
``spread``, with the provenance of the machine (numpy, scipy, the BLAS and its kernel, the Floquet
kernel, numba, the CPU, Python).

``regress`` recomputes them with an element from the registry and compares them with the baseline
of that element if there is one, else with the reference baseline (the paper's element). A value
passes if |now - baseline| <= max(declared tolerance, :data:`SPREAD_FACTOR` x its spread). The
declared tolerances are per quantity (:data:`TOLERANCES`): ``same`` when the element is the
baseline's own (at least 100 times the round-off measured across BLAS kernels and thread counts,
far below any change of formulation: a 0.1 % stiffer element moves the frequencies by 5e-4),
``other`` when a different formulation is compared with the reference (its discretisation
difference on the regression mesh; the two-node Hermite element measures 2.6e-4, 5.1e-5 Hz,
1.0e-6 and 3.2e-5 against 3e-4, 1e-4 Hz, 1e-5 and 1e-4; no spread allowance: another
formulation's difference is not round-off). A new element registered in :mod:`fem_core.elements`
needs nothing else. An element with other physics (shear deformation and rotary inertia) against
an Euler-Bernoulli baseline is split: its Euler-Bernoulli limit is held to ``other``, and its
move from that limit is reported as the physics' (:func:`regress`).
"""

from __future__ import annotations

import contextlib
import itertools
import json
import platform
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from fem_core.assembly import ReducedSystem
from fem_core.eigen import eigen_sweep, natural_frequencies
from fem_core.elements import DEFAULT_ELEMENT, get_element
from fem_core.errors import FourbarInputError
from fem_core.fourier import sample_angles
from fem_core.mechanism import BUILTIN_CASES, load_mechanism
from fem_core.settings import PAPER, ModelSettings
from fem_core.stability import Floquet, PeriodicSystem
from fem_core.stability.analysis import stability_analysis
from fem_core.stability.kernel import kernel_name, numba_available, use_kernel
from fem_core.threads import blas_threads

from .versions import installed_version

REGRESSION_MESH = (8, 16, 16)
#: Where ``fourbar baseline save`` writes, relative to the working folder; ``regress`` looks
#: there first, then in the baselines shipped with the package (the paper element's).
DEFAULT_BASELINE_DIR = Path("results") / "baseline"
TABLE5_WINDOW = (28.0, 48.0)  # rad/s
GROWTH_SPEEDS = {"case1": (119.5, 181.2, 241.6), "case3": (102.6, 177.6), "case4": (110.0, 120.0, 132.4)}
N_FFT = 512
#: The baseline's analysis: the paper's truncations at N_FFT angles; its critical speeds only.
SETTINGS = PAPER.with_model(ModelSettings(modes=2, n_fft=N_FFT)).without_scan()
QUANTITIES = ("frequencies", "harmonics", "critical_speeds", "growth_rates")

#: (relative, absolute) declared tolerance per quantity; a value passes if |now - baseline| <=
#: max(abs + rel |baseline|, SPREAD_FACTOR x its stored spread). 'same' is at least 100 times the
#: largest change measured on the unchanged tree under three OpenBLAS kernels (Haswell,
#: Sandybridge, Prescott) and 1-2 threads: frequencies 2.9e-13 relative, harmonics 1.4e-11 Hz,
#: critical speeds 6.6e-13 relative, growth rates 2.3e-9 relative (docs/formulation.md 6.2).
TOLERANCES = {
    "same": {
        "frequencies": (1e-9, 0.0),
        "harmonics": (0.0, 1e-8),
        "critical_speeds": (1e-8, 0.0),
        "growth_rates": (1e-6, 1e-9),
    },
    "other": {
        "frequencies": (3e-4, 0.0),
        "harmonics": (0.0, 1e-4),
        "critical_speeds": (1e-5, 0.0),
        "growth_rates": (0.0, 1e-4),
    },
}
#: A value may move by this many times the round-off spread stored with it.
SPREAD_FACTOR = 10.0


@dataclass(frozen=True)
class Perturbation:
    """A recomputation that changes round-off and nothing else."""

    name: str
    sweep_method: str = "substructure"  # the eigensolver of every sweep and frequency
    blas_threads: int | None = None  # None: as configured (FOURBAR_BLAS_THREADS, default 1)
    floquet_kernel: str | None = None  # None: as configured (FOURBAR_KERNEL, default numba)


NOMINAL = Perturbation("nominal")
PERTURBATIONS = (
    Perturbation("the dense eigensolver instead of the substructure solver", sweep_method="dense"),
    Perturbation("two BLAS threads (another reduction order)", blas_threads=2),
    Perturbation("the other Floquet kernel (numpy's batched products against numba's loops)", floquet_kernel="other"),
)


def compute_quantities(element: str = DEFAULT_ELEMENT, perturbation: Perturbation = NOMINAL, cases=BUILTIN_CASES):
    """Every baseline quantity with ``element``, as {quantity: {label: [values]}}."""
    get_element(element)
    threads = blas_threads(perturbation.blas_threads) if perturbation.blas_threads else contextlib.nullcontext()
    kernel = perturbation.floquet_kernel
    if kernel == "other":
        kernel = "numpy" if kernel_name() == "numba" else "numba" if numba_available() else None
    with threads, use_kernel(kernel):
        out = {q: {} for q in QUANTITIES}
        for name in cases:
            system = ReducedSystem(load_mechanism(name).with_mesh(REGRESSION_MESH), element)
            _case_quantities(name, system, perturbation.sweep_method, out)
    return out


def _case_quantities(name: str, system: ReducedSystem, method: str, out: dict) -> None:
    if method == "dense":
        omega, _ = natural_frequencies(system, np.radians([0.0, 90.0]), 4, method="dense")
    else:  # the substructure solver goes dense below 33 angles: ask for 64 (0 and 90 deg among them)
        omega = natural_frequencies(system, sample_angles(64), 4, method="substructure")[0][[0, 16]]
    for angle, row in zip((0, 90), omega / (2.0 * np.pi), strict=True):
        out["frequencies"][f"{name} phi2 = {angle} deg"] = row.tolist()
    if name not in ("case1", "case2") and name not in GROWTH_SPEEDS:
        return
    sweep = eigen_sweep(system, N_FFT, SETTINGS.modes, method=method)
    if name == "case1":
        cos, sin = sweep.harmonics_hz(9)
        for j in range(2):
            out["harmonics"][f"case1 f{j + 1} cos"] = cos[:, j].tolist()
            out["harmonics"][f"case1 f{j + 1} sin"] = sin[:, j].tolist()
    modal = SETTINGS.model.build(system, sweep)
    if name == "case2":
        critical = stability_analysis(system, SETTINGS, modal).critical
        lo, hi = TABLE5_WINDOW
        for label, values in (("2pi", critical.period_2pi), ("4pi", critical.period_4pi)):
            out["critical_speeds"][f"case2 {label}"] = values[(values >= lo) & (values <= hi)].tolist()
    if name in GROWTH_SPEEDS:
        speeds = GROWTH_SPEEDS[name]
        growth = (
            Floquet().stability(PeriodicSystem.from_modal(modal, SETTINGS.coef_harmonics), speeds).growth_per_revolution
        )
        for w, g in zip(speeds, growth, strict=True):
            out["growth_rates"][f"{name} at {w:g} rad/s"] = [float(g)]


def measure_spread(nominal: dict, element: str = DEFAULT_ELEMENT, cases=BUILTIN_CASES) -> dict:
    """The largest difference of every value from ``nominal`` under :data:`PERTURBATIONS`, in the
    same layout; None where a perturbation changes the number of values (a critical speed that
    appears or vanishes: its round-off cannot be measured)."""
    spread = {q: {label: [0.0] * len(v) for label, v in labels.items()} for q, labels in nominal.items()}
    for perturbation in PERTURBATIONS:
        other = compute_quantities(element, perturbation, cases)
        for quantity, labels in nominal.items():
            for label, values in labels.items():
                moved = other[quantity].get(label, [])
                if len(moved) != len(values):
                    spread[quantity][label] = [None] * len(values)
                    continue
                row = spread[quantity][label]
                for i, (a, b) in enumerate(zip(values, moved, strict=True)):
                    if row[i] is not None:
                        row[i] = max(row[i], abs(a - b))
    return spread


def provenance() -> dict:
    """What determines round-off on this machine: numpy, scipy, the BLAS and its kernel, the
    Floquet kernel, CPU, Python."""
    import scipy
    from threadpoolctl import threadpool_info

    blas = [
        f"{i.get('internal_api')} {i.get('version')} ({i.get('architecture')})"
        for i in threadpool_info()
        if i.get("user_api") == "blas"
    ]
    return {
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "blas": "; ".join(sorted(set(blas))) or "unknown",
        "floquet_kernel": kernel_name(),
        "numba": installed_version("numba", "not installed"),
        "cpu": _cpu_model(),
        "python": platform.python_version(),
    }


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def save_baseline(element: str = DEFAULT_ELEMENT, out: Path = DEFAULT_BASELINE_DIR, cases=BUILTIN_CASES) -> Path:
    """Compute the quantities, measure their round-off spread, and write ``out/ELEMENT.json``."""
    quantities = compute_quantities(element, NOMINAL, cases)
    data = {
        "element": element,
        "mesh": list(REGRESSION_MESH),
        "n_fft": N_FFT,
        "provenance": provenance(),
        "perturbations": [p.name for p in PERTURBATIONS],
        "quantities": quantities,
        "spread": measure_spread(quantities, element, cases),
    }
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / baseline_file_name(element)
    path.write_text(json.dumps(data, indent=1) + "\n")
    return path


def baseline_file_name(element: str) -> str:
    """``ELEMENT.json``, a plug-in's spec (``path/file.py:Name``) made a plain file name."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", element) + ".json"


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
    names = list(dict.fromkeys([baseline_file_name(element), baseline_file_name(DEFAULT_ELEMENT)]))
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


@dataclass(frozen=True)
class Difference:
    """One value against its baseline: ``allowed`` is max(declared, SPREAD_FACTOR x spread)."""

    quantity: str
    label: str
    index: int
    baseline: float | None
    now: float | None
    difference: float
    declared: float
    spread: float | None = None

    @property
    def allowed(self) -> float:
        return max(self.declared, SPREAD_FACTOR * (self.spread or 0.0))

    @property
    def passed(self) -> bool:
        return self.baseline is not None and self.now is not None and self.difference <= self.allowed

    def as_json(self) -> dict:
        difference = None if self.difference == float("inf") else self.difference
        return {**asdict(self), "difference": difference, "allowed": self.allowed, "passed": self.passed}


@dataclass(frozen=True)
class Regression:
    """What ``regress`` found: every value's difference, and how this machine differs."""

    element: str
    baseline: str
    baseline_element: str
    tolerance_set: str
    tolerances: dict
    differences: list = field(default_factory=list)
    provenance: dict = field(default_factory=dict)  # this machine's
    baseline_provenance: dict = field(default_factory=dict)  # empty for a baseline that has none
    #: the Euler-Bernoulli limit compared with the baseline in place of a shear-deformable element
    limit_element: str | None = None
    physics_moves: list = field(default_factory=list)

    @property
    def regressions(self) -> int:
        return sum(not d.passed for d in self.differences)

    def machine_differences(self) -> list[str]:
        """'key: now (baseline: then)' for each provenance entry that differs."""
        return [
            f"{key}: {value} (baseline: {self.baseline_provenance.get(key, 'not recorded')})"
            for key, value in self.provenance.items()
            if self.baseline_provenance.get(key) != value
        ]

    def as_json(self) -> dict:
        return {
            "element": self.element,
            "baseline": self.baseline,
            "baseline_element": self.baseline_element,
            "tolerance_set": self.tolerance_set,
            "tolerances": self.tolerances,
            "spread_factor": SPREAD_FACTOR,
            "provenance": self.provenance,
            "baseline_provenance": self.baseline_provenance,
            "machine_differences": self.machine_differences(),
            "differences": [d.as_json() for d in self.differences],
            "regressions": self.regressions,
            "limit_element": self.limit_element,
            "physics_moves": [m.as_json() for m in self.physics_moves],
        }


def _differences(base: dict, now: dict, kind: str, cases=BUILTIN_CASES) -> list[Difference]:
    spreads = base.get("spread", {})
    diffs = []
    for quantity, (rel, abs_tol) in TOLERANCES[kind].items():
        for label, ref_values in base["quantities"].get(quantity, {}).items():
            if label.split()[0] not in cases:
                continue
            values = now[quantity].get(label, [])
            # a spread measured with the same element only: another formulation is not round-off
            spread = spreads.get(quantity, {}).get(label, []) if kind == "same" else []
            for i, (b, v, sp) in enumerate(itertools.zip_longest(ref_values, values, spread[: len(ref_values)])):
                if b is None or v is None:  # a critical speed appeared or vanished
                    diffs.append(Difference(quantity, label, i, b, v, float("inf"), 0.0, sp))
                    continue
                diffs.append(Difference(quantity, label, i, b, v, abs(v - b), abs_tol + rel * abs(b), sp))
    return diffs


@dataclass(frozen=True)
class PhysicsMove:
    """One value of a shear-deformable element against its own Euler-Bernoulli limit: the move
    its physics (shear deformation, rotary inertia) makes, not a regression. None where the
    limit and the element have different numbers of values (a critical speed appeared)."""

    quantity: str
    label: str
    index: int
    limit: float | None
    now: float | None

    @property
    def case(self) -> str:
        return self.label.split()[0]

    @property
    def change(self) -> float | None:
        return None if self.limit is None or self.now is None else self.now - self.limit

    @property
    def relative(self) -> float | None:
        change = self.change
        return None if change is None or self.limit == 0.0 else change / abs(self.limit)

    def as_json(self) -> dict:
        return {**asdict(self), "change": self.change, "relative": self.relative}


def _physics_moves(limit: dict, now: dict) -> list[PhysicsMove]:
    out = []
    for quantity, labels in limit.items():
        for label, values in labels.items():
            for i, (a, b) in enumerate(itertools.zip_longest(values, now[quantity].get(label, []))):
                out.append(PhysicsMove(quantity, label, i, a, b))
    return out


def regress(element: str = DEFAULT_ELEMENT, directory: Path | None = None, cases=BUILTIN_CASES) -> Regression:
    """Recompute with ``element`` and compare with the baseline (its own, else the reference's).

    An element with shear deformation compared with an Euler-Bernoulli baseline is split in two
    (docs/formulation.md 3.1): its Euler-Bernoulli limit (the same discretisation) against the
    baseline, held to the tolerances of another formulation, and the element against its limit,
    reported as the physics' move (``physics_moves``), never counted as a regression. The limit is
    extrapolated from the element and its version with the shear and rotary effects / 10
    (:class:`fem_core.timoshenko.EulerBernoulliLimit`)."""
    base = load_baseline(element, directory)
    kind = "same" if base["element"] == element else "other"
    el = get_element(element)
    split = el.shear_deformable and not _is_shear_deformable(base["element"])
    now = compute_quantities(element, cases=cases)
    softened = el.euler_bernoulli_limit() if split else None
    compared = _extrapolated(now, compute_quantities(softened.name, cases=cases), softened.factor) if split else now
    return Regression(
        element=element,
        baseline=base["path"],
        baseline_element=base["element"],
        tolerance_set=kind,
        tolerances=TOLERANCES[kind],
        differences=_differences(base, compared, kind, cases),
        provenance=provenance(),
        baseline_provenance=base.get("provenance", {}),
        limit_element=softened.name if split else None,
        physics_moves=_physics_moves(compared, now) if split else [],
    )


def _extrapolated(now: dict, softened: dict, factor: float) -> dict:
    """The Euler-Bernoulli limit (factor Q_softened - Q_now) / (factor - 1) of every value, from
    the element and its version with the shear and rotary effects / factor (first order in
    both); where the two have different numbers of values, the softened ones as they are."""
    out = {}
    for quantity, labels in softened.items():
        out[quantity] = {}
        for label, values in labels.items():
            moved = now[quantity].get(label, [])
            if len(moved) != len(values):
                out[quantity][label] = list(values)
                continue
            out[quantity][label] = [(factor * a - b) / (factor - 1.0) for a, b in zip(values, moved, strict=True)]
    return out


def _is_shear_deformable(name: str) -> bool:
    try:
        return get_element(name).shear_deformable
    except FourbarInputError:  # a baseline of an element not installed here: say Euler-Bernoulli
        return False
