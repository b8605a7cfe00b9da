"""Neighbour search: a cell grid held in SNodes and a CSR neighbour list.

Two grids with one interface (``bin(particles)`` then ``build_list``):

- :class:`DenseGrid` — a counting sort over a dense array of cells. Particles
  are reordered by cell (one struct assignment each, stable ids kept), so a
  cell's particles are the contiguous slots ``start[c] .. start[c+1]-1`` and
  neighbour reads are local in memory.
- :class:`SparseGrid` — ``pointer`` blocks of 4^3 cells, each cell a
  ``dynamic`` list of particle indices: memory only where particles are.

Cells are of size ``h >= r_list``, so all neighbours within ``r_list`` lie in
the 27 cells around a particle's own. A particle outside the grid's box is
binned into the nearest boundary cell (the stability guard reports it).

:class:`NeighborList` stores, for every live particle except dummies (which
only count toward their neighbours' density), the indices of all particles
within ``r_list`` (itself excluded) as CSR rows ``start[i] ..
start[i+1]-1`` of ``j``. The list grows (a new SNode tree) when it overflows.
"""


import math

import numpy as np
import taichi as ti

from .scan import block_count, exclusive_scan
from .state import Kind, reorder

DUMMY = int(Kind.DUMMY)

ivec3 = ti.types.vector(3, ti.i32)
f64x3 = ti.types.vector(3, ti.f64)  # host constants travel as f64, cast inside


class GridSpec:
    """A box ``[lo, lo + dims*h]`` of cubic cells of side ``h``."""

    def __init__(self, lo, hi, h: float):
        lo = np.asarray(lo, dtype=float)
        hi = np.asarray(hi, dtype=float)
        if np.any(hi <= lo):
            raise ValueError(f"grid box is empty: lo={lo.tolist()} hi={hi.tolist()}")
        self.h = float(h)
        self.lo = lo
        self.dims = np.maximum(1, np.ceil((hi - lo) / h).astype(int))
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


# --------------------------------------------------------------------------- dense


@ti.kernel
def _bin_dense(n: ti.i32, dyn: ti.template(), cell: ti.template(), rank: ti.template(),
               count: ti.template(), ncell: ti.i32, lo: f64x3, inv_h: float, dims: ivec3):
    for c in range(ncell):
        count[c] = 0
    for i in range(n):
        c = linear(cell_of(dyn[i].x, lo, inv_h, dims), dims)
        cell[i] = c
        rank[i] = ti.atomic_add(count[c], 1)


@ti.kernel
def _dest_dense(n: ti.i32, cell: ti.template(), rank: ti.template(), start: ti.template(),
                dest: ti.template()):
    for i in range(n):
        dest[i] = start[cell[i]] + rank[i]


@ti.kernel
def _pairs(fill: ti.template(), sorted_cells: ti.template(), n: ti.i32, dyn: ti.template(),
           info: ti.template(), cells: ti.template(), r2: float, lo: f64x3, inv_h: float, dims: ivec3,
           nb_count: ti.template(), nb_start: ti.template(), nb_j: ti.template()):
    """Count (``fill`` False) or write (True) each row's neighbours within sqrt(r2).

    ``sorted_cells``: ``cells`` is the dense grid's ``start`` array (a cell's
    particles are slots start[c] .. start[c+1]-1); else the sparse grid's
    per-cell dynamic lists.
    """
    for i in range(n):
        xi = dyn[i].x
        ci = cell_of(xi, lo, inv_h, dims)
        m = 0
        base = 0
        if ti.static(fill):
            base = nb_start[i]
        for ox, oy, oz in ti.ndrange((-1, 2), (-1, 2), (-1, 2)):  # a serial loop: small code, fast compile
            c = ci + ti.Vector([ox, oy, oz])
            if info[i].kind != DUMMY and (c >= 0).all() and (c < dims).all():
                first, last = 0, 0
                if ti.static(sorted_cells):
                    lc = linear(c, dims)
                    first, last = cells[lc], cells[lc + 1]
                else:
                    last = ti.length(cells.parent(), c)
                for k in range(first, last):
                    j = k
                    if ti.static(not sorted_cells):
                        j = cells[c[0], c[1], c[2], k]
                    if j != i and (dyn[j].x - xi).norm_sqr() < r2:
                        if ti.static(fill):
                            nb_j[base + m] = j
                        m += 1
        if ti.static(not fill):
            nb_count[i] = m


class DenseGrid:
    """Counting-sort cell grid; :meth:`bin` reorders the particles by cell."""

    name = "dense"

    def __init__(self, spec: GridSpec, capacity: int):
        self.spec = spec
        fb = ti.FieldsBuilder()
        self.count = ti.field(ti.i32)
        self.start = ti.field(ti.i32)
        self.sums = ti.field(ti.i32)
        self.dest = ti.field(ti.i32)
        fb.dense(ti.i, spec.ncell).place(self.count)
        fb.dense(ti.i, spec.ncell + 1).place(self.start)
        fb.dense(ti.i, block_count(spec.ncell) + 1).place(self.sums)
        fb.dense(ti.i, capacity).place(self.dest)
        self._tree = fb.finalize()

    def bin(self, p) -> None:
        lo, inv_h, dims = self.spec.args()
        _bin_dense(p.n, p.dyn, p.cell, p.rank, self.count, self.spec.ncell, lo, inv_h, dims)
        exclusive_scan(self.count, self.spec.ncell, self.start, self.sums)
        _dest_dense(p.n, p.cell, p.rank, self.start, self.dest)
        reorder(p.n, p.dyn, p.info, p.dyn_sorted, p.info_sorted, self.dest)

    def pairs(self, fill: bool, p, r_list: float, nl) -> None:
        lo, inv_h, dims = self.spec.args()
        _pairs(fill, True, p.n, p.dyn, p.info, self.start, r_list * r_list, lo, inv_h, dims,
               nl.count, nl.start, nl.j)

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


class SparseGrid:
    """Pointer-block cell grid with per-cell dynamic lists; particles are not reordered."""

    name = "sparse"

    def __init__(self, spec: GridSpec, capacity: int, max_per_cell: int = 256):
        self.spec = spec
        nblocks = [int(math.ceil(d / SPARSE_BLOCK)) for d in spec.dims]
        fb = ti.FieldsBuilder()
        self.lists = ti.field(ti.i32)
        self.block = fb.pointer(ti.ijk, nblocks)
        self.block.dense(ti.ijk, SPARSE_BLOCK).dynamic(ti.l, max_per_cell, chunk_size=16).place(self.lists)
        self._tree = fb.finalize()

    def bin(self, p) -> None:
        self.block.deactivate_all()
        lo, inv_h, dims = self.spec.args()
        _bin_sparse(p.n, p.dyn, self.lists, lo, inv_h, dims)

    def pairs(self, fill: bool, p, r_list: float, nl) -> None:
        lo, inv_h, dims = self.spec.args()
        _pairs(fill, False, p.n, p.dyn, p.info, self.lists, r_list * r_list, lo, inv_h, dims,
               nl.count, nl.start, nl.j)

    def destroy(self) -> None:
        self._tree.destroy()


GRIDS = {"dense": DenseGrid, "sparse": SparseGrid}


# --------------------------------------------------------------------------- CSR list


class NeighborList:
    """CSR rows of neighbour indices within ``r_list``; grows on overflow."""

    def __init__(self, capacity: int, slots: int):
        self.capacity = capacity
        self._tree = None
        self._alloc_rows()
        self._alloc_slots(slots)

    def _alloc_rows(self):
        fb = ti.FieldsBuilder()
        self.count = ti.field(ti.i32)
        self.start = ti.field(ti.i32)
        self.sums = ti.field(ti.i32)
        fb.dense(ti.i, self.capacity).place(self.count)
        fb.dense(ti.i, self.capacity + 1).place(self.start)
        fb.dense(ti.i, block_count(self.capacity) + 1).place(self.sums)
        self._rows_tree = fb.finalize()

    def _alloc_slots(self, slots: int):
        if self._tree is not None:
            self._tree.destroy()
        self.slots = int(slots)
        fb = ti.FieldsBuilder()
        self.j = ti.field(ti.i32)
        fb.dense(ti.i, self.slots).place(self.j)
        self._tree = fb.finalize()

    def build(self, grid, p, r_list: float) -> int:
        """Fill the rows for the live particles; returns the number of pairs stored."""
        grid.pairs(False, p, r_list, self)
        exclusive_scan(self.count, p.n, self.start, self.sums)
        total = int(self.start[p.n])
        if total > self.slots:
            self._alloc_slots(int(total * 1.25) + 1)
        grid.pairs(True, p, r_list, self)
        self.total = total
        return total

    def to_csr(self, n: int):
        start = self.start.to_numpy()[: n + 1]
        return start, self.j.to_numpy()[: start[-1]]

    def destroy(self) -> None:
        self._rows_tree.destroy()
        if self._tree is not None:
            self._tree.destroy()
