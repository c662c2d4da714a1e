"""Fixtures shared across the test packages."""

import pytest


@pytest.fixture(scope="session")
def toy_data(tmp_path_factory):
    """The toy trajectory dataset (tests/train/toydata.py), written once per session; the
    training and evaluation tests and their subprocesses only read it."""
    from tests.train.toydata import write_toy_dataset

    return write_toy_dataset(tmp_path_factory.mktemp("toy"))


# Files that train in subprocesses or at length go first: with `-n 2 --dist loadfile` the last
# file a worker takes sets the suite's tail.
FIRST = ("tests/train/test_parallel.py", "tests/train/test_perception.py",
         "tests/eval/test_perception.py")


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(FIRST)}
    items.sort(key=lambda it: rank.get(it.nodeid.split("::")[0], len(FIRST)))
