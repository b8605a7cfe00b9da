"""Neighbour search against brute force, on both grids."""

import numpy as np
import pytest

from tmps.neighbors import GRIDS, GridSpec, NeighborList
from tmps.state import Kind

from helpers import particles_from


def brute_pairs(x, r, skip):
    d2 = np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=-1)
    np.fill_diagonal(d2, np.inf)
    pairs = set()
    for i, j in zip(*np.nonzero(d2 < r * r)):
        if not skip[i]:
            pairs.add((i, j))
    return pairs


def cloud(rng, lo, hi, n):
    """Two dense clusters, a sprinkle, and particles exactly on / beyond the box edges."""
    lo, hi = np.asarray(lo), np.asarray(hi)
    a = rng.normal(lo + 0.25 * (hi - lo), 0.03, (n // 3, 3))
    b = rng.normal(lo + 0.75 * (hi - lo), 0.03, (n // 3, 3))
    c = rng.uniform(lo, hi, (n - 2 * (n // 3) - 8, 3))
    corners = np.array([lo, hi, [lo[0], hi[1], lo[2]], [hi[0], lo[1], hi[2]],
                        lo - 0.01, hi + 0.01, [lo[0], 0.5, hi[2]], [hi[0], 0.5, lo[2]]])
    return np.concatenate([a, b, c, corners])


@pytest.mark.parametrize("grid_name", sorted(GRIDS))
def test_neighbor_list_equals_brute_force(grid_name):
    rng = np.random.default_rng(7)
    lo, hi, r = (0.0, 0.0, 0.0), (1.0, 0.6, 0.4), 0.07
    x = cloud(rng, lo, hi, 1500)
    kind = np.full(len(x), Kind.FLUID, np.int32)
    kind[::7] = Kind.DUMMY  # dummies get no rows of their own but appear as neighbours
    ids = np.arange(len(x))
    p = particles_from(x, kind)
    grid = GRIDS[grid_name](GridSpec(lo, hi, r), len(x))
    grid.bin(p)
    nl = NeighborList(len(x), 10)  # deliberately too small: the list must grow
    nl.build(grid, p, r)
    start, j = nl.to_csr(p.n)
    a = p.to_numpy(("x", "id", "kind"))
    # the sort is a permutation that keeps each particle's id with its position
    assert sorted(a["id"].tolist()) == ids.tolist()
    np.testing.assert_array_equal(a["x"], x[a["id"]].astype(a["x"].dtype))
    got = {(int(a["id"][i]), int(a["id"][jj])) for i in range(p.n) for jj in j[start[i]:start[i + 1]]}
    want = brute_pairs(x.astype(a["x"].dtype), r, kind == Kind.DUMMY)
    # every pair within r is found, none beyond it, none twice (clamped edge cells included)
    assert got == want
    assert len(j) == len(want)
    for obj in (nl, grid, p):
        obj.destroy()


def test_empty_cells_and_single_particle():
    # one particle in a big empty grid: no neighbours, no crash on empty cells
    x = np.array([[0.5, 0.5, 0.5]])
    for name in GRIDS:
        p = particles_from(x)
        grid = GRIDS[name](GridSpec((0, 0, 0), (1, 1, 1), 0.05), 1)
        grid.bin(p)
        nl = NeighborList(1, 4)
        assert nl.build(grid, p, 0.05) == 0
        for obj in (nl, grid, p):
            obj.destroy()
