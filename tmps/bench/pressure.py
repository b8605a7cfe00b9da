"""``tmps bench pressure``: the resting tank's instantaneous pressure, setting by setting.

The measure of the pressure issue, on ``hydrostatic --preset ci`` (d = 1 cm, 16 x 8 x 8 water
particles, 1.5 s): from t = 0.5 s on, every 0.01 s of simulated time, the water deeper than 3
spacings below the initial surface H, each particle's error e_i = p_i / (rho g (H - z_i)) - 1.
Per frame f: the tank's mean error m_f and the scatter s_f = RMS_i (e_i - m_f). Reported: the
time mean of m_f, its RMS over the frames and its worst |m_f| (the whole tank's swing), the RMS
of s_f (the particle-to-particle noise), and the wall time a step (the rows stepped one after
another in this process). No averaging of the pressure itself: each frame is one instant.
Beside them, what the water's arrangement does over the same frames: how far the two top layers'
mean height sits below the lattice's (the column's settling, in d) and the mean number density
of the water deeper than 3 d and 3 d above the floor, over n0. And the same mean, RMS and worst
over the same particles with h from each frame's own free surface instead of H, as the
``hydrostatic`` scene reads it: z_f = the mean height of the water flagged free-surface + d/2.
The column's top layers sink into the gaps of the ones below (a rearrangement of the lattice,
not a compression: the deep water keeps n0), so z_f falls below H and the pressure follows z_f;
the issue's figure is the first, against H.
"""

from __future__ import annotations

import time

import numpy as np

from tmps import backend
from tmps.app import scene
from tmps.bench.common import on_global_defaults, record, select
from tmps.bench.rows import PRESSURE_ROWS
from tmps.errors import TmpsError
from tmps.simulation import Simulation
from tmps.state import Kind

#: the issue's sampling: from this time, every this often, this deep (in spacings)
FROM_T, EVERY, DEEP = 0.5, 0.01, 3.0


def noise(sc, over: dict, t_end: float) -> dict:
    """The module docstring's figures for one setting of the resting tank."""
    cfg = sc.config("ci", [over, {"run": {"t_end": t_end}}])
    d, H = cfg.numerics.spacing, cfg.scene.depth
    rho, g = cfg.fluid.density, float(np.linalg.norm(cfg.physics.gravity))
    means, scatter, steps, wall, settle, bulk, own = [], [], 0, 0.0, [], [], []
    layout = sc.build(cfg)
    per_layer = int(np.count_nonzero(np.abs(layout.x[layout.kind == Kind.FLUID, 2] - (H - 0.5 * d)) < 0.25 * d))
    with Simulation(cfg, layout) as sim:
        sim.advance()  # the first step compiles: left out of the step's cost
        due = FROM_T
        while sim.t < t_end - 1e-9:
            t0 = time.perf_counter()
            sim.advance()
            wall += time.perf_counter() - t0
            steps += 1
            if sim.t >= due - 1e-9:
                due += EVERY
                a = sim.particles.to_numpy(("x", "p", "kind", "nd"))
                h = H - a["x"][:, 2]
                water = a["kind"] == Kind.FLUID
                deep = water & (h > DEEP * d)
                top = np.sort(a["x"][water, 2])[-2 * per_layer:]  # the lattice's two top layers: H - d/2, H - 3d/2
                settle.append((H - d - top.mean()) / d)
                bulk.append(a["nd"][deep & (a["x"][:, 2] > DEEP * d)].mean() / sim.derived.n0)
                e = a["p"][deep] / (rho * g * h[deep]) - 1.0
                means.append(float(e.mean()))
                z_f = sc.module.profile(sim)["z_surface"]  # the scene's own free surface
                own.append(float(np.mean(a["p"][deep] / (rho * g * (z_f - a["x"][deep, 2])) - 1.0)))
                scatter.append(float(np.sqrt(np.mean((e - e.mean()) ** 2))))
    m, o = np.array(means), np.array(own)
    return {"frames": len(m), "time_mean": float(m.mean()), "tank_rms": float(np.sqrt(np.mean(m ** 2))),
            "tank_worst": float(np.abs(m).max()), "scatter_rms": float(np.sqrt(np.mean(np.square(scatter)))),
            "time_mean_own_surface": float(o.mean()), "tank_rms_own_surface": float(np.sqrt(np.mean(o ** 2))),
            "tank_worst_own_surface": float(np.abs(o).max()),
            "step_ms": 1e3 * wall / max(steps, 1), "steps": steps,
            "settling_d": float(np.mean(settle)), "bulk_n_over_n0": float(np.mean(bulk))}


def bench_pressure(args) -> None:
    rows = select(PRESSURE_ROWS, args.only, "pressure")  # before ti.init
    rows = rows[:2] if args.quick else rows
    t_end = 0.8 if args.quick else 1.5
    backend.init(args.arch, "f64")
    sc = scene.load("hydrostatic")
    lines = [f"Resting tank `hydrostatic --preset ci` (d = 1 cm, 1,024 water particles) to {t_end} s, f64: from "
             f"t = {FROM_T} s every {EVERY} s, the water deeper than {DEEP:g} d below the initial surface, "
             "e_i = p_i / (rho g h_i) - 1 (`tmps/bench/pressure.py`). The issue's targets: time mean within 1 %, "
             "tank-mean RMS at most 2 % and worst at most 5 %, scatter at most 3 %, a step at most 1.2x the "
             "defaults'.", "",
             "| setting | time mean | tank-mean RMS | tank-mean worst | scatter RMS | step (ms) | cost vs first row "
             "| settling (d) | bulk n / n0 | from the own surface: mean, RMS, worst |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    first = None
    results = []
    for label, over in rows:
        try:
            r = noise(sc, on_global_defaults(over, sc.module), t_end)
        except TmpsError as err:
            lines.append(f"| {label} | failed: {str(err).splitlines()[0][:80].replace('|', '/')} |||||||||")
            continue
        first = first or r["step_ms"]
        results.append({"label": label, **r})
        lines.append(f"| {label} | {100 * r['time_mean']:+.2f} % | {100 * r['tank_rms']:.2f} % | "
                     f"{100 * r['tank_worst']:.2f} % | {100 * r['scatter_rms']:.2f} % | {r['step_ms']:.2f} | "
                     f"{r['step_ms'] / first:.2f}x | {r['settling_d']:.3f} | {r['bulk_n_over_n0']:.4f} | "
                     f"{100 * r['time_mean_own_surface']:+.2f} / {100 * r['tank_rms_own_surface']:.2f} / "
                     f"{100 * r['tank_worst_own_surface']:.1f} % |")
    record(args, "pressure", "The resting tank's instantaneous pressure: mean, swing and scatter", lines)
