"""Neighbour search against brute force, on both grids."""

import numpy as np
import pytest

from tmps.mps.neighbors import GRIDS, GridSpec, NeighborList
from tmps.state import Kind, Particles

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
    """Two dense clusters, a sprinkle, and particles exactly on / beyond the box edges, among them
    two close pairs far outside the box (both of a pair binned into one boundary cell: a search
    that judged a cell's particles by the cell's extent would miss them)."""
    lo, hi = np.asarray(lo), np.asarray(hi)
    a = rng.normal(lo + 0.25 * (hi - lo), 0.03, (n // 3, 3))
    b = rng.normal(lo + 0.75 * (hi - lo), 0.03, (n // 3, 3))
    c = rng.uniform(lo, hi, (n - 2 * (n // 3) - 12, 3))
    corners = np.array([lo, hi, [lo[0], hi[1], lo[2]], [hi[0], lo[1], hi[2]],
                        lo - 0.01, hi + 0.01, [lo[0], 0.5, hi[2]], [hi[0], 0.5, lo[2]],
                        lo - 0.2, lo - 0.2 + 0.02, hi + 0.3, hi + 0.3 - 0.03])
    return np.concatenate([a, b, c, corners])


@pytest.mark.parametrize("grid_name,reach", [("dense", 1), ("dense", 2), ("sparse", 1), ("sparse", 2)])
@pytest.mark.parametrize("near", [0.6, 1.0])  # 1.0: the near radius is the list's, rows stored unsplit
def test_neighbor_list_equals_brute_force(grid_name, reach, near):
    rng = np.random.default_rng(7)
    lo, hi, r = (0.0, 0.0, 0.0), (1.0, 0.6, 0.4), 0.07
    x = cloud(rng, lo, hi, 1500)
    kind = np.full(len(x), Kind.FLUID, np.int32)
    kind[::7] = Kind.DUMMY  # dummies get no rows of their own but appear as neighbours
    ids = np.arange(len(x))
    p = particles_from(x, kind)
    grid = GRIDS[grid_name](GridSpec(lo, hi, r, reach), len(x))
    grid.bin(p)
    nl = NeighborList(len(x), 10, width=4)  # deliberately too small: the rows and the list must grow
    nl.build(grid, p, r, near * r)
    start, j, near_end = nl.to_csr(p.n, near=True)
    a = p.to_numpy(("x", "id", "kind"))
    # the sort is a permutation that keeps each particle's id with its position
    assert sorted(a["id"].tolist()) == ids.tolist()
    np.testing.assert_array_equal(a["x"], x[a["id"]].astype(a["x"].dtype))
    got = {(int(a["id"][i]), int(a["id"][jj])) for i in range(p.n) for jj in j[start[i]:start[i + 1]]}
    want = brute_pairs(x.astype(a["x"].dtype), r, kind == Kind.DUMMY)
    # every pair within r is found, none beyond it, none twice (clamped edge cells included)
    assert got == want
    assert len(j) == len(want)
    # each row lists its neighbours within r_near first, then the rest: the near kernels read a prefix
    # (with r_near = r, the whole row)
    xs = a["x"]
    for i in range(p.n):
        dist = np.linalg.norm(xs[j[start[i]:start[i + 1]]] - xs[i], axis=1)
        k = near_end[i] - start[i]
        assert (dist[:k] < near * r).all() and (dist[k:] >= near * r).all()
    if near == 1.0:
        np.testing.assert_array_equal(near_end, start[1:])
    # the kernels' view: row i is j[start[i] .. end[i]-1] of the field read (the padding when unsplit)
    first, end, stored = nl.start.to_numpy()[: p.n], nl.end.to_numpy()[: p.n], nl.j.to_numpy()
    np.testing.assert_array_equal(end - first, np.diff(start))
    np.testing.assert_array_equal(nl.near_end.to_numpy()[: p.n] - first, near_end - start[:-1])
    for i in range(0, p.n, 7):
        np.testing.assert_array_equal(stored[first[i]:end[i]], j[start[i]:start[i + 1]])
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


def _floor_with_water(d):
    """A floor of 40 x 10 wall particles of spacing d, three layers of water over its 15 left
    columns: (floor, water, x, kind)."""
    ax = np.arange(40) * d
    floor = np.stack(np.meshgrid(ax, ax[:10], [0.0], indexing="ij"), -1).reshape(-1, 3)
    water = np.stack(np.meshgrid(ax[:15], ax[:10], d * np.arange(1, 4), indexing="ij"), -1).reshape(-1, 3)
    kind = np.concatenate([np.full(len(floor), Kind.WALL), np.full(len(water), Kind.FLUID)]).astype(np.int32)
    return floor, water, np.concatenate([floor, water]), kind


@pytest.mark.slow
def test_idle_walls_get_no_rows_and_the_rest_are_unchanged():
    # a floor of wall particles with water over its left half only: a wall particle with no water
    # near has no row; every other row is exactly the brute-force one. "Near" is cell-based: water
    # in a cell within reach + 1 of the wall's (Chebyshev; the movers mark their z columns, the
    # wall looks across x and y), so a wall with water within r + h (h = r / reach, the margin for
    # a step's move) always has its row, and one with none within (reach + 2) h sqrt(3) (the
    # farthest corner of that block) never
    d, r = 0.01, 0.035
    reach, h = 2, 0.035 / 2
    floor, water, x, kind = _floor_with_water(d)
    p = particles_from(x, kind)
    grid = GRIDS["dense"](GridSpec((-0.05, -0.05, -0.05), (0.45, 0.15, 0.1), r, reach), len(x))
    grid.bin(p)
    nl = NeighborList(len(x), 10)
    nl.build(grid, p, r, skip_idle=True)
    start, j = nl.to_csr(p.n)
    a = p.to_numpy(("id",))
    want = brute_pairs(x, r, np.zeros(len(x), bool))
    to_water = np.array([np.min(np.linalg.norm(water - xi, axis=1)) for xi in x])
    empty = np.zeros(len(x), bool)
    for i in range(p.n):
        k = int(a["id"][i])
        got = {(k, int(a["id"][jj])) for jj in j[start[i]:start[i + 1]]}
        empty[k] = not got
        if got:
            assert got == {pr for pr in want if pr[0] == k}
    walls = kind == Kind.WALL
    assert not empty[~walls].any()                                    # water always has its row
    assert not empty[walls & (to_water < r + h)].any()                # the margin
    assert empty[walls & (to_water > (reach + 2) * h * np.sqrt(3))].all()
    assert 100 < empty.sum() < len(floor) - 100  # the case has both kinds of wall particle
    # exactly the cell rule: idle iff no water in the cells within reach + 1 (Chebyshev) of the
    # wall's own (every floor wall has floor neighbours within r, so "no row" is "idle" here)
    cells = np.clip(np.floor((x - grid.spec.lo) / grid.spec.h).astype(int), 0, grid.spec.dims - 1)
    gap = np.abs(cells[:, None, :] - cells[None, kind == Kind.FLUID, :]).max(-1).min(1)
    np.testing.assert_array_equal(empty[walls], gap[walls] > reach + 1)
    for i in range(p.n):  # water rows never hold a skipped wall
        if kind[int(a["id"][i])] == Kind.FLUID:
            assert not empty[a["id"][j[start[i]:start[i + 1]]]].any()
    for obj in (nl, grid, p):
        obj.destroy()


@pytest.mark.slow
def test_verlet_list_holds_every_pair_until_a_particle_moved_half_the_skin():
    # a list of radius r + s, built once, still holds every pair now within r after each particle
    # moved up to s/2 (two of them closed in by at most s), so refresh keeps it; one particle past
    # s/2, or a particle appended, and refresh rebuilds to exactly the brute-force rows at r + s
    rng = np.random.default_rng(11)
    lo, hi, r, s = (0.0, 0.0, 0.0), (1.0, 0.6, 0.4), 0.06, 0.02
    x = cloud(rng, lo, hi, 1200)
    kind = np.full(len(x), Kind.FLUID, np.int32)
    kind[::9] = Kind.DUMMY
    p = Particles(len(x) + 1)  # one spare slot for the append below
    p.load(x, kind)
    grid = GRIDS["dense"](GridSpec(lo, hi, r + s, 2), len(x) + 1)
    nl = NeighborList(len(x) + 1, 10)
    nl.rebuild(grid, p, r + s)
    assert nl.builds == 1

    def rows():
        a = p.to_numpy(("x", "id", "kind"))
        start, j = nl.to_csr(p.n)
        got = {(int(a["id"][i]), int(a["id"][jj])) for i in range(p.n) for jj in j[start[i]:start[i + 1]]}
        return a, got

    def move(step):
        cap = p.dyn.x.to_numpy()
        cap[: p.n] += step
        p.dyn.x.from_numpy(cap)

    a, _ = rows()
    u = rng.normal(size=(p.n, 3))
    move(0.499 * s * u / np.linalg.norm(u, axis=1, keepdims=True) * rng.uniform(0.5, 1.0, (p.n, 1)))
    assert not nl.refresh(grid, p, r + s, None, s) and nl.builds == 1
    a, got = rows()
    want = brute_pairs(a["x"], r, a["kind"] == Kind.DUMMY)
    want = {(int(a["id"][i]), int(a["id"][j])) for i, j in want}
    assert want <= got  # every pair within r is still listed

    step = np.zeros((p.n, 3))
    step[p.n // 2, 0] = 0.51 * s  # one particle past half the skin (the plain rule: no pair check)
    move(step)
    assert nl.refresh(grid, p, r + s, None, s, pair_check=False) and nl.builds == 2
    a, got = rows()
    want = brute_pairs(a["x"], r + s, a["kind"] == Kind.DUMMY)
    assert got == {(int(a["id"][i]), int(a["id"][j])) for i, j in want}

    p.append(np.array([[0.5, 0.3, 0.2]]), np.array([Kind.FLUID], np.int32), np.array([len(x)]))
    assert nl.refresh(grid, p, r + s, None, s) and nl.builds == 3  # nothing moved, but the set changed
    for obj in (nl, grid, p):
        obj.destroy()


def _rows_hold(nl, p, r_far, r_near):
    """Every pair now within ``r_far`` is in its row, and within ``r_near`` in the row's near part
    (every row; idle walls aside, which have none)."""
    a = p.to_numpy(("x", "id", "kind"))
    start, j, near_end = nl.to_csr(p.n, near=True)
    has_row = np.diff(start) > 0
    full = {(int(a["id"][i]), int(a["id"][jj])) for i in range(p.n) for jj in j[start[i]:start[i + 1]]}
    near = {(int(a["id"][i]), int(a["id"][jj])) for i in range(p.n) for jj in j[start[i]:near_end[i]]}
    dummy = a["kind"] == Kind.DUMMY
    for r, got in ((r_far, full), (r_near, near)):
        want = {(int(a["id"][i]), int(a["id"][k])) for i, k in brute_pairs(a["x"], r, dummy | ~has_row)}
        missing = want - got
        assert not missing, (r, sorted(missing)[:5])


@pytest.mark.slow
def test_pair_check_keeps_the_list_while_no_pair_closed_in_past_the_skin():
    # the pair check (DenseGrid.missing) lets particles move past half the skin, up to the grid's
    # pair reach, as long as no pair closed in past the skin and no mover came near an idle wall.
    # 1) a blob 1.3 % of the particles, far from the rest, moved as one by 2.5 s (past the skin
    #    itself): every pair still listed, so the list is kept;
    # 2) two particles r + 1.1 s apart moved 0.6 s towards each other: now within r, never listed
    #    at r + s, so the list must be rebuilt;
    # 3) 40 rounds of random moves (1 % of the particles up to the pair reach, the rest under half
    #    the skin): after every refresh, kept or rebuilt, the rows hold every pair within r and
    #    r_near - s (the near part), against brute force, and both outcomes occur
    rng = np.random.default_rng(5)
    lo, hi, r, s, near = (0.0, 0.0, 0.0), (1.0, 0.6, 0.4), 0.06, 0.02, 0.045
    main = cloud(rng, lo, hi, 1100)
    blob = rng.normal((0.9, 0.5, 0.33), 0.01, (15, 3))
    pair = np.array([[0.5, 0.05, 0.05], [0.5 + r + 1.1 * s, 0.05, 0.05]])
    apart = np.concatenate([blob, pair])  # nothing else within r + 4 s of these
    main = main[np.linalg.norm(main[:, None, :] - apart[None, :, :], axis=-1).min(1) > r + 4 * s]
    x = np.concatenate([main, blob, pair])
    kind = np.full(len(x), Kind.FLUID, np.int32)
    kind[: len(main)][::11] = Kind.DUMMY
    p = Particles(len(x))
    p.load(x, kind)
    grid = GRIDS["dense"](GridSpec(lo, hi, r + s, 2), len(x))
    nl = NeighborList(len(x), 10)
    nl.rebuild(grid, p, r + s, near + s)
    reach = grid.pair_reach(r + s, s)
    assert reach >= 2.5 * s  # 1.5 (r + s) - r: the blob's move is within it

    def move(step):
        cap = p.dyn.x.to_numpy()
        cap[: p.n] += step[p.to_numpy(("id",))["id"]]  # step indexed by particle id
        p.dyn.x.from_numpy(cap)

    ids = np.arange(len(x))
    step = np.zeros((len(x), 3))
    step[(ids >= len(main)) & (ids < len(main) + len(blob))] = (-2.5 * s, 0.0, 0.0)
    move(step)
    assert not nl.refresh(grid, p, r + s, near + s, s) and nl.builds == 1 and nl.pair_kept == 1
    _rows_hold(nl, p, r, near)

    step[:] = 0.0
    step[-2], step[-1] = (0.6 * s, 0.0, 0.0), (-0.6 * s, 0.0, 0.0)
    move(step)
    assert nl.refresh(grid, p, r + s, near + s, s) and nl.builds == 2  # the pair closed in: rebuilt
    _rows_hold(nl, p, r, near)

    outcomes = set()
    for _ in range(40):
        u = rng.normal(size=(len(x), 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        length = rng.uniform(0.0, 0.49 * s, len(x))
        fast = rng.random(len(x)) < 0.01
        length[fast] = rng.uniform(0.5 * s, reach, fast.sum())
        step = u * length[:, None] * 0.5  # a round moves half that: moves since the build add up
        step[kind == Kind.DUMMY] = 0.0
        move(step)
        outcomes.add(nl.refresh(grid, p, r + s, near + s, s))
        _rows_hold(nl, p, r, near)
    assert outcomes == {True, False}, outcomes
    for obj in (nl, grid, p):
        obj.destroy()


def test_pair_check_rebuilds_when_water_comes_near_an_idle_wall():
    # the floor of the idle-wall test with a skin so wide (0.02 against moves of 0.012-0.016) that
    # no pair can close in past it: only the idle-wall rule decides. One water particle moved past
    # half the skin within the water keeps the list; one at the water's edge moved as far into the
    # cells around an idle wall rebuilds it (that wall needs its row now)
    d, r, s = 0.01, 0.035, 0.02
    floor, water, x, kind = _floor_with_water(d)
    p = particles_from(x, kind)
    grid = GRIDS["dense"](GridSpec((-0.05, -0.05, -0.05), (0.45, 0.15, 0.1), r + s, 2), len(x))
    nl = NeighborList(len(x), 10)
    nl.rebuild(grid, p, r + s, skip_idle=True)
    idle = (np.diff(nl.to_csr(p.n)[0]) == 0).sum()
    assert idle > 100  # the case has idle walls

    def shift(k, dx):
        cap = p.dyn.x.to_numpy()
        i = int(np.nonzero(p.to_numpy(("id",))["id"] == k)[0][0])
        cap[i, 0] += dx
        p.dyn.x.from_numpy(cap)

    inner = len(floor) + int(np.argmin(np.linalg.norm(water - (0.07, 0.05, 0.02), axis=1)))
    shift(inner, 0.8 * s)  # inside the water, far from every idle wall: kept
    assert not nl.refresh(grid, p, r + s, None, s, skip_idle=True) and nl.builds == 1
    shift(inner, -0.8 * s)
    edge = len(floor) + int(np.argmin(np.linalg.norm(water - (0.14, 0.05, 0.01), axis=1)))
    shift(edge, 0.6 * s)  # the water's edge moved a cell on towards the idle half: rebuilt
    assert grid.pair_reach(r + s, s) > 0.6 * s
    assert nl.refresh(grid, p, r + s, None, s, skip_idle=True) and nl.builds == 2
    assert (np.diff(nl.to_csr(p.n)[0]) == 0).sum() < idle  # walls near it have their rows now
    for obj in (nl, grid, p):
        obj.destroy()
