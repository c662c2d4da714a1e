"""Fixtures shared across the test packages, and the suite's XLA setting.

The tests run tiny presets, so nearly all their time is XLA compiling; without XLA's
optimisations it compiles 2-3x faster and the whole suite takes half the time (445 s against
942 s of pytest on the 2-core machine, 2026-12-17). The setting is also put in the
environment, for the tests that train in subprocesses. `ESCAPE_TEST_XLA_OPT=1` runs the
suite with the optimisations on, as the CLI and the benchmarks always run. Both workers and
those subprocesses share one compilation cache for the run (652 s of pytest against 850 s
without it, 2026-12-23).
"""

import os
import shutil
import tempfile

import jax
import pytest

os.environ["ESCAPE_COMPILE_CACHE"] = "off"   # the CLI's cache stays out of the tests (test_cli)
if os.environ.get("ESCAPE_TEST_XLA_OPT") != "1":
    os.environ["JAX_DISABLE_MOST_OPTIMIZATIONS"] = "1"
    jax.config.update("jax_disable_most_optimizations", True)


def _cache_folder(run_pid: int) -> str:
    """The cache of the pytest run whose main process is `run_pid` (xdist's workers are its
    children)."""
    return os.path.join(tempfile.gettempdir(), f"escape-jax-test-cache-{run_pid}")


def _share_compiles() -> None:
    """One fresh JAX compilation cache for this run, shared by both xdist workers and the
    subprocesses the tests start: many files jit the same tiny models. A fresh folder per
    run, so that no test ever reads a compile from an earlier checkout."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        folder = _cache_folder(os.getppid())
    else:                      # the main process loads this before it starts any worker
        folder = _cache_folder(os.getpid())
        shutil.rmtree(folder, ignore_errors=True)          # a reused pid's leftovers
    os.environ["JAX_COMPILATION_CACHE_DIR"] = folder
    os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0.5"
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


_share_compiles()


def pytest_sessionfinish(session):
    if not os.environ.get("PYTEST_XDIST_WORKER"):          # the main process, after its workers
        shutil.rmtree(_cache_folder(os.getpid()), ignore_errors=True)


@pytest.fixture
def xla_optimised():
    """XLA's optimisations on for one test: a test that trains for hundreds of steps is bound
    by running, not compiling (the learnability test: 140 s alone with them, 428 s of its
    worker in the suite without them, 2026-12-22)."""
    before = jax.config.read("jax_disable_most_optimizations")
    jax.config.update("jax_disable_most_optimizations", False)
    yield
    jax.config.update("jax_disable_most_optimizations", before)


@pytest.fixture(scope="session")
def toy_data(tmp_path_factory):
    """The toy trajectory dataset (tests/train/toydata.py), written once per session; the
    training and evaluation tests and their subprocesses only read it."""
    from tests.train.toydata import write_toy_dataset

    return write_toy_dataset(tmp_path_factory.mktemp("toy"))


# Files that train in subprocesses or at length go first: with `-n 2 --dist loadfile` the last
# file a worker takes sets the suite's tail.
FIRST = ("tests/train/test_learnability.py", "tests/train/test_parallel.py",
         "tests/train/test_perception.py", "tests/eval/test_perception.py")


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(FIRST)}
    items.sort(key=lambda it: rank.get(it.nodeid.split("::")[0], len(FIRST)))
