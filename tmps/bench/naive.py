"""The speed issue's naive Jacobi-PCG, rebuilt as a baseline to time beside tmps's solve.

The issue measured a naive Taichi MPS step (f32, Jacobi-PCG to 1e-6) whose CG was 93 % of the
step: neighbour rows stored in padded slots of 64, and a Python-side CG loop of three kernel
launches per iteration, each reduction read back to the host:

.. math::
   q = A p,\\; \\alpha = \\frac{r\\cdot z}{p\\cdot q};\\quad
   x \\mathrel{+}= \\alpha p,\\; r \\mathrel{-}= \\alpha q,\\; z = r / \\mathrm{diag}(A),\\;
   \\beta = \\frac{r\\cdot z}{(r\\cdot z)_{old}};\\quad p = z + \\beta p

This is that solver over the matrix :class:`tmps.mps.pressure.PressureSolver` assembled, for
``tmps bench speed`` only; no run uses it. By default its rows are the solver's, in the cell-sorted
particle order, so the baseline keeps the sort's locality; with ``order`` (a permutation of the
rows: ``order[r]`` is the solver's row that becomes row ``r``) it holds them in another order, such
as the particles' id order, the order of a code that never sorts them.
"""

import numpy as np
import taichi as ti
from taichi.lang.util import to_numpy_type

#: slots per padded row (the naive code's)
WIDTH = 64


@ti.kernel
def _start(rows: ti.i32, diag: ti.template(), rhs: ti.template(), x: ti.template(), r: ti.template(),
           z: ti.template(), p: ti.template()) -> ti.types.vector(2, ti.f64):
    rz = ti.f64(0.0)
    bb = ti.f64(0.0)
    for k in range(rows):  # x = 0, r = b, z = p = r / diag
        x[k] = 0.0
        r[k] = rhs[k]
        z[k] = rhs[k] / diag[k]
        p[k] = z[k]
        rz += ti.cast(r[k] * z[k], ti.f64)
        bb += ti.cast(r[k] * r[k], ti.f64)
    return ti.Vector([rz, bb])


@ti.kernel
def _matvec(rows: ti.i32, width: ti.i32, diag: ti.template(), col: ti.template(), val: ti.template(),
            p: ti.template(), q: ti.template()) -> ti.f64:
    pq = ti.f64(0.0)
    for k in range(rows):
        s = diag[k] * p[k]
        for m in range(width):
            c = col[k * width + m]
            if c >= 0:
                s += val[k * width + m] * p[c]
        q[k] = s
        pq += ti.cast(p[k] * s, ti.f64)
    return pq


@ti.kernel
def _update(rows: ti.i32, alpha: ti.f64, diag: ti.template(), p: ti.template(), q: ti.template(),
            x: ti.template(), r: ti.template(), z: ti.template()) -> ti.types.vector(2, ti.f64):
    rz = ti.f64(0.0)
    rr = ti.f64(0.0)
    for k in range(rows):
        x[k] += ti.cast(alpha, float) * p[k]
        r[k] -= ti.cast(alpha, float) * q[k]
        z[k] = r[k] / diag[k]
        rz += ti.cast(r[k] * z[k], ti.f64)
        rr += ti.cast(r[k] * r[k], ti.f64)
    return ti.Vector([rz, rr])


@ti.kernel
def _direction(rows: ti.i32, beta: ti.f64, z: ti.template(), p: ti.template()):
    for k in range(rows):
        p[k] = z[k] + ti.cast(beta, float) * p[k]


class NaiveCG:
    """The padded-row, three-launch Jacobi-PCG over a copy of ``solver``'s assembled system.

    Owns its SNode tree; ``destroy()`` frees it.
    """

    def __init__(self, solver, width: int = WIDTH, order: np.ndarray | None = None):
        rows = solver.rows
        start = solver.mstart.to_numpy()[: rows + 1]
        counts = np.diff(start)
        order = np.arange(rows) if order is None else np.asarray(order, np.int64)
        if not np.array_equal(np.sort(order), np.arange(rows)):
            raise ValueError(f"order must be a permutation of the {rows} rows")
        self.order = order
        if counts.size and counts.max() > width:
            raise ValueError(f"a PPE row has {int(counts.max())} entries, more than the naive code's {width} slots "
                             "(its PPE used the 2.1 d Laplacian radius)")
        self.rows, self.width = rows, width
        fb = ti.FieldsBuilder()
        self.diag, self.rhs, self.x, self.r, self.z, self.p, self.q = (ti.field(float) for _ in range(7))
        for f in (self.diag, self.rhs, self.x, self.r, self.z, self.p, self.q):
            fb.dense(ti.i, max(rows, 1)).place(f)
        self.col, self.val = ti.field(ti.i32), ti.field(float)
        fb.dense(ti.i, max(rows * width, 1)).place(self.col)
        fb.dense(ti.i, max(rows * width, 1)).place(self.val)
        self._tree = fb.finalize()
        nnz = int(start[-1])
        mcol, mval = solver.mcol.to_numpy()[:nnz], solver.mval.to_numpy()[:nnz]
        new_of = np.empty(rows, np.int64)
        new_of[order] = np.arange(rows)  # the naive row of each solver row
        row = np.repeat(np.arange(rows), counts)
        slot = new_of[row] * width + (np.arange(nnz) - start[row])
        fdt = to_numpy_type(self.val.dtype)
        col = np.full(rows * width, -1, np.int32)
        val = np.zeros(rows * width, fdt)
        col[slot], val[slot] = new_of[mcol], mval
        self.col.from_numpy(col)
        self.val.from_numpy(val)
        self.diag.from_numpy(solver.diag.to_numpy()[:rows][order].astype(fdt))
        self.rhs.from_numpy(solver.rhs.to_numpy()[:rows][order].astype(fdt))

    def solve(self, tol: float, max_iter: int) -> tuple[int, float]:
        """From x = 0 to |r| / |b| < ``tol``; returns (iterations, relative residual)."""
        rz, bb = (float(v) for v in _start(self.rows, self.diag, self.rhs, self.x, self.r, self.z, self.p))
        if bb == 0.0:
            return 0, 0.0
        rr, it = bb, 0
        while rr > tol * tol * bb and it < max_iter:
            pq = _matvec(self.rows, self.width, self.diag, self.col, self.val, self.p, self.q)
            upd = _update(self.rows, rz / pq, self.diag, self.p, self.q, self.x, self.r, self.z)
            rz_new, rr = float(upd[0]), float(upd[1])
            _direction(self.rows, rz_new / rz, self.z, self.p)
            rz, it = rz_new, it + 1
        return it, float(np.sqrt(rr / bb))

    def solution(self) -> np.ndarray:
        """The last solve's x in the solver's row order."""
        x = np.empty(self.rows, to_numpy_type(self.x.dtype))
        x[self.order] = self.x.to_numpy()[: self.rows]
        return x

    def destroy(self) -> None:
        self._tree.destroy()
