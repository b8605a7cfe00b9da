"""The speed paths change no result: what they skip or reorder is checked against the plain path."""

import numpy as np

from tmps import scene
from tmps.simulation import Simulation
from tmps.state import Kind


def _run_dam_break(steps: int, **numerics):
    sc = scene.load("dam_break")
    cfg = sc.config("ci", [{"numerics": numerics}])
    with Simulation(cfg, sc.build(cfg)) as sim:
        for _ in range(steps):
            sim.advance()
        a = sim.particles.to_numpy(("id", "x", "v", "p", "kind"))
        rows = sim.neighbors.total
    order = np.argsort(a["id"])
    return {k: v[order] for k, v in a.items()}, rows


def test_skipping_idle_walls_changes_nothing():
    # 80 steps of the ci dam break (the surge is under way, so walls turn active as it passes):
    # an idle wall particle (no water within the neighbour radius) is free-surface with p = 0
    # either way, so positions, velocities and pressures agree to the round-off of the CG's
    # parallel dot products (summed in another order when the rows differ): 1e-9 m, 1e-7 m/s and
    # 1e-7 of the peak pressure, a tenth of the solve's own tolerance (1e-6); a wall particle
    # wrongly held at p = 0 moves the pressure near it by percent
    fast, rows_fast = _run_dam_break(80, skip_idle_walls=True)
    plain, rows_plain = _run_dam_break(80, skip_idle_walls=False)
    assert rows_fast < 0.9 * rows_plain  # the case has idle walls to skip
    np.testing.assert_array_equal(fast["kind"], plain["kind"])
    np.testing.assert_allclose(fast["x"], plain["x"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast["v"], plain["v"], rtol=0, atol=1e-7)
    pmax = np.abs(plain["p"]).max()
    np.testing.assert_allclose(fast["p"], plain["p"], rtol=0, atol=1e-7 * pmax)
    walls = plain["kind"] == Kind.WALL
    assert (plain["p"][walls] > 0).any()  # the walls under the water carry pressure in both
