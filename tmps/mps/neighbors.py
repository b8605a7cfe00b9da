"""Neighbour search: a cell grid held in SNodes and a CSR neighbour list.

Two grids with one interface (``bin(particles)`` then ``build_list``):

- :class:`DenseGrid` — a counting sort over a dense array of cells. Particles
  are reordered by cell (one struct assignment each, stable ids kept), so a
  cell's particles are the contiguous slots ``start[c] .. start[c+1]-1`` and
  neighbour reads are local in memory.
- :class:`SparseGrid` — ``pointer`` blocks of 4^3 cells, each cell a
  ``dynamic`` list of particle indices: memory only where particles are.

Cells are of size ``h = r_list / reach``, so all neighbours within ``r_list``
lie in the ``(2 reach + 1)^3`` cells around a particle's own (the simulation
uses reach 2 on the dense grid: 42 % fewer candidates than 27 cells of
r_list). A particle outside the grid's box is binned into the nearest
boundary cell (the stability guard reports it).

:class:`NeighborList` stores, for every live particle except dummies (which
only count toward their neighbours' density) and, on request, idle wall
particles (no water or gravel near: free-surface, p = 0, with or without a
row), the indices of all particles within ``r_list`` (itself excluded) as
rows ``start[i] .. end[i]-1`` of ``j``, built in one search pass;
those within the shorter ``r_near`` (number density, gradient, contacts:
re_n + skin) come first, up to ``near_end[i]``.
The list grows (a new SNode tree) when it overflows.

It is a Verlet list: :meth:`NeighborList.refresh` rebuilds it (sorting the
particles first) only when some particle has moved more than skin/2 since
the last build, or the particle set changed (``Particles.version``). Two
particles that each moved at most skin/2 have closed in by at most the skin,
so every pair now within ``r_list - skin`` (every kernel's radius) was within
``r_list`` at the build and is in its row. A particle past skin/2 rebuilds only
if a pair closed in that far: the few past half of it search the cells around
them (the particles still sorted by their cells of the build) for a pair now
within a reader's radius that the rows lack, or an idle wall they came near
(:meth:`DenseGrid.missing`), so a jet thrown by its own pressure gradient, its
neighbours moving with it, keeps the list. The step asks after each move, so the
list is built where it is read and the skin need not cover the step's C d.
"""

import math

from typing import NamedTuple

import numpy as np
import taichi as ti

from tmps.parallel.scan import block_count, exclusive_scan
from tmps.parallel.lanes import spread
from tmps.state import Kind, f64x3, reorder

DUMMY = int(Kind.DUMMY)
WALL = int(Kind.WALL)
FLUID = int(Kind.FLUID)
SOLID = int(Kind.SOLID)

ivec3 = ti.types.vector(3, ti.i32)


class GridSpec:
    """A box ``[lo, lo + dims*h]`` of cubic cells of side ``h = r / reach``.

    Every particle within ``r`` of a particle lies in the ``(2 reach + 1)^3`` cells around its
    own. ``reach = 2`` (cells of r/2) scans 125/8 = 15.6 r^3 of candidates instead of 27 r^3.
    """

    def __init__(self, lo, hi, r: float, reach: int = 1):
        lo = np.asarray(lo, dtype=float)
        hi = np.asarray(hi, dtype=float)
        if np.any(hi <= lo):
            raise ValueError(f"grid box is empty: lo={lo.tolist()} hi={hi.tolist()}")
        if reach not in (1, 2, 3):
            raise ValueError(f"grid reach = {reach}: allowed 1, 2 or 3 cells")
        self.reach = int(reach)
        self.h = float(r) / self.reach
        self.lo = lo
        self.dims = np.maximum(1, np.ceil((hi - lo) / self.h).astype(int))
        self.ncell = int(np.prod(self.dims))

    def args(self):
        return f64x3(*self.lo.tolist()), 1.0 / self.h, ivec3(*self.dims.tolist())


@ti.func
def cell_of(x, lo, inv_h, dims):
    c = ti.cast(ti.floor((x - ti.cast(lo, float)) * inv_h), ti.i32)
    return ti.max(0, ti.min(c, dims - 1))


@ti.func
def linear(c, dims):
    return (c[0] * dims[1] + c[1]) * dims[2] + c[2]


def idle_halo(reach: int) -> int:
    """Cells (Chebyshev) around a wall particle's own within which one water or gravel particle
    gives it a row (:func:`_idle_wall`): the ``reach`` cells of its search plus one cell of margin
    for the step's move. :func:`_bin_dense` marks that far in z, :func:`_idle_wall` looks that
    far in x and y: the one number both read."""
    return reach + 1


@ti.func
def _moving(kind):
    return kind == FLUID or kind == SOLID


# --------------------------------------------------------------------------- dense


@ti.kernel
def _bin_dense(n: ti.i32, dyn: ti.template(), info: ti.template(), cell: ti.template(), rank: ti.template(),
               count: ti.template(), movers: ti.template(), ncell: ti.i32, lo: f64x3, inv_h: float,
               dims: ivec3, reach: ti.template()):
    """Each particle's cell and its rank in it; ``movers`` marks, for each water or gravel
    particle, the cells of its own (x, y) column within :func:`idle_halo` of its own (contiguous
    slots; every writer writes 1: no atomics), the z part of the box that :func:`_idle_wall`
    looks through."""
    for c in range(ncell):
        count[c] = 0
        movers[c] = ti.i8(0)
    for i in range(n):
        ci = cell_of(dyn[i].x, lo, inv_h, dims)
        c = linear(ci, dims)
        cell[i] = c
        rank[i] = ti.atomic_add(count[c], 1)
        if _moving(info[i].kind):
            for oz in ti.static(range(-idle_halo(reach), idle_halo(reach) + 1)):
                if ci[2] + oz >= 0 and ci[2] + oz < dims[2]:
                    movers[c + oz] = ti.i8(1)


@ti.kernel
def _dest_dense(n: ti.i32, ncell: ti.i32, cell: ti.template(), rank: ti.template(), start: ti.template(),
                order: ti.template(), dest: ti.template()):
    """Slot of particle i in the sorted order: its cell's block, and within it the particles in
    their present order (a stable sort). The atomic ranks of :func:`_bin_dense` give each
    particle a place in its cell's block, but in whatever order the threads took them; sorting
    each block by particle index makes the order, and every neighbour sum after it, the same on
    any thread count."""
    for i in range(n):
        order[start[cell[i]] + rank[i]] = i
    for c in range(ncell):
        a, b = start[c], start[c + 1]
        for s in range(a + 1, b):  # insertion sort: a cell holds a few tens of particles at most
            v = order[s]
            t = s
            while t > a:
                if order[t - 1] <= v:
                    break
                order[t] = order[t - 1]
                t -= 1
            order[t] = v
    for s in range(n):
        dest[order[s]] = s


@ti.func
def _keep(pad, base, width, r2ij, r2, r2_near, j, mn, m, split: ti.template()):
    """Store neighbour j of a row in the order found while the row fits its padding; returns the
    row's new (near, total) counts. With ``split`` (a near radius sqrt(r2_near) shorter than the
    list's) each entry is tagged ``2 j + near`` and :func:`_compact` puts the near ones first;
    without, every entry is near and stored as it is. The tag is branch-free, so "within r2 or
    not" is the only branch, one that predicts well on lattices and ordered flow."""
    if r2ij < r2:
        if ti.static(split):
            near = ti.select(r2ij < r2_near, 1, 0)
            if m < width:
                pad[base + m] = 2 * j + near
            mn += near
        else:
            if m < width:
                pad[base + m] = j
            mn += 1
        m += 1
    return mn, m


@ti.func
def _idle_wall(info, movers, i, ci, dims, reach: ti.template()):
    """A wall particle with no water or gravel within one cell of the cells around it (so none
    within r_list + h), that is, none in the cells within :func:`idle_halo` of its own
    (Chebyshev): :func:`_bin_dense` marks each mover's column that far in z, so this looks at the
    wall's own z in the ``(2 halo + 1)^2`` columns around it, stopping at the first mark. The
    margin h (r_list / reach, at least a spacing) covers a step's move C d: the rows of a Verlet
    list outlive their build, and the number density of a step's start (read by the solve after
    the rebuild at x*) came from the earlier rows, so a wall idle there must stay beyond every
    kernel's radius of every mover until x* at least. Marking columns (not each mover's 27 cells)
    lets a wall read one z per column rather than all 125 cells around it."""
    idle = False
    if info[i].kind == WALL:
        idle = True
        halo = ti.static(idle_halo(reach))
        for ox, oy in ti.ndrange((-halo, halo + 1), (-halo, halo + 1)):
            cx, cy = ci[0] + ox, ci[1] + oy
            if cx >= 0 and cx < dims[0] and cy >= 0 and cy < dims[1]:
                if movers[linear(ti.Vector([cx, cy, ci[2]]), dims)] != 0:
                    idle = False
                    break  # one mover decides it
    return idle


@ti.func
def _column(cells, cx, cy, z0, z1, dims):
    """The slot range of cells z0..z1 of column (cx, cy) on the dense grid (particles sorted by
    cell, z fastest: one contiguous range); empty for a column outside the grid."""
    first, last = 0, 0
    if cx >= 0 and cx < dims[0] and cy >= 0 and cy < dims[1]:
        first = cells[linear(ti.Vector([cx, cy, z0]), dims)]
        last = cells[linear(ti.Vector([cx, cy, z1]), dims) + 1]
    return first, last


@ti.func
def _row_columns(i, xi, ci, dyn, cells, dims, reach: ti.template(), pad, base, width, r2, r2_near,
                 split: ti.template()):
    """Row i on the dense grid: particles are sorted by cell with z fastest, so the
    ``2 reach + 1`` cells of one (x, y) column are one contiguous slot range. Every column of the
    ``(2 reach + 1)^2`` is searched whole: the candidates' distance tests are not what the kernel
    waits on, so cutting the columns to the sphere does not pay."""
    m = 0
    mn = 0
    z0 = ti.max(ci[2] - reach, 0)
    z1 = ti.min(ci[2] + reach, dims[2] - 1)
    for ox, oy in ti.ndrange((-reach, reach + 1), (-reach, reach + 1)):  # serial: small code
        first, last = _column(cells, ci[0] + ox, ci[1] + oy, z0, z1, dims)
        for j in range(first, last):
            if j != i:
                mn, m = _keep(pad, base, width, (dyn[j].x - xi).norm_sqr(), r2, r2_near, j, mn, m, split)
    return mn, m


@ti.func
def _row_lists(i, xi, ci, dyn, lists, dims, reach: ti.template(), pad, base, width, r2, r2_near,
               split: ti.template()):
    """Row i on the sparse grid: the per-cell lists of the ``(2 reach + 1)^3`` cells."""
    m = 0
    mn = 0
    for ox, oy, oz in ti.ndrange((-reach, reach + 1), (-reach, reach + 1), (-reach, reach + 1)):
        c = ci + ti.Vector([ox, oy, oz])
        if (c >= 0).all() and (c < dims).all():
            for k in range(ti.length(lists.parent(), c)):
                j = lists[c[0], c[1], c[2], k]
                if j != i:
                    mn, m = _keep(pad, base, width, (dyn[j].x - xi).norm_sqr(), r2, r2_near, j, mn, m, split)
    return mn, m


@ti.kernel
def _pairs(dense: ti.template(), n: ti.i32, dyn: ti.template(), info: ti.template(), cells: ti.template(),
           movers: ti.template(), skip_idle: ti.i32, r2: float, r2_near: float, lo: f64x3, inv_h: float,
           dims: ivec3, reach: ti.template(), split: ti.template(), width: ti.i32, nb_count: ti.template(),
           nb_near: ti.template(), pad: ti.template()) -> ti.i32:
    """One pass: each row's neighbours within sqrt(r2) into ``pad[i * width ..]``, with ``split``
    tagged near (within sqrt(r2_near)) or not (see :func:`_keep`), while the row fits its
    ``width``; their numbers into ``nb_count`` and ``nb_near``; returns the longest row.

    ``dense``: ``cells`` are the dense grid's cell starts (``(2 reach + 1)^2`` slot ranges a
    particle), else the sparse grid's per-cell lists (``movers`` unused). Dummies get no row;
    on the dense grid with ``skip_idle`` neither does an idle wall particle (nothing that moves
    within the cells around it: it is a free-surface particle with p = 0 whether it has a row
    or not).
    """
    longest = 0
    for k_ in range(n):
        i = spread(k_, n)  # deal the blocks round the threads
        xi = dyn[i].x
        ci = cell_of(xi, lo, inv_h, dims)
        m = 0
        mn = 0
        base = i * width
        skip = info[i].kind == DUMMY
        if ti.static(dense):
            if not skip and skip_idle != 0:
                skip = _idle_wall(info, movers, i, ci, dims, reach)
        if not skip:
            if ti.static(dense):
                mn, m = _row_columns(i, xi, ci, dyn, cells, dims, reach, pad, base, width, r2, r2_near, split)
            else:
                mn, m = _row_lists(i, xi, ci, dyn, cells, dims, reach, pad, base, width, r2, r2_near, split)
        nb_count[i] = m
        nb_near[i] = mn
        ti.atomic_max(longest, m)
    return longest


@ti.kernel
def _missing(n: ti.i32, dyn: ti.template(), info: ti.template(), x_built: ti.template(), rows: ti.template(),
             cells: ti.template(), half2: float, far2: float, r2: float, near2: float, r2_near: float, lo: f64x3,
             inv_h: float, dims: ivec3, reach: ti.template()) -> ti.i32:
    """Pairs the rows lack that a reader needs, after moves since the build of at most
    :meth:`DenseGrid.pair_reach`: now within sqrt(far2) but at the build not within the list's
    sqrt(r2), or now within sqrt(near2) but then not within the near part's sqrt(r2_near); and
    idle wall particles (no row) now within :func:`idle_halo` cells of a mover.

    A pair closes in by at most |d_i| + |d_j| (d: the move since the build), so one the rows lack
    has a particle that moved more than half the slack (``half2``). Each such particle looks
    through the cells within :func:`idle_halo` of its own now; their particles are still sorted by
    where they stood at the build, and a partner now within ``r - slack`` stood within
    ``r - slack + |d_j|`` of it, inside those cells while the move is within the pair reach. An
    idle wall is one with no mover in those cells at the build (:func:`_idle_wall`): a mover that
    moved in since, past half the slack, counts as a lacking pair, one that moved less is covered
    by the margin as before. A moved wall particle (an inflow's, the bed's) counts as one too: the
    check does not follow moving walls. A moved particle with no partner closing in, or one moving
    with its neighbours (a jet thrown by its own pressure gradient), costs its own search and no
    rebuild."""
    missing = 0
    for k_ in range(n):
        i = spread(k_, n)  # deal the blocks round the threads: moved particles come in clusters
        xi = dyn[i].x
        xb = x_built[i]
        if (xi - xb).norm_sqr() > half2:
            if not _moving(info[i].kind):
                missing += 1
            else:
                halo = ti.static(idle_halo(reach))
                ci = cell_of(xi, lo, inv_h, dims)
                z0 = ti.max(ci[2] - halo, 0)
                z1 = ti.min(ci[2] + halo, dims[2] - 1)
                for ox, oy in ti.ndrange((-halo, halo + 1), (-halo, halo + 1)):
                    first, last = _column(cells, ci[0] + ox, ci[1] + oy, z0, z1, dims)
                    for j in range(first, last):
                        if j != i:
                            if info[j].kind == WALL and rows[j] == 0:  # an idle wall in the cells
                                missing += 1
                            else:
                                now2 = (dyn[j].x - xi).norm_sqr()
                                if now2 < far2:  # far2 >= near2: the near radius is the shorter
                                    was2 = (x_built[j] - xb).norm_sqr()
                                    if was2 >= r2 or (now2 < near2 and was2 >= r2_near):
                                        missing += 1
    return missing


class DenseGrid:
    """Counting-sort cell grid; :meth:`bin` reorders the particles by cell."""

    name = "dense"
    #: cells per neighbour radius: z-contiguous columns make 125 cells of r/2 cheaper than 27 of r
    reach = 2

    def __init__(self, spec: GridSpec, capacity: int):
        self.spec = spec
        fb = ti.FieldsBuilder()
        self.count = ti.field(ti.i32)
        self.movers = ti.field(ti.i8)    # 1: a water or gravel particle within idle_halo cells in z
        self.start = ti.field(ti.i32)
        self.sums = ti.field(ti.i32)
        self.dest = ti.field(ti.i32)
        self.order = ti.field(ti.i32)    # particle of each sorted slot
        fb.dense(ti.i, spec.ncell).place(self.count)
        fb.dense(ti.i, spec.ncell).place(self.movers)
        fb.dense(ti.i, spec.ncell + 1).place(self.start)
        fb.dense(ti.i, block_count(spec.ncell) + 1).place(self.sums)
        fb.dense(ti.i, capacity).place(self.dest)
        fb.dense(ti.i, capacity).place(self.order)
        self._tree = fb.finalize()

    def bin(self, p) -> None:
        lo, inv_h, dims = self.spec.args()
        _bin_dense(p.n, p.dyn, p.info, p.cell, p.rank, self.count, self.movers, self.spec.ncell, lo, inv_h, dims,
                   self.spec.reach)
        exclusive_scan(self.count, self.spec.ncell, self.start, self.sums)
        _dest_dense(p.n, self.spec.ncell, p.cell, p.rank, self.start, self.order, self.dest)
        reorder(p.n, p.dyn, p.info, p.dyn_sorted, p.info_sorted, p.nd, p.surface, p.nd_sorted,
                p.surface_sorted, self.dest)

    def pairs(self, p, r_list: float, r_near: float, split: bool, nl, skip_idle: bool) -> int:
        lo, inv_h, dims = self.spec.args()
        return int(_pairs(True, p.n, p.dyn, p.info, self.start, self.movers, int(skip_idle), r_list * r_list,
                          r_near * r_near, lo, inv_h, dims, self.spec.reach, split, nl.width, nl.count,
                          nl.near, nl.pad))

    def pair_reach(self, r_list: float, slack: float) -> float:
        """The largest move since the sort :meth:`missing` can follow: a partner now within
        ``r_list - slack`` of a particle then stood within the :func:`idle_halo` cells around it."""
        return idle_halo(self.spec.reach) * self.spec.h - (r_list - slack)

    def missing(self, p, nl, r_list: float, r_near: float, slack: float) -> int:
        """Pairs within ``r_list - slack`` (``r_near - slack`` in the near part) the rows of ``nl``
        lack, and idle walls a moved mover came near (:func:`_missing`), every particle having
        moved at most :meth:`pair_reach` since the sort."""
        lo, inv_h, dims = self.spec.args()
        near = max(r_near - slack, 0.0)
        return int(_missing(p.n, p.dyn, p.info, p.x_built, nl.count, self.start, (0.5 * slack) ** 2,
                            (r_list - slack) ** 2, r_list * r_list, near * near, r_near * r_near, lo, inv_h,
                            dims, self.spec.reach))

    def destroy(self) -> None:
        self._tree.destroy()


# --------------------------------------------------------------------------- sparse

SPARSE_BLOCK = 4


@ti.kernel
def _bin_sparse(n: ti.i32, dyn: ti.template(), lists: ti.template(), lo: f64x3, inv_h: float,
                dims: ivec3):
    for i in range(n):
        c = cell_of(dyn[i].x, lo, inv_h, dims)
        ti.append(lists.parent(), c, i)


@ti.kernel
def _rank_sparse(n: ti.i32, dyn: ti.template(), lists: ti.template(), rank: ti.template(), lo: f64x3,
                 inv_h: float, dims: ivec3):
    """Each particle's place in its cell's list in index order: the particles of its cell with a
    smaller index (the appends of :func:`_bin_sparse` land in the order the threads take)."""
    for i in range(n):
        c = cell_of(dyn[i].x, lo, inv_h, dims)
        r = 0
        for k in range(ti.length(lists.parent(), c)):
            r += ti.select(lists[c[0], c[1], c[2], k] < i, 1, 0)
        rank[i] = r


@ti.kernel
def _place_sparse(n: ti.i32, dyn: ti.template(), lists: ti.template(), rank: ti.template(), lo: f64x3,
                  inv_h: float, dims: ivec3):
    """Rewrite each cell's list in index order (the ranks of :func:`_rank_sparse`)."""
    for i in range(n):
        c = cell_of(dyn[i].x, lo, inv_h, dims)
        lists[c[0], c[1], c[2], rank[i]] = i


class SparseGrid:
    """Pointer-block cell grid with per-cell dynamic lists; particles are not reordered.

    Each cell's list is put in index order after the appends, so a neighbour row, and every sum
    over it, comes out the same on any thread count."""

    name = "sparse"
    #: per-cell lists cost a lookup per cell: 27 cells of r
    reach = 1

    def __init__(self, spec: GridSpec, capacity: int, max_per_cell: int = 256):
        self.spec = spec
        nblocks = [int(math.ceil(d / SPARSE_BLOCK)) for d in spec.dims]
        fb = ti.FieldsBuilder()
        self.lists = ti.field(ti.i32)
        self.block = fb.pointer(ti.ijk, nblocks)
        self.block.dense(ti.ijk, SPARSE_BLOCK).dynamic(ti.l, max_per_cell, chunk_size=16).place(self.lists)
        self.rank = ti.field(ti.i32)  # each particle's place in its cell's list
        fb.dense(ti.i, capacity).place(self.rank)
        self._tree = fb.finalize()

    def bin(self, p) -> None:
        self.block.deactivate_all()
        lo, inv_h, dims = self.spec.args()
        _bin_sparse(p.n, p.dyn, self.lists, lo, inv_h, dims)
        _rank_sparse(p.n, p.dyn, self.lists, self.rank, lo, inv_h, dims)   # index order in each cell:
        _place_sparse(p.n, p.dyn, self.lists, self.rank, lo, inv_h, dims)  # the same on any thread count

    def pairs(self, p, r_list: float, r_near: float, split: bool, nl, skip_idle: bool) -> int:
        lo, inv_h, dims = self.spec.args()
        return int(_pairs(False, p.n, p.dyn, p.info, self.lists, self.lists, 0, r_list * r_list,
                          r_near * r_near, lo, inv_h, dims, self.spec.reach, split, nl.width, nl.count,
                          nl.near, nl.pad))

    def pair_reach(self, r_list: float, slack: float) -> float:
        """No pair check here (the cells' lists were filled from positions since moved): a
        particle past half the slack rebuilds."""
        return -math.inf

    def destroy(self) -> None:
        self._tree.destroy()


GRIDS = {"dense": DenseGrid, "sparse": SparseGrid}


# --------------------------------------------------------------------------- CSR list


@ti.kernel
def _moved(n: ti.i32, dyn: ti.template(), x_built: ti.template(), half2: float) -> ti.types.vector(2, ti.f64):
    """max_i |x_i - x_built_i|^2 over the live particles (walls too: an inflow and the bed move
    them), and how many moved more than sqrt(half2)."""
    worst = 0.0
    moved = 0
    for i in range(n):
        m2 = (dyn[i].x - x_built[i]).norm_sqr()
        ti.atomic_max(worst, m2)
        moved += ti.select(m2 > half2, 1, 0)
    return ti.Vector([worst, moved], ti.f64)


@ti.kernel
def _mark_built(n: ti.i32, dyn: ti.template(), x_built: ti.template()):
    for i in range(n):
        x_built[i] = dyn[i].x


@ti.kernel
def _compact(n: ti.i32, count: ti.template(), near: ti.template(), offsets: ti.template(), pad: ti.template(),
             width: ti.i32, j: ti.template(), start: ti.template(), near_end: ti.template(), end: ti.template()):
    """Copy each padded row of tagged entries (:func:`_keep`) to its CSR slots from
    ``offsets[i]``, the near ones first: a stable partition by the tag bit, branch-free (each
    entry goes to the next near or the next far slot by a select)."""
    for k_ in range(n):
        i = spread(k_, n)  # deal the blocks round the threads
        base = i * width
        a = offsets[i]
        b = offsets[i] + near[i]   # next far slot
        for m in range(count[i]):
            v = pad[base + m]
            tag = v & 1
            j[ti.select(tag == 1, a, b)] = v >> 1
            a += tag
            b += 1 - tag
        start[i] = offsets[i]
        near_end[i] = offsets[i] + near[i]
        end[i] = offsets[i] + count[i]


@ti.kernel
def _padded(n: ti.i32, count: ti.template(), width: ti.i32, start: ti.template(), near_end: ti.template(),
            end: ti.template()):
    """Rows read where the search wrote them (all near: no partition to make): row i is
    ``pad[i * width ..]``."""
    for i in range(n):
        start[i] = i * width
        near_end[i] = i * width + count[i]
        end[i] = i * width + count[i]


#: the pair check (:meth:`DenseGrid.missing`) costs each particle past half the slack a search of
#: 343 cells where a row's takes 125, so past this share of them it would cost 5 % of the search pass
#: (itself two thirds of a build) on top of the build it may not save: rebuild at once
PAIR_CHECK_SHARE = 0.02


class Rows(NamedTuple):
    """The neighbour rows as kernels read them (a ``ti.template()`` argument): row i is
    ``j[start[i] .. end[i]-1]``, its near part (within ``r_near``) ``j[start[i] .. near_end[i]-1]``;
    ``room[i]`` is where row i starts in an array laid out by rows (the compact CSR offsets).
    Taichi keys a tuple template by its fields, so a view taken after a reallocation compiles anew."""

    start: object
    near_end: object
    end: object
    j: object
    room: object


class NeighborList:
    """Neighbour rows within ``r_list``; grows on overflow.

    A build is one search pass into rows padded to ``width`` slots and a scan of the row lengths
    (``offsets``: where each row would start in a compact CSR, its room in any array laid out by
    rows, such as the PPE's scratch). Rows split into a near and a far part are then copied,
    partitioned, into compact CSR slots (cheaper than a second search pass); rows all near are
    read where the search wrote them, in the padding. Either way kernels read the :class:`Rows`.
    """

    def __init__(self, capacity: int, slots: int, width: int = 64):
        if capacity >= 2**30:  # a padded entry is 2 j + near in an int32
            raise ValueError(f"neighbour list capacity {capacity}: allowed below 2^30 particles")
        self.capacity = capacity
        self._tree = None       # the compact slots' tree: allocated by the first split build
        self._pad_tree = None
        self._alloc_rows()
        self.slots = int(slots)  # room for the compact rows (and for arrays laid out by rows)
        self._compact_j = None
        self._alloc_pad(width)
        self.total = 0
        self.split = True   # whether the last build's rows were split (compact) or read padded
        self.version = -1   # Particles.version at the last build (-1: never built)
        self.skip_idle = False  # whether that build skipped the idle wall particles
        self.builds = 0     # builds so far (refresh and rebuild)
        self.checks = 0     # refresh calls so far
        self.pair_kept = 0  # refresh calls a particle past half the slack, kept by the pair check

    @property
    def j(self):
        """The field the rows' entries are read from: the compact CSR slots, or the padding."""
        return self._compact_j if self.split else self.pad

    @property
    def rows(self) -> Rows:
        """The rows of the last build, for kernels (:class:`Rows`)."""
        return Rows(self.start, self.near_end, self.end, self.j, self.offsets)

    def _alloc_rows(self):
        fb = ti.FieldsBuilder()
        self.count = ti.field(ti.i32)
        self.near = ti.field(ti.i32)
        self.start = ti.field(ti.i32)
        self.near_end = ti.field(ti.i32)
        self.end = ti.field(ti.i32)
        self.offsets = ti.field(ti.i32)
        self.sums = ti.field(ti.i32)
        for f in (self.count, self.near, self.start, self.near_end, self.end):
            fb.dense(ti.i, self.capacity).place(f)
        fb.dense(ti.i, self.capacity + 1).place(self.offsets)
        fb.dense(ti.i, block_count(self.capacity) + 1).place(self.sums)
        self._rows_tree = fb.finalize()

    def _alloc_compact(self):
        """The compact slots split rows are copied into (``slots`` of them); rows all near are read
        in the padding and need none."""
        if self._tree is not None:
            self._tree.destroy()
        fb = ti.FieldsBuilder()
        self._compact_j = ti.field(ti.i32)
        fb.dense(ti.i, self.slots).place(self._compact_j)
        self._tree = fb.finalize()

    def _alloc_pad(self, width: int):
        if self._pad_tree is not None:
            self._pad_tree.destroy()
        self.width = int(width)
        fb = ti.FieldsBuilder()
        self.pad = ti.field(ti.i32)
        fb.dense(ti.i, self.capacity * self.width).place(self.pad)
        self._pad_tree = fb.finalize()

    def build(self, grid, p, r_list: float, r_near: float | None = None, skip_idle: bool = False) -> int:
        """Fill the rows for the live particles; returns the number of pairs stored.

        Each row lists its neighbours within ``r_near`` (default ``r_list``) first: those are
        slots ``start[i] .. near_end[i]-1`` of :attr:`j`, for the kernels of the shorter radius.
        ``skip_idle``: no rows for idle wall particles (dense grid only; see ``_pairs``).
        """
        r_near = r_list if r_near is None else min(r_near, r_list)
        split = r_near < r_list  # rows tagged near/far and partitioned, else read as found
        longest = grid.pairs(p, r_list, r_near, split, self, skip_idle)
        if longest > self.width:  # a row overflowed its padding: widen and search again
            self._alloc_pad(int(longest * 1.25) + 1)
            grid.pairs(p, r_list, r_near, split, self, skip_idle)
        exclusive_scan(self.count, p.n, self.offsets, self.sums)
        total = int(self.offsets[p.n])
        if total > self.slots:  # the compact slots, and the room of arrays laid out by rows
            self.slots = int(total * 1.25) + 1
        self.split = split
        if split:
            if self._compact_j is None or self._compact_j.shape[0] != self.slots:
                self._alloc_compact()
            _compact(p.n, self.count, self.near, self.offsets, self.pad, self.width, self._compact_j, self.start,
                     self.near_end, self.end)
        else:
            _padded(p.n, self.count, self.width, self.start, self.near_end, self.end)
        self.total = total
        return total

    def rebuild(self, grid, p, r_list: float, r_near: float | None = None, skip_idle: bool = False) -> int:
        """Sort the particles by cell, build the rows and remember where each particle stood."""
        grid.bin(p)
        total = self.build(grid, p, r_list, r_near, skip_idle)
        _mark_built(p.n, p.dyn, p.x_built)
        self.version = p.version
        self.skip_idle = bool(skip_idle)
        self.builds += 1
        return total

    def refresh(self, grid, p, r_list: float, r_near: float | None, skin: float,
                skip_idle: bool = False, pair_check: bool = True, before_rebuild=None) -> bool:
        """Rebuild (:meth:`rebuild`) only if the rows may miss a pair within ``r_list - skin``
        (their near parts one within ``r_near - skin``): the particles changed since the build, or
        one of them moved more than ``skin / 2``. ``skin`` is the slack the next reader allows: the
        list's own skin, or more for a reader of a shorter radius (``Simulation.refresh_neighbors``,
        ``near_reach``). With ``pair_check``, when every particle moved at most the grid's
        ``pair_reach`` and few (:data:`PAIR_CHECK_SHARE`) more than half the skin, those few look
        for a pair the rows lack (:meth:`DenseGrid.missing`) and the list is rebuilt only if one
        does. ``before_rebuild``: called once a rebuild is decided, before it (it may change the
        particle set: the deferred outflow). Returns whether it rebuilt."""
        self.checks += 1
        r_near = r_list if r_near is None else min(r_near, r_list)
        if p.version == self.version:
            half2 = (0.5 * skin) ** 2
            worst, moved = (float(v) for v in _moved(p.n, p.dyn, p.x_built, half2))
            if worst <= half2:
                return False
            reach = grid.pair_reach(r_list, skin)
            if pair_check and reach > 0 and worst <= reach * reach and moved <= PAIR_CHECK_SHARE * p.n:
                if grid.missing(p, self, r_list, r_near, skin) == 0:
                    self.pair_kept += 1
                    return False
        if before_rebuild is not None:
            before_rebuild()
        self.rebuild(grid, p, r_list, r_near, skip_idle)
        return True

    def to_csr(self, n: int, near: bool = False):
        """The rows as a compact CSR on the host: ``(start, j)`` with row i ``j[start[i]:start[i+1]]``,
        and with ``near`` the ends of their near parts too: ``(start, j, near_end)``."""
        count = self.count.to_numpy()[:n].astype(np.int64)
        at = self.start.to_numpy()[:n].astype(np.int64)
        start = np.concatenate([[0], np.cumsum(count)])
        j = self.j.to_numpy()[np.repeat(at - start[:-1], count) + np.arange(start[-1])]
        if not near:
            return start, j
        return start, j, start[:-1] + self.near.to_numpy()[:n]

    def destroy(self) -> None:
        for tree in (self._rows_tree, self._tree, self._pad_tree):
            if tree is not None:
                tree.destroy()
