"""The same code on one CPU thread and on two gives the same bits.

On the CPU every floating-point sum whose terms come from several particles is added in an order
fixed by the data, not by the threads: the cell sort is stable (a cell's particles keep their
order), the CG's dot products are sums of 8192 fixed blocks of rows added in block order, a gravel
sums over its own particles in id order, the bed's wear is added gravel after gravel, and the
sparse grid's cell lists are put in index order. So one thread and two must agree exactly; a
race, a thread-dependent branch or a new atomic float sum shows as a difference. Before the fixed
order (a9f39dc) the dam break differed by 6.9e-13 m after 150 steps and the channel by 4.8e-11 m
after 500.

This is the CPU half of the CPU/CUDA agreement check (``tmps bench agree --arch cuda``), where
CUDA's atomic sums differ in the last bits and only round-off agreement is asked.
"""

import numpy as np
import pytest

from tmps.bench import agree
from tmps.state import Kind


# the sparse grid appends to its cell lists in the threads' order and then sorts each list: without
# the sort the channel's case differed by 1e-14 d after 30 steps
@pytest.mark.parametrize("scene,steps,grid", [("dam_break", 40, "dense"), ("channel", 30, "dense"),
                                              ("channel", 30, "sparse")])
@pytest.mark.slow
def test_one_thread_and_two_give_the_same_bits(tmp_path, scene, steps, grid):
    over = {"numerics": {"grid": grid}}
    one = agree.run(scene, "ci", steps, tmp_path / "one", threads=1, over=over)
    two = agree.run(scene, "ci", steps, tmp_path / "two", threads=2, over=over)
    if scene == "channel":  # the case is there for the gravel kernels: one gravel at least is in
        assert np.sum(agree.final_state(two)["kind"] == Kind.SOLID) > 0
    c = agree.compare(one, two)
    assert c["step"] == steps
    assert c["dx"] == 0.0 and c["dv"] == 0.0 and c["dp"] == 0.0, c  # the same bits (module docstring)


@pytest.mark.slow
def test_simulations_stepped_in_turn_reach_the_states_they_reach_alone():
    # `tmps bench interleave` steps several simulations in turn in one process so that a noisy
    # host slows them alike; that is only a fair comparison if each owns its fields (its SNode
    # trees) and no state is shared: then each row's series (front, kinetic energy: a sum over
    # every particle) must come out bit for bit as when that simulation is stepped alone
    from tmps.bench.interleave import interleave
    from tmps.app import scene

    sc = scene.load("dam_break")
    rows = [("defaults", {}), ("gamma 0.2", {"numerics": {"relaxation": 0.2}})]
    together = interleave(sc, "ci", rows, 0.02)
    for row, alone in zip(together, (interleave(sc, "ci", [r], 0.02)[0] for r in rows)):
        assert "failed" not in row and row["steps"] == alone["steps"] > 10
        for key in ("t", "front", "kinetic_energy"):
            assert np.array_equal(row["series"][key], alone["series"][key]), (row["label"], key)
    # the two rows did take different paths, so a mix-up of their states would show
    assert not np.array_equal(together[0]["series"]["kinetic_energy"], together[1]["series"]["kinetic_energy"])
