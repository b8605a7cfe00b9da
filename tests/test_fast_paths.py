"""The speed paths change no result: what they skip or reorder is checked against the plain path."""

import numpy as np
import pytest

from tmps.app import scene
from tmps.bench.common import on_global_defaults
from tmps.simulation import Simulation
from tmps.state import Kind

from helpers import stepped


def _run_dam_break(steps: int, always_rebuild: bool = False, **numerics):
    """The ci dam break after ``steps`` steps, by id; ``always_rebuild``: the neighbour list built
    afresh at every check instead of when a particle moved skin/2."""
    sc = scene.load("dam_break")
    # the global defaults' solve (converged to 1e-6): the bounds below are a tenth of it. The dam
    # break's own stop at an RMS compression of 1e-4 ends the solve at an iteration that the
    # round-off of the compared paths can move, and then the two differ by that iteration
    cfg = sc.config("ci", [on_global_defaults({"numerics": numerics}, sc.module)])
    with Simulation(cfg, sc.build(cfg)) as sim:
        if always_rebuild:
            sim.refresh_neighbors = lambda force=False, near_reach=None: Simulation.refresh_neighbors(sim, force=True)
        for _ in range(steps):
            sim.advance()
        a = sim.particles.to_numpy(("id", "x", "v", "p", "kind"))
        rows = sim.neighbors.total
        builds = (sim.neighbors.builds, sim.neighbors.checks, sim.neighbors.pair_kept)
    order = np.argsort(a["id"])
    return {k: v[order] for k, v in a.items()}, rows, builds


@pytest.mark.slow
def test_skipping_idle_walls_changes_nothing():
    # 80 steps of the ci dam break (the surge is under way, so walls turn active as it passes):
    # an idle wall particle (no water within the neighbour radius) is free-surface with p = 0
    # either way, so positions, velocities and pressures agree to the round-off of the CG's
    # parallel dot products (summed in another order when the rows differ): 1e-9 m, 1e-7 m/s and
    # 1e-7 of the peak pressure, a tenth of the solve's own tolerance (1e-6); a wall particle
    # wrongly held at p = 0 moves the pressure near it by percent
    fast, rows_fast, _ = _run_dam_break(80, skip_idle_walls=True)
    plain, rows_plain, _ = _run_dam_break(80, skip_idle_walls=False)
    assert rows_fast < 0.9 * rows_plain  # the case has idle walls to skip
    np.testing.assert_array_equal(fast["kind"], plain["kind"])
    np.testing.assert_allclose(fast["x"], plain["x"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast["v"], plain["v"], rtol=0, atol=1e-7)
    pmax = np.abs(plain["p"]).max()
    np.testing.assert_allclose(fast["p"], plain["p"], rtol=0, atol=1e-7 * pmax)
    walls = plain["kind"] == Kind.WALL
    assert (plain["p"][walls] > 0).any()  # the walls under the water carry pressure in both


@pytest.mark.slow
def test_verlet_list_changes_nothing():
    # 80 steps of the ci dam break at Courant 0.4 with a 0.3 d skin (thinner than the step's 0.8 d
    # relative move, so the list must be rebuilt inside the step, after the explicit move), against a
    # list built afresh at every check: the Verlet list holds every pair within the kernels' radii,
    # so the two agree to the round-off of sums taken in another order (the particles are sorted at
    # other moments): the same bounds as above. A missed pair moves a pressure by percent. The
    # check before the K&O collision asks only for the pairs within its 0.5 d (``near_reach``).
    verlet, _, (builds, checks, kept) = _run_dam_break(80, courant=0.4, neighbor_skin=0.3)
    every, _, (builds_every, _, _) = _run_dam_break(80, always_rebuild=True, courant=0.4, neighbor_skin=0.3)
    assert builds_every == checks >= 3 * 80  # every check rebuilt (three or four a step)
    assert builds < 0.5 * checks             # the skin saves builds even here
    # the pair check kept the list past half the skin at some checks (92 of 320 when written), so
    # its rows are among those compared
    assert kept > 0
    np.testing.assert_allclose(verlet["x"], every["x"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(verlet["v"], every["v"], rtol=0, atol=1e-7)
    pmax = np.abs(every["p"]).max()
    np.testing.assert_allclose(verlet["p"], every["p"], rtol=0, atol=1e-7 * pmax)


@pytest.mark.slow
def test_float32_matrix_solves_within_the_tolerance():
    # one PPE of the ci dam break 60 steps in (the surge under way), solved three ways from the
    # same start: a tight reference (full precision, tol 1e-11), the default tolerance 1e-6 with
    # full-precision entries, and 1e-6 with float32 entries. The float32 entries perturb A by
    # 6e-8 per entry, so their solution must sit as close to the reference as the tolerance's own
    # (bound: 2x the full-precision error, plus 1e-7 of the peak for the float32 floor)
    from tmps.mps.pressure import PressureSolver

    with stepped("dam_break", 60) as sim:
        cfg = sim.cfg
        p, nl, d, num = sim.particles, sim.neighbors, sim.derived, cfg.numerics
        p0 = p.dyn.p.to_numpy()
        got = {}
        for label, matrix, tol in (("ref", "full", 1e-11), ("full", "full", 1e-6), ("f32", "f32", 1e-6)):
            solver = PressureSolver(p.capacity, nl.slots, matrix)
            p.dyn.p.from_numpy(p0)
            solver.assemble(p, nl, d, cfg.fluid.density, sim.dt, num)
            it, res = solver.solve(p, tol, 5000, clamp_negative=False)
            assert res < tol
            got[label] = (p.dyn.p.to_numpy()[: p.n], it)
            solver.destroy()
    ref = got["ref"][0]
    peak = np.abs(ref).max()
    err_full = np.abs(got["full"][0] - ref).max()
    err_f32 = np.abs(got["f32"][0] - ref).max()
    assert err_f32 <= 2 * err_full + 1e-7 * peak, (err_f32 / peak, err_full / peak)
    assert got["f32"][1] <= got["full"][1] + 3  # as many iterations, give or take round-off


def test_spread_is_a_bijection_that_shares_the_work():
    # every particle index is visited exactly once, for counts around the block size and the lane
    # count; and when the loop is split in T contiguous shares (Taichi's CPU range-for), each share
    # holds blocks from all over the index range, not one end of it
    import taichi as ti

    from tmps import backend
    from tmps.parallel.lanes import BLOCK, spread

    @ti.kernel
    def visit(n: ti.i32, out: ti.template()):
        for k in range(n):
            out[spread(k, n)] = k

    T = backend.threads()
    for n in (1, BLOCK - 1, BLOCK, 3 * BLOCK + 5, 10 * BLOCK * T + 17, 12345):
        out = ti.field(ti.i32, shape=n)
        out.fill(-1)
        visit(n, out)
        k_of_i = out.to_numpy()
        assert sorted(k_of_i.tolist()) == list(range(n))
        if T > 1 and n >= 4 * BLOCK * T:
            first_share = k_of_i < n // T  # the indices the first lane works on
            assert first_share[: n // 2].mean() > 0.3 and first_share[n // 2:].mean() > 0.3
