"""``tmps bench grid``: the dense counting-sort grid against the sparse pointer grid, time to bin
the particles and build the neighbour list, on a compact and on a mostly empty domain."""

from __future__ import annotations

import time

import numpy as np
import taichi as ti

from tmps import backend
from tmps.bench.common import record
from tmps.mps.neighbors import GRIDS, GridSpec, NeighborList
from tmps.state import Kind, Particles


def _time_grid(grid_name: str, layout_x, kind, lo, hi, r: float, repeats: int):
    p = Particles(len(layout_x))
    p.load(layout_x, kind)
    grid = GRIDS[grid_name](GridSpec(np.asarray(lo) - r, np.asarray(hi) + r, r), len(layout_x))
    nl = NeighborList(len(layout_x), 40 * len(layout_x))
    grid.bin(p)
    nl.build(grid, p, r)  # compile + size the list
    ti.sync()
    t0 = time.perf_counter()
    for _ in range(repeats):
        grid.bin(p)
        nl.build(grid, p, r)
    ti.sync()
    dt = (time.perf_counter() - t0) / repeats
    pairs = nl.total
    for obj in (nl, grid, p):
        obj.destroy()
    return dt, pairs


def bench_grid(args) -> None:
    backend.init(args.arch, "f64")
    d = 0.02
    r = 2.5 * d
    cases = []
    # compact: a block of water filling its box
    ax = (np.arange(40) + 0.5) * d
    x = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)
    cases.append(("compact block 40^3", x, (0, 0, 0), (0.8, 0.8, 0.8)))
    # mostly empty: a 0.15 m deep sheet on a 10.3 m x 0.9 m floor in a box 1 m high
    ax_x = (np.arange(int(10.3 / d)) + 0.5) * d
    ax_y = (np.arange(int(0.9 / d)) + 0.5) * d
    ax_z = (np.arange(int(0.15 / d)) + 0.5) * d
    x = np.stack(np.meshgrid(ax_x, ax_y, ax_z, indexing="ij"), -1).reshape(-1, 3)
    cases.append(("channel sheet 10.3 x 0.9 x 0.15 m in a 1 m high box", x, (0, 0, 0), (10.3, 0.9, 1.0)))
    lines = ["Time to bin the particles and build the CSR neighbour list (r = 2.5 d), mean of repeats.", "",
             "| case | particles | grid | ms per build | pairs |", "|---|---|---|---|---|"]
    for name, x, lo, hi in cases:
        kind = np.full(len(x), Kind.FLUID, np.int32)
        for g in ("dense", "sparse"):
            dt, pairs = _time_grid(g, x, kind, lo, hi, r, 3 if args.quick else 10)
            lines.append(f"| {name} | {len(x)} | {g} | {1e3 * dt:.1f} | {pairs} |")
    record(args, "grid", "Neighbour grid: dense counting sort vs sparse pointer blocks", lines)
