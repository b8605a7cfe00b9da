r"""The pressure Poisson equation and its Jacobi-preconditioned CG solve.

For every fluid or wall particle i that is not on the free surface:

.. math::
   \underbrace{\sum_j a_{ij}(p_i - p_j)}_{-\rho\langle\nabla^2 p\rangle_i\;/\;\rho}
   + \frac{\alpha\rho}{\Delta t^2} p_i
   = \gamma\frac{\rho}{\Delta t^2}\frac{n_i - n^0}{n^0}
     \;\Big[-\frac{\rho}{\Delta t}\langle\nabla\cdot u^*\rangle_i\Big]_{\text{mixed}}

with :math:`a_{ij} = \frac{2D_0}{n^0\lambda} w(|r_{ij}|)\,\frac{2\rho}{\rho_i+\rho_j}` over fluid,
wall and solid neighbours j within :math:`r_e^{lap}` (the two-phase form
:math:`\nabla\cdot(\rho^{-1}\nabla p)` times :math:`\rho = \rho_l`, with the mean density of the
pair, so the matrix stays symmetric; the correction divides by each
particle's own density); a free-surface neighbour has p = 0
(Dirichlet), so it adds to the diagonal only. With the number-density
source (Koshizuka & Oka) n_i is n* at the predicted positions; with the mixed
source (Tanaka & Masunaga 2010) it is n^k at the start of the step, since the
divergence of u* already carries the change from n^k to n* (using n* there
would count it twice). ``alpha`` is the artificial
compressibility of the issue's textbook form (units 1/Pa); ``gamma`` relaxes
the density error. The matrix is symmetric (a_ij = a_ji) and, with a
Dirichlet particle in every connected group or alpha > 0, positive
definite, so CG applies. Row i holds only its real entries, in the slots of
neighbour row i (written in one pass).

The solve is Jacobi-preconditioned CG on the unknowns of the solved
particles, warm-started from the last pressure, stopped at a relative
residual ``|b - A p| / |b| < tol``. Dot products accumulate in float64.
"""


import taichi as ti

from ..scan import block_count, exclusive_scan
from ..state import place_soa
from .operators import in_solve, relative_density, weight

f64x3 = ti.types.vector(3, ti.f64)
CGScalars = ti.types.struct(rz=ti.f64, rr=ti.f64, tol2=ti.f64, alpha=ti.f64, beta=ti.f64,
                            iterations=ti.i32, done=ti.i32)

#: CG iterations queued between host read-backs of the residual
READBACK_EVERY = 8


@ti.kernel
def _assemble(mixed: ti.template(), n: ti.i32, dyn: ti.template(), info: ti.template(), nd: ti.template(),
              surface: ti.template(), nb_start: ti.template(), nb_j: ti.template(), re_lap: float,
              re_n: float, lap_coef: float, n0: float, rho: float, dt: float, alpha: float, gamma: float,
              ratio: float, diag: ti.template(), rhs: ti.template(), mstart: ti.template(),
              mcount: ti.template(), mcol: ti.template(), mval: ti.template()) -> ti.i32:
    """One pass: row i's entries go to the first ``mcount[i]`` slots of its neighbour row (they are
    a subset of the neighbours), from ``mstart[i] = nb_start[i]``; returns the entry count."""
    nnz = 0
    for i in range(n):
        m = 0
        base = nb_start[i]
        dg = 1.0
        b = 0.0
        if in_solve(info[i].kind) and surface[i] == 0:
            xi = dyn[i].x
            dg = alpha * rho / (dt * dt)
            div = 0.0
            ri = relative_density(info[i].kind, ratio)
            for k in range(nb_start[i], nb_start[i + 1]):
                j = nb_j[k]
                if in_solve(info[j].kind):
                    rij = dyn[j].x - xi
                    r = rij.norm()
                    a = lap_coef * weight(r, re_lap) * 2.0 / (ri + relative_density(info[j].kind, ratio))
                    if a > 0.0:
                        dg += a
                        if surface[j] == 0:
                            mcol[base + m] = j
                            mval[base + m] = -a
                            m += 1
                    if ti.static(mixed):
                        w = weight(r, re_n)
                        if w > 0.0:
                            div += (dyn[j].v - dyn[i].v).dot(rij) / (r * r) * w
            b = gamma * rho / (dt * dt) * (nd[i] - n0) / n0
            if ti.static(mixed):
                b -= rho / dt * 3.0 / n0 * div
        mstart[i] = base
        mcount[i] = m
        nnz += m
        diag[i] = dg
        rhs[i] = b
    return nnz


@ti.kernel
def _compact(n: ti.i32, start_in: ti.template(), count: ti.template(), col_in: ti.template(),
             val_in: ti.template(), start: ti.template(), col: ti.template(), val: ti.template()):
    for i in range(n):
        for m in range(count[i]):
            col[start[i] + m] = col_in[start_in[i] + m]
            val[start[i] + m] = val_in[start_in[i] + m]


@ti.kernel
def _cg_init(n: ti.i32, dyn: ti.template(), info: ti.template(), surface: ti.template(),
             diag: ti.template(), rhs: ti.template(), mstart: ti.template(), mcol: ti.template(),
             mval: ti.template(), r: ti.template(), z: ti.template(), q: ti.template()) -> f64x3:
    for i in range(n):
        if not (in_solve(info[i].kind) and surface[i] == 0):
            dyn[i].p = 0.0
    rz = ti.f64(0.0)
    bb = ti.f64(0.0)
    rr = ti.f64(0.0)
    for i in range(n):
        s = diag[i] * dyn[i].p
        for k in range(mstart[i], mstart[i + 1]):
            s += mval[k] * dyn[mcol[k]].p
        ri = rhs[i] - s
        zi = ri / diag[i]
        r[i] = ri
        z[i] = zi
        q[i] = zi
        rz += ti.cast(ri, ti.f64) * zi
        bb += ti.cast(rhs[i], ti.f64) * rhs[i]
        rr += ti.cast(ri, ti.f64) * ri
    return f64x3(rz, bb, rr)


@ti.kernel
def _cg_iteration(n: ti.i32, dyn: ti.template(), diag: ti.template(), mstart: ti.template(),
                  mcol: ti.template(), mval: ti.template(), q: ti.template(), aq: ti.template(),
                  r: ti.template(), z: ti.template(), cg: ti.template()):
    """One whole Jacobi-PCG iteration in one launch (the scalars live in ``cg``).

    Top-level loops run in order, so a reduction finished in one loop is read
    by the next: (1) Aq = A q and q.Aq; (2) p += alpha q, r -= alpha Aq,
    z = r / diag, r.z and r.r; (3) q = z + beta q. After convergence
    (r.r <= tol^2 b.b) further launches do nothing, so the host may queue
    several iterations between read-backs.
    """
    qaq = ti.f64(0.0)
    for i in range(n):
        if cg[None].done == 0:
            s = diag[i] * q[i]
            for k in range(mstart[i], mstart[i + 1]):
                s += mval[k] * q[mcol[k]]
            aq[i] = s
            qaq += ti.cast(q[i], ti.f64) * s
    if cg[None].done == 0:
        if qaq > 0.0:
            cg[None].alpha = cg[None].rz / qaq
        else:
            cg[None].done = 2  # breakdown: the matrix is not positive definite on q
    rz = ti.f64(0.0)
    rr = ti.f64(0.0)
    for i in range(n):
        if cg[None].done == 0:
            alpha = ti.cast(cg[None].alpha, float)
            dyn[i].p += alpha * q[i]
            ri = r[i] - alpha * aq[i]
            zi = ri / diag[i]
            r[i] = ri
            z[i] = zi
            rz += ti.cast(ri, ti.f64) * zi
            rr += ti.cast(ri, ti.f64) * ri
    if cg[None].done == 0:
        cg[None].beta = rz / cg[None].rz
        cg[None].rz = rz
        cg[None].rr = rr
        cg[None].iterations += 1
        if rr <= cg[None].tol2:
            cg[None].done = 1
    for i in range(n):
        if cg[None].done == 0:
            q[i] = z[i] + ti.cast(cg[None].beta, float) * q[i]


@ti.kernel
def _clamp_negative(n: ti.i32, dyn: ti.template()):
    for i in range(n):
        dyn[i].p = ti.max(dyn[i].p, 0.0)


class PressureSolver:
    """PPE storage (own SNode tree, grows with the matrix) and the Jacobi-PCG loop."""

    def __init__(self, capacity: int, slots: int):
        self.capacity = capacity
        fb = ti.FieldsBuilder()
        self.diag = ti.field(float)
        self.rhs = ti.field(float)
        self.r = ti.field(float)
        self.z = ti.field(float)
        self.q = ti.field(float)
        self.aq = ti.field(float)
        self.mcount = ti.field(ti.i32)
        self.mstart = ti.field(ti.i32)
        self.rstart = ti.field(ti.i32)   # row starts in the assembly slots (those of the neighbour list)
        self.msums = ti.field(ti.i32)
        place_soa(fb, capacity, self.diag, self.rhs, self.r, self.z, self.q, self.aq, self.rstart, self.mcount)
        fb.dense(ti.i, capacity + 1).place(self.mstart)
        fb.dense(ti.i, block_count(capacity) + 1).place(self.msums)
        self.cg = CGScalars.field()
        fb.place(self.cg)
        self._tree = fb.finalize()
        self._slot_tree = None
        self._scratch_tree = None
        self.scratch = 0
        self._alloc_slots(slots)
        self.nnz = 0

    def _alloc_slots(self, slots: int):
        if self._slot_tree is not None:
            self._slot_tree.destroy()
        self.slots = int(slots)
        fb = ti.FieldsBuilder()
        self.mcol = ti.field(ti.i32)
        self.mval = ti.field(float)
        place_soa(fb, self.slots, self.mcol, self.mval)
        self._slot_tree = fb.finalize()

    def _alloc_scratch(self, slots: int):
        if self._scratch_tree is not None:
            self._scratch_tree.destroy()
        self.scratch = int(slots)
        fb = ti.FieldsBuilder()
        self.tcol = ti.field(ti.i32)
        self.tval = ti.field(float)
        place_soa(fb, self.scratch, self.tcol, self.tval)
        self._scratch_tree = fb.finalize()

    def assemble(self, p, nl, d, rho: float, dt: float, num, ratio: float = 1.0) -> None:
        """Build the matrix rows and right-hand side at the predicted state (``ratio``: rho_s/rho_l).

        One pass writes row i into the slots of neighbour row i (its entries are a subset of
        the neighbours); a scan and a copy then pack the rows, so each CG iteration streams
        only real entries.
        """
        if self.scratch < nl.total:
            self._alloc_scratch(nl.slots)
        nnz = int(_assemble(num.source == "mixed", p.n, p.dyn, p.info, p.nd, p.surface, nl.start, nl.j,
                            d.re_lap, d.re_n, d.lap_coef, d.n0, rho, dt, num.compressibility,
                            num.relaxation, ratio, self.diag, self.rhs, self.rstart, self.mcount,
                            self.tcol, self.tval))
        exclusive_scan(self.mcount, p.n, self.mstart, self.msums)
        if nnz > self.slots:
            self._alloc_slots(int(nnz * 1.25) + 1)
        _compact(p.n, self.rstart, self.mcount, self.tcol, self.tval, self.mstart, self.mcol, self.mval)
        self.nnz = nnz

    def solve(self, p, tol: float, max_iter: int, clamp_negative: bool) -> tuple[int, float]:
        """Jacobi-PCG on p.dyn.p in place; returns (iterations, final relative residual).

        Iterations are queued in batches of ``READBACK_EVERY`` between host
        read-backs of the residual; iterations past convergence are no-ops.
        """
        n = p.n
        rz, bb, rr = _cg_init(n, p.dyn, p.info, p.surface, self.diag, self.rhs, self.mstart,
                              self.mcol, self.mval, self.r, self.z, self.q)
        if bb == 0.0:
            p.dyn.p.fill(0.0)
            return 0, 0.0
        tol2 = tol * tol * bb
        cg = self.cg
        cg[None].rz, cg[None].rr, cg[None].tol2 = rz, rr, tol2
        cg[None].iterations = 0
        cg[None].done = 1 if rr <= tol2 else 0
        queued = 0
        while queued < max_iter:
            batch = min(READBACK_EVERY, max_iter - queued)
            for _ in range(batch):
                _cg_iteration(n, p.dyn, self.diag, self.mstart, self.mcol, self.mval, self.q, self.aq,
                              self.r, self.z, cg)
            queued += batch
            if cg[None].done != 0:
                break
        it, rr = int(cg[None].iterations), float(cg[None].rr)
        if clamp_negative:
            _clamp_negative(n, p.dyn)
        return it, float((rr / bb) ** 0.5)

    def destroy(self) -> None:
        self._tree.destroy()
        for tree in (self._slot_tree, self._scratch_tree):
            if tree is not None:
                tree.destroy()
