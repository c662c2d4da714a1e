"""Fixtures shared across the test packages."""

import pytest


@pytest.fixture(scope="session")
def toy_data(tmp_path_factory):
    """The toy trajectory dataset (tests/train/toydata.py), written once per session; the
    training and evaluation tests and their subprocesses only read it."""
    from tests.train.toydata import write_toy_dataset

    return write_toy_dataset(tmp_path_factory.mktemp("toy"))
