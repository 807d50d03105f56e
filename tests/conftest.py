import pytest

from compare.reference import paper_tables
from fem_core.assembly import ReducedSystem
from fem_core.mechanism import load_mechanism


@pytest.fixture(scope="session")
def tables():
    return paper_tables()


@pytest.fixture(scope="session")
def case1():
    return load_mechanism("case1")


@pytest.fixture(scope="session")
def case1_mesh2(case1):
    return ReducedSystem(case1.with_mesh((2, 4, 4)))


# Run the end-to-end report first: under pytest-xdist (the README's `-n 2`) its file goes to one
# worker at the start, and the other worker takes every other file meanwhile; last, it would
# run alone for minutes after the rest had finished.
FIRST = ("test_report.py",)


def pytest_collection_modifyitems(items):
    items.sort(key=lambda item: item.path.name not in FIRST)
