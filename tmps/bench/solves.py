"""``tmps bench order`` and ``tmps bench columns``: one fused CG with two values of one of its
settings (fixed-order against atomic dot products; int16 column offsets against int32 columns) on
the same assembled systems."""

from __future__ import annotations

import statistics

import numpy as np

from tmps import backend
from tmps.app import scene
from tmps.bench.common import record
from tmps.bench.rows import SPEED_CASES
from tmps.bench.speed import _peak_relative, _timed_from_zero, triad_bandwidth
from tmps.errors import TmpsError
from tmps.simulation import Simulation


def _compare_solves(args, name: str, title: str, attr: str, setting: tuple, cases: list, applies=None) -> None:
    """One fused CG, two values of its ``attr`` (``setting``: (label, value) twice), on the
    assembled system of each case's 5th step: from p = 0 to 1e-6, alternating; a row per case
    with the best and median time an iteration, and how far the two solutions differ.
    ``applies(solver)`` -> None, or why the comparison does not apply to that system."""
    (la, va), (lb, vb) = setting
    repeats = 3 if args.quick else 7
    lines = [f"Taichi triad (float64), this process: **{triad_bandwidth():.1f} GB/s**; {args.precision}; the "
             f"system of the 5th step; each solve from p = 0 to a relative residual of 1e-6, the two alternating, "
             f"{repeats} solves each.", "",
             f"| case | PPE unknowns | nnz | CG it ({la} / {lb}) | {la}: best, median ms an it | "
             f"{lb}: best, median ms an it | {la} / {lb} (best) | solutions differ (of peak p) |",
             "|---|---|---|---|---|---|---|---|"]
    for label, name, preset, over in cases:
        sc = scene.load(name)
        cfg = sc.config(preset, over + [{"numerics": {"precision": args.precision}, "output": {"vtu": False}}])
        with Simulation(cfg, sc.build(cfg)) as sim:
            for _ in range(5):
                sim.advance()
            solver, p = sim.solver, sim.particles
            why = applies(solver) if applies else None
            if why:
                lines.append(f"| {label} | {solver.rows} | {solver.nnz} | not compared: {why} |||||")
                continue
            keep = getattr(solver, attr)
            times, its, xs = {va: [], vb: []}, {}, {}
            try:
                for _ in range(repeats):
                    for v in (va, vb):
                        setattr(solver, attr, v)
                        p.dyn.p.fill(0.0)
                        its[v], t = _timed_from_zero(lambda: solver.solve(p, 1e-6, cfg.numerics.cg_max_iter, False))
                        times[v].append(t)
                        xs[v] = solver.x.to_numpy()[: solver.rows].astype(np.float64)
            finally:
                setattr(solver, attr, keep)
            rows, nnz = solver.rows, solver.nnz
        ms = {k: (1e3 * min(t) / its[k], 1e3 * statistics.median(t) / its[k]) for k, t in times.items()}
        lines.append(f"| {label} | {rows} | {nnz} | {its[va]} / {its[vb]} | {ms[va][0]:.2f}, {ms[va][1]:.2f} | "
                     f"{ms[vb][0]:.2f}, {ms[vb][1]:.2f} | {ms[va][0] / ms[vb][0]:.2f} | "
                     f"{_peak_relative(xs[va], xs[vb]):.1e} |")
    record(args, name, title, lines)


def bench_order(args) -> None:
    """The fused CG with its dot products in fixed-order block sums (the CPU's default: one result
    on any thread count) against atomic sums (the order the threads happen to take)."""
    backend.init(args.arch, args.precision)
    if not backend.is_cpu():
        raise TmpsError("tmps bench order compares the CPU's two summation orders: run it with --arch cpu")
    _compare_solves(args, "order", "CG: fixed-order against atomic dot products", "fixed",
                    (("fixed order", True), ("atomic", False)), SPEED_CASES[2:4])


def bench_columns(args) -> None:
    """The fused CG reading its columns as int16 offsets from the diagonal (where they fit: the
    default) against the int32 columns, on the peer tank's two 6.9 mm systems and the channel's
    paper preset."""
    backend.init(args.arch, args.precision)
    cases = SPEED_CASES[2:4] + [("channel paper", "channel", "paper", [])]
    _compare_solves(args, "columns", "CG: int16 column offsets against int32 columns", "narrow",
                    (("int16 offsets", True), ("int32 columns", False)), cases[:1] if args.quick else cases,
                    lambda solver: None if solver.narrow else "a column lies past int16 of its diagonal")
