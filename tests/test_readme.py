"""The README's Python example runs and prints what the README says it prints; its growth rate
agrees with Exudyn's for the same linkage and speed (0.643 per revolution, measured by
`fourbar growth tests/data/steel.toml --speeds 333.9 --method exudyn`)."""

import contextlib
import io
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def python_example() -> str:
    text = README.read_text()
    after = text.split("From Python, the same steps:", 1)[1]
    return after.split("```python\n", 1)[1].split("```", 1)[0]


def test_the_readme_example_prints_what_it_says():
    code = python_example()
    printed = io.StringIO()
    namespace = {}
    with contextlib.redirect_stdout(printed):
        exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102 - our own README
    squash = " ".join(printed.getvalue().split())  # whitespace-insensitive
    assert "[[ 74.865 99.327 218.389] [ 74.317 100.609 249.914]]" in squash
    assert "combination combination 332.741 334.006" in squash
    assert "[0.635] [False]" in squash
    growth = float(namespace["result"].growth_per_revolution[0])
    assert growth == pytest.approx(0.643, rel=0.02)  # Exudyn, 8 ANCF elements per link


def test_the_readme_forced_response_example_prints_what_it_says():
    text = README.read_text().split("## Forced response and stress", 1)[1]
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        exec(compile(code, "README.md", "exec"), {})  # noqa: S102 - our own README
    assert " ".join(printed.getvalue().split()) == "[0.737 5.049] [ 23.2 159.7] [0.093 0.639]"
