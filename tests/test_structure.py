"""The code's structure (issue 10, section 2; issue 19): numerics load neither matplotlib nor
Exudyn, every module is importable by its dotted name, no package's modules import each other in
a circle (function-local imports included), no module is over 500 lines and no function over 80
(60 in the command line), the settings travel as fem_core.settings records
(no exceptions since issue 19), and Hill's method and Floquet answer in the same result type."""

import ast
import importlib
import pkgutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("fem_core", "exudyn_models", "compare")


def modules(package: str) -> list[str]:
    pkg = importlib.import_module(package)
    return [package] + [m.name for m in pkgutil.walk_packages(pkg.__path__, package + ".")]


def test_importing_fem_core_loads_neither_matplotlib_nor_exudyn():
    code = (
        "import sys, fem_core, fem_core.stability, fem_core.stability.analysis, fem_core.eigen; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('matplotlib', 'exudyn')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("package", PACKAGES)
def test_every_module_is_importable_by_its_dotted_name(package):
    for name in modules(package):
        if name.endswith("__main__"):
            continue
        module = importlib.import_module(name)
        parent, _, child = name.rpartition(".")
        if parent:  # the package attribute is the module, not a function shadowing it
            assert getattr(importlib.import_module(parent), child) is module, name


def _project_imports(path: Path, name: str) -> set[str]:
    """The project's modules that ``name`` imports anywhere in its file (function-local and
    TYPE_CHECKING imports included), with the packages whose ``__init__`` such an import runs."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            for alias in node.names:
                candidate = f"{base}.{alias.name}"
                out.add(candidate if importlib.util.find_spec(base) and _is_module(candidate) else base)
        elif isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
    # importing a.b.c runs a/b/__init__.py too, unless a.b is being imported already (an ancestor)
    ancestors = {name.rsplit(".", k)[0] for k in range(1, name.count(".") + 1)}
    for module in list(out):
        parts = module.split(".")
        out.update(p for p in (".".join(parts[:k]) for k in range(1, len(parts))) if p not in ancestors)
    return {m for m in out if m.split(".")[0] in PACKAGES and m != name}


def _is_module(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ModuleNotFoundError, ValueError):
        return False


def test_no_package_has_an_import_circle():
    graph = {}
    for package in PACKAGES:
        for name in modules(package):
            spec = importlib.util.find_spec(name)
            graph[name] = _project_imports(Path(spec.origin), name)
    state = {}

    def visit(node, path):
        state[node] = "open"
        for nxt in graph.get(node, ()):
            if state.get(nxt) == "open":
                raise AssertionError(" -> ".join([*path, node, nxt]))
            if nxt in graph and nxt not in state:
                visit(nxt, [*path, node])
        state[node] = "done"

    for node in graph:
        if node not in state:
            visit(node, [])


def test_no_module_over_500_lines_and_no_function_over_80_in_any_package():
    # Every package within the limits since issue 19 emptied the list of exceptions.
    long_modules, long_functions = set(), set()
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            text = path.read_text()
            name = path.relative_to(ROOT).as_posix()
            if text.count("\n") > 500:
                long_modules.add(name)
            for node in ast.walk(ast.parse(text)):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.end_lineno - node.lineno + 1 > 80:
                    long_functions.add(f"{name}:{node.name}")
    assert long_modules == set()
    assert long_functions == set()


#: The command line's functions stay shorter still (issue 19): a command reads as a list of steps.
CLI_FUNCTION_LINES = 60


def test_no_command_line_function_over_60_lines():
    long = []
    for path in sorted((ROOT / "compare" / "cli").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                if node.end_lineno - node.lineno + 1 > CLI_FUNCTION_LINES:
                    long.append(f"{path.name}:{node.name}")
    assert long == []


def test_settings_travel_as_typed_records():
    """fem_core.settings is the one form of the modal method's settings: no module keeps a second
    copy of the paper's preset or builds an analysis from loose truncation arguments."""
    import inspect

    from fem_core.settings import PAPER, REFERENCE
    from fem_core.stability.analysis import stability_analysis

    assert list(inspect.signature(stability_analysis).parameters) == [
        "system",
        "settings",
        "modal",
        "speed_range",
        "progress",
    ]
    assert PAPER.truncations() == {"modes": 2, "n_fft": 1024, "harmonics": 33, "coef_harmonics": 16}
    assert (REFERENCE.modes, REFERENCE.coef_harmonics) == (10, 64)
    assert importlib.util.find_spec("fem_core.stability.presets") is None


def test_hill_and_floquet_answer_alike_on_mathieu():
    from fem_core.stability import Floquet, HarmonicBalance, PeriodicSystem
    from fem_core.stability.results import StabilityResult

    # the Mathieu equation y'' + (a - 2 q cos 2t) y = 0 in the form of eq. (32), q = 1
    n, q = 64, 1.0
    phi = 2 * np.pi * np.arange(n) / n
    system = PeriodicSystem(np.full((n, 1, 1), 0.25), np.zeros((n, 1, 1)), (-(q / 2) * np.cos(phi))[:, None, None])
    # a = 1 / w^2 = 1: inside the first tongue (b_1(1) = -0.11 < a < a_1(1) = 1.86); a = 2.5:
    # stable, between a_1(1) and b_2(1) = 3.92 (scipy.special.mathieu_a / mathieu_b)
    speeds = [1.0, 2.5**-0.5]
    results = []
    for method in (HarmonicBalance(), Floquet()):
        result = method.stability(system, speeds)
        assert isinstance(result, StabilityResult)
        results.append(result.growth_per_revolution)
    # Hill's method and Floquet agree (1e-6 relative, the README's tolerance)
    np.testing.assert_allclose(results[0], results[1], rtol=1e-6, atol=1e-9)
    assert results[1][0] > 0.1 and results[1][1] < 1e-9
