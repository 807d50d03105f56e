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
