"""``tmps bench speed``: the triad bandwidth, then per-stage time per step and the CG's effective
bandwidth at three particle counts; at the largest (the naive figure's) with the defaults, with
the naive's own PPE (and the naive CG rebuilt, side by side) and with the lean set."""

from __future__ import annotations

import time

import numpy as np
import taichi as ti

from tmps import backend
from tmps.app import scene
from tmps.bench.common import record
from tmps.bench.naive import NaiveCG
from tmps.bench.rows import NAIVE, SPEED_CASES
from tmps.simulation import Simulation


def triad_bandwidth(n: int = 1 << 24, repeats: int = 10) -> float:
    """GB/s of a Taichi triad a = b + s c on float64 (2 reads + 1 write per element)."""
    fb = ti.FieldsBuilder()
    a, b, c = ti.field(ti.f64), ti.field(ti.f64), ti.field(ti.f64)
    fb.dense(ti.i, n).place(a, b, c)
    tree = fb.finalize()

    @ti.kernel
    def fill(b: ti.template(), c: ti.template()):
        for i in b:
            b[i] = 1.0
            c[i] = 2.0

    @ti.kernel
    def triad(a: ti.template(), b: ti.template(), c: ti.template(), s: ti.f64):
        for i in a:
            a[i] = b[i] + s * c[i]

    fill(b, c)
    triad(a, b, c, 0.5)
    ti.sync()
    t0 = time.perf_counter()
    for _ in range(repeats):
        triad(a, b, c, 0.5)
    ti.sync()
    dt = (time.perf_counter() - t0) / repeats
    tree.destroy()
    return 3 * 8 * n / dt / 1e9


def cg_bytes_per_iteration(rows: int, nnz: int, fp: int = 8, fp_matrix: int = 8, fp_col: int = 4) -> int:
    """Compulsory memory traffic of one fused Jacobi-PCG iteration over ``rows`` unknowns: every
    array read or written once per pass (the gathered q[col] counted once, as if its reuse were
    all in cache). Matvec: col (``fp_col``: 4, or 2 as int16 offsets) and val per entry, row
    start, diag and q read, Aq written; update: x, q, Aq, r, diag read, x, r, z written;
    direction: z, q read, q written."""
    return nnz * (fp_col + fp_matrix) + rows * (4 + fp * (3 + 8 + 3))


def bench_speed(args) -> None:
    """Per-stage time per step and the CG's effective bandwidth against the triad's, measured in
    the same process, at three particle counts; the largest (three settings) against the naive
    figure, and the naive CG rebuilt (:mod:`tmps.bench.naive`) side by side on the naive's PPE."""
    backend.init(args.arch, args.precision)
    n_triad = 1 << (22 if args.quick else 24)
    bw = triad_bandwidth(n_triad)
    fp = 4 if args.precision == "f32" else 8
    warm, steps = (3, 3) if args.quick else (20, 10)
    lines = [f"Taichi triad (float64, 3 x {n_triad * 8 >> 20} MiB), this process: **{bw:.1f} GB/s**.", "",
             f"Per-stage wall time per step (ms, mean over {steps} steps after {warm} warm-up steps; the tank "
             f"starts at rest, so these are the first hundredths of a second of the collapse), {args.precision}. CG GB/s: "
             "compulsory bytes of one fused iteration (`cg_bytes_per_iteration`: each array once, the gathered "
             "vector once; float32 matrix entries, the default, and int16 column offsets where they fit) x "
             "iterations / CG time. CG tolerance 1e-6 "
             "(relative residual); the lean set's row also stops at an RMS compression of 1e-4 left in the step "
             "(`numerics.cg_compression`).", "",
             "| case | particles (water) | rows with neighbours | PPE unknowns | PPE nnz | neighbours | explicit | assemble | cg "
             "| correct | guards | step | CG it | ms per CG it | CG GB/s | share of triad |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    cases = SPEED_CASES[:2] if args.quick else SPEED_CASES
    big = []  # the 6.9 mm rows, each against the naive figure
    for label, name, preset, over in cases:
        sc = scene.load(name)
        cfg = sc.config(preset, over + [{"numerics": {"precision": args.precision}}])
        with Simulation(cfg, sc.build(cfg)) as sim:
            for _ in range(warm):
                sim.advance()
            timers, its, dt_sum = {}, 0, 0.0
            for _ in range(steps):
                info = sim.advance(timers)
                its += info["cg_iterations"]
                dt_sum += info["dt"]
            dt_mean = dt_sum / steps
            n, nnz, unknowns = sim.particles.n, sim.solver.nnz, sim.solver.rows
            fp_matrix = 4 if cfg.numerics.matrix_precision == "f32" else fp
            fp_col = 2 if sim.solver.narrow else 4  # the last step's column storage (int16 offsets or int32)
            rows = int((sim.neighbors.count.to_numpy()[:n] > 0).sum())
            water = sim.fluid_count
            side = _naive_side_by_side(sim, cfg.numerics.cg_max_iter) if label == SPEED_CASES[3][0] else None
        ms = {k: 1e3 * v / steps for k, v in timers.items()}
        gbs = cg_bytes_per_iteration(unknowns, nnz, fp, fp_matrix, fp_col) * its / timers["cg"] / 1e9
        total = sum(ms.values())
        lines.append(f"| {label} | {n} ({water}) | {rows} | {unknowns} | {nnz} | {ms['neighbours']:.1f} | {ms['explicit']:.1f} | "
                     f"{ms['assemble']:.1f} | {ms['cg']:.1f} | {ms['correct']:.1f} | {ms['guards']:.1f} | "
                     f"{total:.1f} | {its / steps:.1f} | {ms['cg'] * steps / max(its, 1):.2f} | {gbs:.1f} | "
                     f"{100 * gbs / bw:.0f} % |")
        if side is not None:
            naive = {"side": side, "its": its / steps, "dt": dt_mean}  # the naive's PPE: what a naive step takes

            def naive_part(k, where):
                per_it = side[f"{k}_s"] / side[f"{k}_it"]
                return (f"the naive CG {where} {side[f'{k}_it']} in {side[f'{k}_s']:.3f} s ({1e3 * per_it:.2f} ms each): "
                        f"**{side[f'{k}_s'] / side['ours_s']:.2f}x**, so a naive step whose CG is "
                        f"{100 * NAIVE['cg_share']:.0f} % of it (the issue's share) at this step's {naive['its']:.0f} "
                        f"iterations would take {_naive_step(naive, k):.2f} s against tmps's {total / 1e3:.2f} s: "
                        f"**{_naive_step(naive, k) * 1e3 / total:.2f}x**")
            side_line = (f"{label}, side by side with the naive CG (`tmps.bench.naive`: rows padded to 64 slots, three launches "
                         f"and host read-backs an iteration) on the last step's system ({unknowns} unknowns, {nnz} "
                         f"entries), all from p = 0 to a relative residual of 1e-6, best of 3 alternating runs: "
                         f"tmps's fused CG {side['ours_it']} iterations in {side['ours_s']:.3f} s "
                         f"({1e3 * side['ours_s'] / side['ours_it']:.2f} ms each); "
                         f"{naive_part('naive', 'over the cell-sorted rows')}; "
                         f"{naive_part('unsorted', 'over the rows in particle-id order (a code that never sorts)')}. "
                         f"The solutions differ by at most {side['diff']:.1e} of the peak pressure.")
        if label in (c[0] for c in SPEED_CASES[2:]):
            big.append((n, total, ms["cg"], its / steps, label))
        if label == SPEED_CASES[4][0]:
            sorted_s, unsorted_s = _naive_step(naive, "naive"), _naive_step(naive, "unsorted")
            lean_line = (f"{label}, side by side with the rebuilt naive (the naive's-PPE row's measurement above: "
                         f"the naive CG's time an iteration over the cell-sorted rows and the id-ordered ones, "
                         f"at that row's {naive['its']:.0f} iterations a step at 1e-6, as 93 % of a step): "
                         f"{sorted_s:.2f} / {unsorted_s:.2f} s a step against the lean "
                         f"set's {total / 1e3:.2f} s at {its / steps:.1f} iterations: "
                         f"**{sorted_s * 1e3 / total:.2f}x / {unsorted_s * 1e3 / total:.2f}x** "
                         f"a step; each step simulates its own dt, here {1e3 * naive['dt']:.2f} ms (the naive's PPE, "
                         f"Courant 0.2) against {1e3 * dt_mean:.2f} ms (the lean set, Courant 0.4) on average. Its accuracy: "
                         f"`tmps bench tradeoff --only 'lean at cg_compression 1e-4'` (the front error against "
                         f"the defaults' at 10 and 20 mm).")
    for n, total, cg, it, label in ([] if args.quick else big):
        lines += ["", f"{label}, against the naive step ({NAIVE['particles']} particles, {NAIVE['step_s']} s a step, CG "
                  f"{100 * NAIVE['cg_share']:.0f} % of it at {NAIVE['cg_iterations']} iterations, the speed "
                  f"issue's figure on this kind of machine, not rerun here): {n} particles, "
                  f"{total / 1e3:.2f} s a step, **{NAIVE['step_s'] * 1e3 / total:.2f}x** faster; CG "
                  f"{cg / 1e3:.2f} s at {it:.0f} iterations ({NAIVE['step_s'] * NAIVE['cg_share'] / NAIVE['cg_iterations'] * 1e3:.1f}"
                  f" vs {cg / it:.1f} ms an iteration)."]
    if not args.quick:
        lines += ["", side_line, "", lean_line]
    record(args, "speed", "Speed: per-stage time and CG bandwidth", lines)


def _naive_step(naive: dict, k: str) -> float:
    """A naive step (s) whose CG, timed side by side (``naive["side"]``, the ``k`` rows), is the
    issue's share of it, at the naive's-PPE step's iterations ``naive["its"]``."""
    side = naive["side"]
    return side[f"{k}_s"] / side[f"{k}_it"] * naive["its"] / NAIVE["cg_share"]


def _timed_from_zero(solve) -> tuple[int, float]:
    """(iterations, seconds) of ``solve()`` (a CG that starts from p = 0), synchronised both ends."""
    ti.sync()
    t0 = time.perf_counter()
    it, _ = solve()
    ti.sync()
    return it, time.perf_counter() - t0


def _peak_relative(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| relative to max |b|."""
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


def _naive_side_by_side(sim, max_iter: int, tol: float = 1e-6, repeats: int = 3) -> dict:
    """tmps's fused Jacobi-PCG and the naive one (:mod:`tmps.bench.naive`) on ``sim``'s last assembled
    system, from p = 0, alternating, best of ``repeats`` each: iterations, seconds, and the largest
    difference of the two solutions relative to the peak."""
    solver, p = sim.solver, sim.particles
    ids = p.info.id.to_numpy()[solver.members.to_numpy()[: solver.rows]]
    naives = {"naive": NaiveCG(solver), "unsorted": NaiveCG(solver, order=np.argsort(ids, kind="stable"))}
    best = {"ours_s": float("inf"), **{f"{k}_s": float("inf") for k in naives}}
    try:
        for _ in range(repeats):
            p.dyn.p.fill(0.0)  # no warm start for either
            best["ours_it"], t = _timed_from_zero(lambda: solver.solve(p, tol, max_iter, False))
            best["ours_s"] = min(best["ours_s"], t)
            for k, naive in naives.items():
                best[f"{k}_it"], t = _timed_from_zero(lambda: naive.solve(tol, max_iter))
                best[f"{k}_s"] = min(best[f"{k}_s"], t)
        x_ours = solver.x.to_numpy()[: solver.rows].astype(np.float64)
        best["diff"] = max(_peak_relative(n.solution().astype(np.float64), x_ours) for n in naives.values())
    finally:
        for naive in naives.values():
            naive.destroy()
    return best
