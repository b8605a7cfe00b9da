"""The same code on one CPU thread and on two: the parallel paths (blocks dealt round the threads,
atomics, reductions) change only the order of sums, never the result beyond round-off.

This is the CPU half of the CPU/CUDA agreement check (``tmps bench agree --arch cuda``): a wrong
lane mapping, a race or a thread-dependent branch shows as an O(d) difference, round-off as
far below 1e-6 d (measured at these step counts: 2.9e-15 d after 40 steps of the dam break,
1.8e-13 d after 30 of the channel; `tmps bench agree` has 8e-11 d after 100 of the channel).
"""

import numpy as np
import pytest

from tmps import agree
from tmps.state import Kind


@pytest.mark.parametrize("scene,steps", [("dam_break", 40), ("channel", 30)])
def test_one_thread_and_two_agree_to_round_off(tmp_path, scene, steps):
    one = agree.run(scene, "ci", steps, tmp_path / "one", threads=1)
    two = agree.run(scene, "ci", steps, tmp_path / "two", threads=2)
    if scene == "channel":  # the case is there for the gravel kernels: one gravel at least is in
        assert np.sum(agree.final_state(two)["kind"] == Kind.SOLID) > 0
    c = agree.compare(one, two)
    assert c["step"] == steps
    # round-off amplified over tens of steps of a free-surface flow, plus CG iterates that may stop
    # one iteration apart (residual 1e-6): far below 1e-6 d, as in the restart test
    assert c["dx"] < 1e-6
    assert c["dv"] < 1e-6 and c["dp"] < 1e-6
