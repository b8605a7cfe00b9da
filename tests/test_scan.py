"""The blocked exclusive scan against numpy."""

import numpy as np
import pytest
import taichi as ti

from tmps.parallel.scan import block_count, exclusive_scan


@pytest.mark.parametrize("m", [0, 1, 255, 256, 257, 10_000])
def test_exclusive_scan_matches_cumsum(m):
    cap = max(m, 1)
    fb = ti.FieldsBuilder()
    a, out, sums = ti.field(ti.i32), ti.field(ti.i32), ti.field(ti.i32)
    fb.dense(ti.i, cap).place(a)
    fb.dense(ti.i, cap + 1).place(out)
    fb.dense(ti.i, block_count(cap) + 1).place(sums)
    tree = fb.finalize()
    vals = np.random.default_rng(m).integers(0, 50, cap).astype(np.int32)
    a.from_numpy(vals)
    exclusive_scan(a, m, out, sums)
    got = out.to_numpy()[: m + 1]
    want = np.concatenate([[0], np.cumsum(vals[:m])])
    np.testing.assert_array_equal(got, want)  # integers: exact
    tree.destroy()
