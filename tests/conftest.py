"""Test session setup: Taichi on the CPU backend, float64, initialised once."""

import os

import pytest

from tmps import backend

PRECISION = os.environ.get("TMPS_TEST_PRECISION", "f64")


def pytest_configure(config):
    backend.init("cpu", PRECISION)


@pytest.fixture
def precision():
    return PRECISION
