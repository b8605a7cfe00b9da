"""Small builders shared by the tests (no Taichi state at import)."""

import os

import numpy as np

from tmps import config
from tmps.state import Kind, Particles


def make_cfg(**sections):
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class P:
        pass

    sections.setdefault("numerics", {})
    sections["numerics"].setdefault("precision", os.environ.get("TMPS_TEST_PRECISION", "f64"))
    return config.load(sections, P)


def lattice_block(m: int, d: float = 1.0) -> np.ndarray:
    ax = (np.arange(m) - (m - 1) / 2) * d
    return np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)


def particles_from(x, kind=None, v=None, p=None):
    parts = Particles(len(x))
    parts.load(x, np.full(len(x), Kind.FLUID, np.int32) if kind is None else kind, v=v, pressure=p)
    return parts
