"""Every scene's `ci` preset builds and runs a few steps (PySPH-style smoke run)."""

import math

import pytest

from tmps.app import scene
from tmps.simulation import Simulation


@pytest.mark.parametrize("name", scene.available())
def test_scene_runs_three_steps(name):
    sc = scene.load(name)
    cfg = sc.config("ci")
    layout = sc.build(cfg)
    with Simulation(cfg, layout) as sim:
        row0 = sc.measure(sim)
        for _ in range(3):
            info = sim.advance()
            # CG converged (its relative tolerance, or the compression stop where a scene sets
            # numerics.cg_compression) and the state is finite on the very first steps
            assert sim.solver.converged
            if cfg.numerics.cg_compression == 0:
                assert info["cg_residual"] <= cfg.numerics.cg_tol
            assert math.isfinite(info["vmax"])
        row = sc.measure(sim)
    assert row["t"] > row0["t"] == 0.0
