"""Jacobi-PCG on a known SPD system."""

import numpy as np
import pytest
import taichi as ti

from tmps.mps.pressure import PressureSolver

from helpers import particles_from, stepped


@ti.kernel
def _fill_poisson(n: ti.i32, diag: ti.template(), mstart: ti.template(), mcol: ti.template(),
                  mval: ti.template(), rhs: ti.template(), b: ti.template(), members: ti.template()):
    # 1D Dirichlet Laplacian with a varying diagonal shift: A = tridiag(-1, 2 + s_i, -1), SPD
    for i in range(n):
        diag[i] = 2.0 + 0.5 * (i % 3)
        base = 2 * i
        mstart[i] = base
        mcol[base] = ti.max(i - 1, 0)
        mval[base] = -1.0 if i > 0 else 0.0
        mcol[base + 1] = ti.min(i + 1, n - 1)
        mval[base + 1] = -1.0 if i < n - 1 else 0.0
        rhs[i] = b[i]
        members[i] = i
    mstart[n] = 2 * n


def _poisson_times(x: np.ndarray) -> np.ndarray:
    """A x in numpy for the matrix of :func:`_fill_poisson`, A = tridiag(-1, 2 + s_i, -1)."""
    ax = (2.0 + 0.5 * (np.arange(len(x)) % 3)) * x
    ax[:-1] -= x[1:]
    ax[1:] -= x[:-1]
    return ax


def _known_system(n: int = 400):
    """(x*, particles, solver) with the solver holding A x = b for a known x*."""
    rng = np.random.default_rng(3)
    x_true = rng.normal(size=n)
    b = _poisson_times(x_true)
    p = particles_from(np.zeros((n, 3)))
    solver = PressureSolver(n, 2 * n)
    bf = ti.field(float, shape=n)
    bf.from_numpy(b.astype(p.dyn.p.to_numpy().dtype))
    _fill_poisson(n, solver.diag, solver.mstart, solver.mcol, solver.mval, solver.rhs, bf, solver.members)
    solver.rows = n  # every particle an unknown
    return x_true, p, solver


# fixed: the CPU's dot products in fixed-order block sums; False: the atomic sums CUDA runs, here
# on the CPU so the CI runs that path too. 20000 rows: more than DOT_BLOCKS (8192), so a block
# holds 3 rows and the last one 2 (20000 = 6666 x 3 + 2); 400: a block a row
# narrow: the columns as int16 offsets from the diagonal (what an assembled matrix uses when they
# fit), else the int32 columns
@pytest.mark.parametrize("narrow", [True, False], ids=["int16_offsets", "int32_columns"])
@pytest.mark.parametrize("fixed", [True, False], ids=["fixed_order", "atomic"])
@pytest.mark.parametrize("n", [400, 20000])
def test_jacobi_pcg_solves_known_spd_system(n, fixed, narrow):
    x_true, p, solver = _known_system(n)
    solver.fixed = fixed
    if narrow:
        assert solver.pack_offsets()  # a tridiagonal matrix: every offset is 1
    it, res = solver.solve(p, 1e-10, 10 * n, clamp_negative=False)
    x = p.dyn.p.to_numpy()
    dtype_eps = np.finfo(x.dtype).eps
    # converged: relative residual below the tolerance (f32 cannot go below ~1e-6)
    assert res < max(1e-10, 1e3 * dtype_eps)
    # error bound: |x - x*| <= cond(A) * residual; cond(A) of this matrix is below 10
    assert np.linalg.norm(x - x_true) / np.linalg.norm(x_true) < 10 * max(res, 1e3 * dtype_eps)
    # CG in exact arithmetic converges in at most n iterations; Jacobi PCG here in far fewer
    # (cond(A) < 10 whatever n: a few tens)
    assert it <= min(n, 100)
    # warm start from the solution: already converged, zero iterations
    it2, _ = solver.solve(p, 1e-6, 10 * n, clamp_negative=False)
    assert it2 == 0
    p.destroy()
    solver.destroy()


def test_naive_baseline_solves_the_same_system():
    # the bench's side-by-side baseline (tmps.bench.naive: padded rows, three launches an iteration) must
    # be a correct Jacobi-PCG, or its timing means nothing: the same system, the same bounds, and
    # the same iteration count as the fused solver within one (both are exact Jacobi-PCG from
    # x = 0; round-off may move the stopping test by an iteration)
    from tmps.bench.naive import NaiveCG

    n = 400
    x_true, p, solver = _known_system(n)
    tol = 1e-10 if p.dyn.p.to_numpy().dtype == np.float64 else 1e-5
    it, _ = solver.solve(p, tol, 10 * n, clamp_negative=False)
    # its rows in the solver's order, and shuffled (as the bench's id order shuffles them): Jacobi-PCG
    # does not depend on the numbering, so the same bounds hold once the solution is put back
    for order in (None, np.random.default_rng(3).permutation(n)):
        naive = NaiveCG(solver, order=order)
        it_naive, res = naive.solve(tol, 10 * n)
        x = naive.solution()
        dtype_eps = np.finfo(x.dtype).eps
        assert res < max(tol, 1e3 * dtype_eps)
        assert np.linalg.norm(x - x_true) / np.linalg.norm(x_true) < 10 * max(res, 1e3 * dtype_eps)  # cond(A) < 10
        assert abs(it_naive - it) <= 1
        naive.destroy()
    p.destroy()
    solver.destroy()


def test_a_column_beyond_int16_keeps_the_int32_columns():
    # one entry 39,999 columns off the diagonal (its value 0, so the system is the same): the
    # offsets do not fit int16, so the CG must read the int32 columns, and still solve
    n = 40000
    x_true, p, solver = _known_system(n)
    solver.mcol[0] = n - 1  # row 0's first entry: value 0 (no left neighbour)
    assert solver.mval[0] == 0.0
    assert not solver.pack_offsets()
    it, res = solver.solve(p, 1e-5, 10 * n, clamp_negative=False)
    x = p.dyn.p.to_numpy()
    assert res < 1e-5
    assert np.linalg.norm(x - x_true) / np.linalg.norm(x_true) < 10 * 1e-5  # cond(A) < 10
    p.destroy()
    solver.destroy()


def test_absolute_stop_leaves_at_most_its_rms_residual():
    # the step's cg_compression stop: |r| <= max(tol |b|, atol sqrt(rows)). With tol out of reach
    # the solve must stop on atol, and the true residual b - A x (in numpy) must then be within
    # atol in RMS, up to round-off: x is stored in the run's precision and the recursive residual
    # CG tracks drifts from the true one, each by about eps |A| |x| <= 10 eps |b| (cond(A) < 10),
    # against an atol of at least 1e-4 |b| here
    n = 400
    x_true, p, solver = _known_system(n)
    b = solver.rhs.to_numpy()[:n].astype(np.float64)
    rms_b = np.sqrt(np.mean(b * b))

    def true_rms_residual(x):
        return np.sqrt(np.mean((b - _poisson_times(x)) ** 2))

    it_rel, _ = solver.solve(p, 1e-8, 10 * n, clamp_negative=False)
    for atol in (1e-2 * rms_b, 1e-4 * rms_b):
        p.dyn.p.fill(0.0)  # from zero, as the relative solve started
        it, _ = solver.solve(p, 1e-14, 10 * n, clamp_negative=False, atol=atol)
        assert solver.converged
        x = p.dyn.p.to_numpy()[:n]
        assert true_rms_residual(x.astype(np.float64)) <= atol + 10 * np.finfo(x.dtype).eps * rms_b
        assert 0 < it < it_rel  # an RMS residual of 1e-2 or 1e-4 of |b|'s is reached before 1e-8 of |b|
    # an atol the warm start already meets: no iteration
    it, _ = solver.solve(p, 1e-14, 10 * n, clamp_negative=False, atol=rms_b)
    assert it == 0 and solver.converged
    p.destroy()
    solver.destroy()


@pytest.mark.slow
def test_the_rate_form_of_alpha_keeps_the_incompressible_solution():
    # alpha (p - p^n) / dt^2 (numerics.compressibility_form = "rate") discretises the compressible
    # continuity alpha Dp/Dt = -div u: where p^n already solves the incompressible system A p = b,
    # (A + c I) p = b + c p^n has that same solution, whatever c = alpha rho / dt^2. The textbook
    # form (c p on the diagonal alone) pulls it toward 0 by (A + c I)^-1 c p^n; on this tank (c 6 %
    # of the mean diagonal at dt = 1 ms) that is 85 % of the peak in one solve, so the test tells
    # the two forms apart (the rate form's solution came within 1e-13 of the peak).
    from dataclasses import replace

    with stepped("hydrostatic", 5) as sim:
        p, nl, d, num, solver = sim.particles, sim.neighbors, sim.derived, sim.cfg.numerics, sim.solver
        rho, dt = sim.cfg.fluid.density, sim.dt

        def solved(**alpha):
            solver.assemble(p, nl, d, rho, dt, replace(num, **alpha))
            p.dyn.p.fill(0.0)  # from p = 0: p^n reaches the solve through the right-hand side only
            it, _ = solver.solve(p, 1e-12, 10_000, False)
            assert solver.converged, it
            return p.dyn.p.to_numpy()

        p0 = solved(compressibility=0.0)
        peak = np.abs(p0).max()
        assert peak > 100.0  # a resting tank's pressure (Pa), not an empty system
        c = 1e-6 * rho / dt**2
        assert c > 0.01 * solver.diag.to_numpy()[: solver.rows].mean()  # a shift the solve can feel

        p.dyn.p.from_numpy(p0)
        p_rate = solved(compressibility=1e-6, compressibility_form="rate")
        # the CG to a relative 1e-12 leaves the solution within cond(A) 1e-12 of exact: 1e-7 is wide
        assert np.abs(p_rate - p0).max() <= 1e-7 * peak
        p.dyn.p.from_numpy(p0)
        p_diag = solved(compressibility=1e-6, compressibility_form="diagonal")
        assert np.abs(p_diag - p0).max() > 1e-2 * peak


@pytest.mark.slow
def test_the_rate_form_starts_from_the_incompressible_pressure():
    # At a run's first step the stored pressure is the layout's 0, not a solve's. With that p^n the
    # rate form's alpha (p - p^n) / dt^2 would be the diagonal form's pull toward 0, so the first
    # solve is the incompressible one (PressureSolver.assemble, ``first``). One step of the resting
    # tank from its lattice: the incompressible solve reads the bottom pressure at 0.73 of rho g h
    # (the weak density term leaves the rest to the next steps: 0.92, 0.98 at steps 2, 3), the
    # diagonal form at alpha = 1e-6 at 0.12 (2026-12-18, by hand); 0.6 and 0.3 part the two.
    from tmps.app import scene
    from tmps.simulation import Simulation

    sc = scene.load("hydrostatic")
    read = {}
    for form in ("rate", "diagonal"):
        cfg = sc.config("ci", [{"numerics": {"compressibility": 1e-6, "compressibility_form": form}}])
        with Simulation(cfg, sc.build(cfg)) as sim:
            sim.advance()
            m = sc.measure(sim)
            read[form] = m["p_bottom"] / m["p_bottom_ref"]
    assert read["rate"] > 0.6, read
    assert read["diagonal"] < 0.3, read  # the pull the rule avoids: the test tells them apart


def test_a_surface_pressure_raises_the_first_solve_between_nothing_and_itself():
    # The first solve is incompressible (alpha = 0): the rows are sum_j a_ij (p_i - p_j) = b_i with
    # the Dirichlet particles' p_j known (free-surface water, and free-surface wall particles above
    # the waterline, at 0). Raising the water's known value from 0 to p_s (the option
    # half_spacing, rho |g| d / 2) adds to p the solution of the same rows with b = 0: p_s on the
    # surface water, 0 on the surface walls. With every a_ij > 0 that solution obeys the discrete
    # maximum principle: inside, strictly between 0 and p_s (to 1e-6 of p_s at CG tolerance
    # 1e-12: round-off). A sign slip in the right-hand side's known part breaks either bound.
    from tmps.app import scene
    from tmps.simulation import Simulation
    from tmps.state import Kind

    sc = scene.load("hydrostatic")
    got = {}
    for opt in ("zero", "half_spacing"):
        cfg = sc.config("ci", [{"numerics": {"surface_pressure": opt, "cg_tol": 1e-12}}])
        with Simulation(cfg, sc.build(cfg)) as sim:
            sim.advance()
            got[opt] = sim.particles.to_numpy(("p", "kind", "surface", "id"))
            p_s = sim.solver.p_surf
    a, b = got["zero"], got["half_spacing"]
    assert np.array_equal(a["id"], b["id"])
    water = a["kind"] == Kind.FLUID
    surf, inner = water & (a["surface"] != 0), water & (a["surface"] == 0)
    assert p_s == pytest.approx(0.5 * 1000.0 * 9.81 * 0.01) and surf.sum() > 0 and inner.sum() > 0
    assert np.all(a["p"][surf] == 0.0) and np.allclose(b["p"][surf], p_s, rtol=0, atol=1e-12)
    shift = b["p"][inner] - a["p"][inner]
    assert shift.min() > 0.1 * p_s  # the surface's value reaches every water particle (0.59 p_s measured)
    assert shift.max() <= p_s * (1 + 1e-6)


def test_the_ecs_source_is_assembled_as_documented():
    # The fixed source is linear in gamma: b_i = gamma E_i - D_i with E_i = rho/dt^2 eps_i (eps_i =
    # n_i/n0 - 1) and D_i = rho/dt div u*_i; two gammas give E and D for every row of a dam break
    # in motion. Khayyer & Gotoh's ECS must then read |dt div u*_i| E_i - (1 + |eps_i|) D_i, row for
    # row (f64: 1e-9 of the largest |b| is round-off of the extraction, a slip in sign or scale
    # is of order 1).
    from dataclasses import replace

    with stepped("dam_break", 30) as sim:
        p, nl, d, num, solver = sim.particles, sim.neighbors, sim.derived, sim.cfg.numerics, sim.solver
        rho, dt = sim.cfg.fluid.density, sim.dt

        def rhs(**opts):
            solver.assemble(p, nl, d, rho, dt, replace(num, compressibility=0.0, **opts))
            return solver.rhs.to_numpy()[: solver.rows].copy(), solver.members.to_numpy()[: solver.rows].copy()

        b1, m1 = rhs(relaxation=1.0)
        b5, m5 = rhs(relaxation=0.5)
        be, me = rhs(relaxation_form="ecs")
    assert np.array_equal(m1, m5) and np.array_equal(m1, me)  # the same rows in the same order
    e = (b1 - b5) / 0.5
    div_term = e - b1
    eps, div_u = e * dt**2 / rho, div_term * dt / rho
    assert np.abs(eps).max() > 1e-4 and np.abs(div_u).max() > 1e-2  # a flow, not a resting lattice
    want = np.abs(dt * div_u) * e - (1.0 + np.abs(eps)) * div_term
    np.testing.assert_allclose(be, want, rtol=0, atol=1e-9 * np.abs(want).max())
