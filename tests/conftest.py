"""Test session setup: Taichi on the CPU backend, float64, initialised once."""

import os
from pathlib import Path

import pytest

from tmps import backend

PRECISION = os.environ.get("TMPS_TEST_PRECISION", "f64")


def pytest_configure(config):
    worker = os.environ.get("PYTEST_XDIST_WORKER")  # pytest-xdist's worker name (gw0, gw1, ...)
    if worker and "TI_OFFLINE_CACHE_FILE_PATH" not in os.environ:
        # one offline cache a worker: two processes writing one cache contend for its lock,
        # and the loser's kernels are not saved (Taichi warns "Lock ... failed" at exit)
        base = Path.home() / ".cache" / "taichi"
        os.environ["TI_OFFLINE_CACHE_FILE_PATH"] = str(base / f"ticache-{worker}")
    backend.init("cpu", PRECISION)


@pytest.fixture
def precision():
    return PRECISION
