"""Test session setup: Taichi on the CPU backend, float64, initialised once."""

import os

import pytest
from taichi.lang import impl

from tmps import backend

PRECISION = os.environ.get("TMPS_TEST_PRECISION", "f64")


def pytest_configure(config):
    worker = os.environ.get("PYTEST_XDIST_WORKER")  # pytest-xdist's worker name (gw0, gw1, ...)
    if worker and "TI_OFFLINE_CACHE_FILE_PATH" not in os.environ:
        # one offline cache a worker: two processes writing one cache contend for its lock,
        # and the loser's kernels are not saved (Taichi warns "Lock ... failed" at exit)
        default = impl.default_cfg().offline_cache_file_path  # Taichi's own, before ti.init
        os.environ["TI_OFFLINE_CACHE_FILE_PATH"] = f"{default.rstrip('/')}-{worker}"
    backend.init("cpu", PRECISION)


@pytest.hookimpl(tryfirst=True)  # before pytest-xdist's own hook reads the groups
def pytest_collection_modifyitems(config, items):
    """Tests that share a module-scoped fixture run in one worker (``--dist loadgroup``, set in
    pyproject.toml): dealt freely, two workers each built such a fixture (the settled tank, the
    channel's 1 s run), up to two minutes of CPU each; every other test is dealt one by one."""
    for item in items:
        for name in item.fixturenames:
            defs = item._fixtureinfo.name2fixturedefs.get(name)
            if defs and defs[-1].scope == "module":
                item.add_marker(pytest.mark.xdist_group(f"{item.module.__name__}.{name}"))
                break


@pytest.fixture
def precision():
    return PRECISION
