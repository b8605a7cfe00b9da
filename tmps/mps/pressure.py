r"""The pressure Poisson equation and its Jacobi-preconditioned CG solve.

For every fluid or wall particle i that is not on the free surface:

.. math::
   \underbrace{\sum_j a_{ij}(p_i - p_j)}_{-\rho\langle\nabla^2 p\rangle_i\;/\;\rho}
   + \frac{\alpha\rho}{\Delta t^2} \big(p_i - [p^n_i]_{\text{rate}}\big)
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
would count it twice). ``alpha`` is an artificial
compressibility (units 1/Pa; alpha = 1 / (rho c^2) for a sound speed c); ``gamma`` relaxes
the density error, fixed, or (``numerics.relaxation_form = "ecs"``, mixed source) Khayyer & Gotoh's
error-compensating source: gamma_i = |dt <div u*>_i|, the rate of density change a step, and the
divergence term weighted by 1 + |n_i/n0 - 1|, so a resting state is not pushed by its density error
at rho/dt^2. In the textbook form (``numerics.compressibility_form = "diagonal"``)
the alpha term stands alone on the left, so it pulls p toward 0 even at rest; in the rate form
(``"rate"``) the right-hand side also carries :math:`\frac{\alpha\rho}{\Delta t^2} p^n_i`
(the last pressure as stored: 0 where ``numerics.clamp_negative_pressure`` clipped it, on the
free surface, or for a particle that just entered), which makes the term :math:`\frac{\alpha\rho}{\Delta
t^2}(p_i - p^n_i)`: the compressible continuity :math:`\alpha\,Dp/Dt = -\nabla\cdot u`
discretised, which vanishes once the pressure stops changing, so a state the incompressible
solve leaves alone is a fixed point of it too (``tests/test_cg.py``), while the shift lifts the
matrix's low end (fewer CG iterations). The rate form at alpha = 1e-6 is the default; a run's first solve,
whose p^n is the layout's 0 and not a solve's, is the incompressible one (alpha = 0: see
:meth:`PressureSolver.assemble`). The matrix is symmetric (a_ij = a_ji) and, with a
Dirichlet particle in every connected group or alpha > 0, positive definite, so CG applies.
Row i holds only its real entries, in the slots of neighbour row i (written in one pass).

The solve is Jacobi-preconditioned CG on the unknowns of the solved
particles, warm-started from the last pressure, stopped at a relative
residual ``|b - A p| / |b| < tol`` or, with ``atol``, at an RMS residual
``|b - A p| / sqrt(rows) < atol``, whichever comes first (the step passes
``atol = eta rho / dt^2``: a residual r leaves a compression r dt^2 / rho
in the step, so eta is the RMS compression error the solve may leave,
``numerics.cg_compression``). Dot products accumulate in float64; on the
CPU as block sums added in a fixed order (``DOT_BLOCKS``), so a solve gives the
same bits on any number of threads.
The off-diagonal entries may be stored in float32 (``numerics.matrix_precision``):
the solve is then that of a matrix A' within 6e-8 (relative, per entry) of A,
whose solution differs from A's by at most cond(A) 6e-8, well inside the
cond(A) 1e-6 that the residual tolerance already allows. An entry then costs
8 bytes a CG iteration instead of 12; at about 110 entries a row (the
3.1 d Laplacian) the entries are over 90 % of an iteration's bytes. With the
particles sorted by cell a row's columns lie within a few slabs of cells of
its own, so the CG reads them as int16 offsets from the diagonal when they
all fit (packed in the compaction, :func:`_pack`): 6 bytes an entry.
"""


import taichi as ti

from tmps import backend
from tmps.parallel.scan import block_count, exclusive_scan
from tmps.parallel.lanes import spread
from tmps.state import Kind, f64x3, place_soa
from tmps.mps.operators import in_solve, relative_density

SOLID = int(Kind.SOLID)
FLUID = int(Kind.FLUID)

#: numerics.surface_pressure: the Dirichlet pressure of a free-surface water particle, in units
#: of rho |g| d (0: the textbook p = 0 at the particle; 0.5: the hydrostatic pressure at its centre,
#: half a spacing below the surface its volume ends at)
SURFACE_PRESSURES = {"zero": 0.0, "half_spacing": 0.5}

CGScalars = ti.types.struct(rz=ti.f64, rr=ti.f64, tol2=ti.f64, alpha=ti.f64, beta=ti.f64,
                            iterations=ti.i32, done=ti.i32)

#: storage of the matrix's off-diagonal entries: float32, or the run's precision
MATRIX_PRECISIONS = ("f32", "full")

#: CG iterations queued between host read-backs of the residual
READBACK_EVERY = 8

#: the largest column offset from the diagonal that int16 holds
OFFSET_MAX = 2**15 - 1

#: partial sums of each CG dot product on the CPU: rows are grouped into this many blocks of
#: ceil(rows / DOT_BLOCKS) consecutive rows, a grouping fixed by the row count alone, so a solve
#: adds the same numbers in the same order on any number of threads. Many blocks, because Taichi's
#: CPU range-for hands out at least 512 iterations a task (fewer run on one thread); the serial
#: sum of the partials then costs 8-11 us a reduction (Taichi's kernel profiler, 161k rows).
DOT_BLOCKS = 8192


@ti.kernel
def _mark_solved(n: ti.i32, info: ti.template(), surface: ti.template(), row_count: ti.template(),
                 flag: ti.template()):
    """The unknowns: particles in the solve, not on the free surface, with a neighbour row. A wall
    particle's surface flag may come from the rows of the step's start and the matrix from rows
    rebuilt at x* (:meth:`tmps.mps.neighbors.NeighborList.refresh`); one idle by then has no row, and
    as an unknown it would be a row of its own the others' entries to it do not mirror."""
    for i in range(n):
        flag[i] = 0
        if in_solve(info[i].kind) and surface[i] == 0 and row_count[i] > 0:
            flag[i] = 1


@ti.kernel
def _assemble(mixed: ti.template(), ecs: ti.template(), held: ti.template(), n: ti.i32, dyn: ti.template(), info: ti.template(), nd: ti.template(),
              rows: ti.template(),
              flag: ti.template(), slot: ti.template(),
              re_lap: float, re_n: float, lap_coef: float, n0: float, rho: float, dt: float, alpha: float,
              alpha_rate: float, gamma: float, ratio: float, p_surf: float, surface: ti.template(),
              diag: ti.template(), rhs: ti.template(),
              rstart: ti.template(), mcount: ti.template(), members: ti.template(), mcol: ti.template(),
              mval: ti.template()) -> ti.i32:
    """One pass over the solved particles (``flag``): particle i is unknown k = slot[i]; its entries
    (columns slot[j], a subset of its neighbours) go to the first ``mcount[k]`` slots of its
    neighbour row's room, from ``rstart[k] = rows.room[i]`` (the list's compact ``offsets``);
    returns the entry count."""
    nnz = 0
    for k_ in range(n):
        i = spread(k_, n)  # deal the blocks round the threads
        if flag[i] != 0:
            k = slot[i]
            m = 0
            base = rows.room[i]
            xi = dyn[i].x
            dg = alpha * rho / (dt * dt)
            div = 0.0
            known = 0.0  # sum of a_ij p_j over the Dirichlet neighbours (free-surface water at p_surf)
            ri = relative_density(info[i].kind, ratio)
            vi = dyn[i].v
            r_out = ti.max(re_lap, re_n) if ti.static(mixed) else re_lap
            for kk in range(rows.start[i], rows.end[i]):
                j = rows.j[kk]
                kj = info[j].kind
                if in_solve(kj):
                    rij = dyn[j].x - xi
                    r2 = rij.norm_sqr()
                    if 0.0 < r2 < r_out * r_out:
                        inv_r = 1.0 / ti.sqrt(r2)  # one division per pair: w = re/r - 1 for both radii
                        if r2 < re_lap * re_lap:
                            a = lap_coef * (re_lap * inv_r - 1.0)
                            if kj == SOLID or ri != 1.0:  # a gravel pair: the mean of the two densities
                                a *= 2.0 / (ri + relative_density(kj, ratio))
                            dg += a
                            if flag[j] != 0:  # an unknown; a free-surface neighbour (p = 0) is diagonal only
                                mcol[base + m] = slot[j]
                                mval[base + m] = -a
                                m += 1
                            elif ti.static(held):  # free-surface water held at p_surf, not 0
                                if kj == FLUID and surface[j] != 0:
                                    known += a * p_surf
                        if ti.static(mixed):
                            if r2 < re_n * re_n:
                                div += (dyn[j].v - vi).dot(rij) * inv_r * inv_r * (re_n * inv_r - 1.0)
            # the fixed source in this form: its one- and two-thread builds agree bit for bit
            # (tests/test_agree.py), which the same sum written through eps did not
            b = gamma * rho / (dt * dt) * (nd[i] - n0) / n0
            if ti.static(mixed):
                if ti.static(ecs):  # gamma_i = |dt div u*_i|, the divergence weighted by 1 + |eps_i|
                    eps = (nd[i] - n0) / n0
                    div_u = 3.0 / n0 * div
                    b = ti.abs(dt * div_u) * rho / (dt * dt) * eps - (1.0 + ti.abs(eps)) * rho / dt * div_u
                else:
                    b -= rho / dt * 3.0 / n0 * div
            b += alpha_rate * rho / (dt * dt) * dyn[i].p  # the rate form: alpha (p - p^n) / dt^2
            b += known
            members[k] = i
            rstart[k] = base
            mcount[k] = m
            diag[k] = dg
            rhs[k] = b
            nnz += m
    return nnz


@ti.func
def _pack(e, k, c, col, moff):
    """Entry e of row k has column c: stored as it is and as an int16 offset from the diagonal
    (one past the int16 range wraps, and then ``moff`` is not used); returns |c - k|."""
    col[e] = c
    moff[e] = ti.cast(c - k, ti.i16)
    return ti.abs(c - k)


@ti.kernel
def _compact(rows: ti.i32, start_in: ti.template(), count: ti.template(), col_in: ti.template(),
             val_in: ti.template(), start: ti.template(), col: ti.template(), moff: ti.template(),
             val: ti.template(), vt: ti.template()) -> ti.i32:
    """Pack the assembled rows into the CSR slots (columns, their int16 offsets and the values
    in ``vt``); returns the largest |column - row| (the int16 offsets hold if it fits)."""
    worst = 0
    for k in range(rows):
        for m in range(count[k]):
            ti.atomic_max(worst, _pack(start[k] + m, k, col_in[start_in[k] + m], col, moff))
            val[start[k] + m] = ti.cast(val_in[start_in[k] + m], vt)
    return worst


@ti.kernel
def _offsets(rows: ti.i32, mstart: ti.template(), mcol: ti.template(), moff: ti.template()) -> ti.i32:
    """The int16 offsets of a matrix whose columns were written by hand (:func:`_compact` packs
    an assembled one); returns the largest |offset|."""
    worst = 0
    for k in range(rows):
        for e in range(mstart[k], mstart[k + 1]):
            ti.atomic_max(worst, _pack(e, k, mcol[e], mcol, moff))
    return worst


@ti.func
def _row_times(k, diag, mstart, mcol, mval, v, narrow: ti.template()):
    """(A v)_k: the diagonal and the row's stored entries; with ``narrow``, ``mcol`` holds
    int16 offsets from k (see :func:`_pack`), else the columns.

    One running sum, as written: four partial sums over the row (entries dealt round them, added
    at the end) were tried and ran 1.4-1.6x slower an iteration on the peer tank's default systems
    at 10 and 6.9 mm (3.3 against 2.0-2.3 ms, 13.6 against 9.9 ms, best of 5, by hand): the
    compiler does better with the plain loop."""
    s = diag[k] * v[k]
    for e in range(mstart[k], mstart[k + 1]):
        c = 0
        if ti.static(narrow):
            c = k + ti.cast(mcol[e], ti.i32)
        else:
            c = mcol[e]
        s += ti.cast(mval[e], float) * v[c]
    return s


@ti.func
def _parts_total(nb, part, m: ti.template()):
    """The sums of the first ``m`` columns of ``part[0 .. nb)``, added in block order (serial)."""
    t = ti.Vector.zero(ti.f64, 3)
    ti.loop_config(serialize=True)  # a top-level loop: serial, so the order is fixed
    for b in range(nb):
        for c in ti.static(range(m)):
            t[c] += part[b][c]
    return t


@ti.func
def _init_row(k, diag, rhs, mstart, mcol, mval, x, r, z, q, narrow: ti.template()):
    rk = rhs[k] - _row_times(k, diag, mstart, mcol, mval, x, narrow)
    zk = rk / diag[k]
    r[k] = rk
    z[k] = zk
    q[k] = zk
    return f64x3(ti.cast(rk, ti.f64) * zk, ti.cast(rhs[k], ti.f64) * rhs[k], ti.cast(rk, ti.f64) * rk)


@ti.kernel
def _cg_init(fixed: ti.template(), narrow: ti.template(), per: ti.i32, rows: ti.i32, n: ti.i32, dyn: ti.template(),
             info: ti.template(), surface: ti.template(), p_surf: float, members: ti.template(),
             diag: ti.template(), rhs: ti.template(), mstart: ti.template(), mcol: ti.template(),
             mval: ti.template(), x: ti.template(), r: ti.template(), z: ti.template(), q: ti.template(),
             part: ti.template()) -> f64x3:
    """Warm start x = p, r = b - A x, z = q = r / diag; returns (r.z, b.b, r.r).

    With ``fixed`` (the CPU) the dot products are summed per block of ``per`` rows, in row order,
    and the block sums in block order: the same additions whatever the thread count."""
    for k in range(rows):
        x[k] = dyn[members[k]].p  # warm start: the last pressure
    for i in range(n):
        # the unknowns come back in _scatter; the rest are Dirichlet: p_surf for free-surface water, else 0
        dyn[i].p = p_surf if (info[i].kind == FLUID and surface[i] != 0) else 0.0
    out = f64x3(0.0, 0.0, 0.0)
    if ti.static(fixed):
        for bk in range((rows + per - 1) // per):
            acc = f64x3(0.0, 0.0, 0.0)
            for k in range(bk * per, ti.min(rows, (bk + 1) * per)):
                acc += _init_row(k, diag, rhs, mstart, mcol, mval, x, r, z, q, narrow)
            part[bk] = acc
        out = _parts_total((rows + per - 1) // per, part, 3)
    else:
        for k in range(rows):
            out += _init_row(k, diag, rhs, mstart, mcol, mval, x, r, z, q, narrow)
    return out


@ti.func
def _update_row(k, alpha, diag, x, q, aq, r, z):
    """x += alpha q, r -= alpha Aq, z = r / diag; returns (r.z, r.r) of the row."""
    x[k] += alpha * q[k]
    rk = r[k] - alpha * aq[k]
    zk = rk / diag[k]
    r[k] = rk
    z[k] = zk
    return f64x3(ti.cast(rk, ti.f64) * zk, ti.cast(rk, ti.f64) * rk, 0.0)


@ti.kernel
def _cg_iteration(fixed: ti.template(), narrow: ti.template(), per: ti.i32, rows: ti.i32, diag: ti.template(), mstart: ti.template(),
                  mcol: ti.template(), mval: ti.template(), x: ti.template(), q: ti.template(),
                  aq: ti.template(), r: ti.template(), z: ti.template(), cg: ti.template(),
                  part: ti.template()):
    """One whole Jacobi-PCG iteration in one launch (the scalars live in ``cg``).

    Top-level loops run in order, so a reduction finished in one loop is read
    by the next: (1) Aq = A q and q.Aq; (2) x += alpha q, r -= alpha Aq,
    z = r / diag, r.z and r.r; (3) q = z + beta q. After convergence
    (r.r <= tol^2 b.b) further launches do nothing, so the host may queue
    several iterations between read-backs. With ``fixed`` (the CPU) the dot
    products are added in a fixed order (see :func:`_cg_init`), and step (2)
    is two loops: the updates alone (a flat loop, which LLVM vectorises; with the
    sums inside the per-block loops it ran 2x slower, measured), then r.z and r.r
    per block; on CUDA the sums are atomic, in the order the hardware picks.
    """
    nb = (rows + per - 1) // per
    qaq = ti.f64(0.0)
    if ti.static(fixed):
        for bk in range(nb):
            if cg[None].done == 0:
                acc = ti.f64(0.0)
                for k in range(bk * per, ti.min(rows, (bk + 1) * per)):
                    s = _row_times(k, diag, mstart, mcol, mval, q, narrow)
                    aq[k] = s
                    acc += ti.cast(q[k], ti.f64) * s
                part[bk][0] = acc
        qaq = _parts_total(nb, part, 1)[0]
    else:
        for k in range(rows):
            if cg[None].done == 0:
                s = _row_times(k, diag, mstart, mcol, mval, q, narrow)
                aq[k] = s
                qaq += ti.cast(q[k], ti.f64) * s
    if cg[None].done == 0:
        if qaq > 0.0:
            cg[None].alpha = cg[None].rz / qaq
        else:
            cg[None].done = 2  # breakdown: the matrix is not positive definite on q
    sums = f64x3(0.0, 0.0, 0.0)
    if ti.static(fixed):
        for k in range(rows):  # the updates alone: a streaming loop the compiler vectorises
            if cg[None].done == 0:
                alpha = ti.cast(cg[None].alpha, float)
                x[k] += alpha * q[k]
                rk = r[k] - alpha * aq[k]
                r[k] = rk
                z[k] = rk / diag[k]
        for bk in range(nb):  # then r.z and r.r in fixed-order block sums
            if cg[None].done == 0:
                rz_b = ti.f64(0.0)
                rr_b = ti.f64(0.0)
                for k in range(bk * per, ti.min(rows, (bk + 1) * per)):
                    rk = ti.cast(r[k], ti.f64)
                    rz_b += rk * z[k]
                    rr_b += rk * rk
                part[bk] = f64x3(rz_b, rr_b, 0.0)
        sums = _parts_total(nb, part, 2)
    else:
        for k in range(rows):
            if cg[None].done == 0:
                sums += _update_row(k, ti.cast(cg[None].alpha, float), diag, x, q, aq, r, z)
    if cg[None].done == 0:
        rz, rr = sums[0], sums[1]
        cg[None].beta = rz / cg[None].rz
        cg[None].rz = rz
        cg[None].rr = rr
        cg[None].iterations += 1
        if rr <= cg[None].tol2:
            cg[None].done = 1
    for k in range(rows):
        if cg[None].done == 0:
            q[k] = z[k] + ti.cast(cg[None].beta, float) * q[k]


@ti.kernel
def _scatter(rows: ti.i32, dyn: ti.template(), members: ti.template(), x: ti.template(), clamp: ti.i32):
    for k in range(rows):
        v = x[k]
        if clamp != 0:
            v = ti.max(v, 0.0)
        dyn[members[k]].p = v


class PressureSolver:
    """PPE storage (own SNode tree, grows with the matrix) and the Jacobi-PCG loop.

    The unknowns are the solved particles only (water, wall and gravel particles off the free
    surface), numbered k = 0 .. rows-1 in particle order; ``members[k]`` is unknown k's
    particle, so the CG's vectors hold no idle or free-surface rows.
    """

    def __init__(self, capacity: int, slots: int, matrix: str = "full"):
        """``matrix``: "f32" stores the off-diagonal entries in float32 (products and sums stay in
        the run's precision), "full" in the run's precision."""
        if matrix not in MATRIX_PRECISIONS:
            raise ValueError(f"matrix = {matrix!r}: allowed {', '.join(MATRIX_PRECISIONS)}")
        self.vtype = ti.f32 if matrix == "f32" else float
        self.p_surf = 0.0  # Pa: the free-surface water's Dirichlet pressure, set by each assemble
        self.capacity = capacity
        self.converged = True  # the last solve's (see solve)
        fb = ti.FieldsBuilder()
        self.diag = ti.field(float)
        self.rhs = ti.field(float)
        self.x = ti.field(float)
        self.r = ti.field(float)
        self.z = ti.field(float)
        self.q = ti.field(float)
        self.aq = ti.field(float)
        self.mcount = ti.field(ti.i32)
        self.rstart = ti.field(ti.i32)   # row starts in the assembly slots (those of the neighbour list)
        self.members = ti.field(ti.i32)  # particle of unknown k
        self.flag = ti.field(ti.i32)     # per particle: 1 if solved
        self.mstart = ti.field(ti.i32)
        self.msums = ti.field(ti.i32)
        self.slot = ti.field(ti.i32)     # per particle: its unknown (exclusive scan of flag)
        self.ssums = ti.field(ti.i32)
        place_soa(fb, capacity, self.diag, self.rhs, self.x, self.r, self.z, self.q, self.aq, self.rstart,
                  self.mcount, self.members, self.flag)
        for f in (self.mstart, self.slot):
            fb.dense(ti.i, capacity + 1).place(f)
        for f in (self.msums, self.ssums):
            fb.dense(ti.i, block_count(capacity) + 1).place(f)
        self.cg = CGScalars.field()
        fb.place(self.cg)
        # CPU: dot products in fixed-order block sums (bit-identical on any thread count); CUDA: atomics
        self.fixed = backend.is_cpu()
        self.part = ti.Vector.field(3, ti.f64)
        fb.dense(ti.i, DOT_BLOCKS).place(self.part)
        self._tree = fb.finalize()
        self._slot_tree = None
        self._scratch_tree = None
        self.scratch = 0
        self._alloc_slots(slots)
        self.nnz = 0
        self.rows = 0

    def _alloc_slots(self, slots: int):
        if self._slot_tree is not None:
            self._slot_tree.destroy()
        self.slots = int(slots)
        fb = ti.FieldsBuilder()
        self.mcol = ti.field(ti.i32)
        self.moff = ti.field(ti.i16)  # the columns as offsets from the diagonal, when they fit
        self.mval = ti.field(self.vtype)
        place_soa(fb, self.slots, self.mcol, self.moff, self.mval)
        self._slot_tree = fb.finalize()
        self.narrow = False

    def pack_offsets(self) -> bool:
        """Store the columns of a matrix filled by hand also as int16 offsets from the diagonal
        (:meth:`assemble` packs its own in the compaction); see :meth:`_use_offsets`."""
        return self._use_offsets(int(_offsets(self.rows, self.mstart, self.mcol, self.moff)))

    def _use_offsets(self, worst: int) -> bool:
        """The CG reads the int16 offsets (6 bytes an entry instead of 8 with float32 entries) when
        the largest |column - row|, ``worst``, fits; particles sorted by cell keep a row's columns
        within a few slabs of cells of the diagonal; a wider matrix keeps the int32 columns."""
        self.narrow = self.rows > 0 and worst <= OFFSET_MAX
        return self.narrow

    def _alloc_scratch(self, slots: int):
        if self._scratch_tree is not None:
            self._scratch_tree.destroy()
        self.scratch = int(slots)
        fb = ti.FieldsBuilder()
        self.tcol = ti.field(ti.i32)
        self.tval = ti.field(float)
        place_soa(fb, self.scratch, self.tcol, self.tval)
        self._scratch_tree = fb.finalize()

    def assemble(self, p, nl, d, rho: float, dt: float, num, ratio: float = 1.0, first: bool = False) -> None:
        """Build the matrix rows and right-hand side at the predicted state (``ratio``: rho_s/rho_l).

        ``first``: the run's first step, whose stored pressure is the initial state's (0 from a
        layout), not a solve's. In the rate form that p^n would make alpha (p - p^n) / dt^2 the
        diagonal form's pull toward 0 (85 % of the resting tank's peak at alpha = 1e-6), and the
        water would fall nearly free until the pressure built up over an acoustic time; so the
        first solve is the incompressible one (alpha = 0) and the rate form starts from its
        pressure. The diagonal form keeps alpha at every step. With alpha = 0 that first matrix is
        definite only with a free-surface (Dirichlet) particle in every body of water, which every
        scene here has; a closed, brim-full box would need the diagonal form.

        The solved particles are numbered by a scan; one pass writes each row into the slots
        of its neighbour row (its entries are a subset of the neighbours); a scan and a copy
        then pack the rows, so each CG iteration streams only real entries.
        """
        if self._scratch_tree is None or self.scratch < nl.total:
            self._alloc_scratch(max(nl.slots, 1))
        _mark_solved(p.n, p.info, p.surface, nl.count, self.flag)
        exclusive_scan(self.flag, p.n, self.slot, self.ssums)
        self.rows = rows = int(self.slot[p.n])
        rate = num.compressibility_form == "rate"
        alpha = 0.0 if (rate and first) else num.compressibility
        g = float(sum(c * c for c in d.gravity)) ** 0.5
        self.p_surf = SURFACE_PRESSURES[num.surface_pressure] * rho * g * d.d
        nnz = int(_assemble(num.source == "mixed", num.relaxation_form == "ecs", self.p_surf != 0.0, p.n, p.dyn, p.info, p.nd, nl.rows, self.flag,
                            self.slot, d.re_lap, d.re_n, d.lap_coef, d.n0, rho, dt, alpha,
                            alpha if rate else 0.0,
                            num.relaxation, ratio, self.p_surf, p.surface, self.diag, self.rhs, self.rstart, self.mcount,
                            self.members, self.tcol, self.tval))
        exclusive_scan(self.mcount, rows, self.mstart, self.msums)
        if nnz > self.slots:
            self._alloc_slots(int(nnz * 1.25) + 1)
        worst = _compact(rows, self.rstart, self.mcount, self.tcol, self.tval, self.mstart, self.mcol, self.moff,
                         self.mval, self.vtype)
        self.nnz = nnz
        self._use_offsets(int(worst))

    def solve(self, p, tol: float, max_iter: int, clamp_negative: bool, atol: float = 0.0) -> tuple[int, float]:
        """Jacobi-PCG for the pressures of the solved particles, written to ``p.dyn.p`` (0 for the
        rest), until |r| <= max(tol |b|, atol sqrt(rows)); returns (iterations, final relative
        residual); ``self.converged`` says whether it stopped there (not at ``max_iter`` or a
        breakdown).

        Iterations are queued in batches of ``READBACK_EVERY`` between host
        read-backs of the residual; iterations past convergence are no-ops.
        """
        rows = self.rows
        per = max(1, -(-rows // DOT_BLOCKS))  # rows per partial sum
        cols = self.moff if self.narrow else self.mcol
        rz, bb, rr = _cg_init(self.fixed, self.narrow, per, rows, p.n, p.dyn, p.info, p.surface, self.p_surf,
                              self.members, self.diag, self.rhs,
                              self.mstart, cols, self.mval, self.x, self.r, self.z, self.q, self.part)
        if bb == 0.0:  # p stays at the Dirichlet values everywhere
            self.converged = True
            return 0, 0.0
        tol2 = max(tol * tol * bb, atol * atol * rows)
        cg = self.cg
        cg[None].rz, cg[None].rr, cg[None].tol2 = rz, rr, tol2
        cg[None].iterations = 0
        cg[None].done = 1 if rr <= tol2 else 0
        queued = 0
        while queued < max_iter:
            batch = min(READBACK_EVERY, max_iter - queued)
            for _ in range(batch):
                _cg_iteration(self.fixed, self.narrow, per, rows, self.diag, self.mstart, cols, self.mval, self.x,
                              self.q, self.aq, self.r, self.z, cg, self.part)
            queued += batch
            if cg[None].done != 0:
                break
        it, rr = int(cg[None].iterations), float(cg[None].rr)
        self.converged = rr <= tol2
        _scatter(rows, p.dyn, self.members, self.x, int(clamp_negative))
        return it, float((rr / bb) ** 0.5)

    def destroy(self) -> None:
        self._tree.destroy()
        for tree in (self._slot_tree, self._scratch_tree):
            if tree is not None:
                tree.destroy()
