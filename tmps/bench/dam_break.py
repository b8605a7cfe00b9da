"""``tmps bench dam_break``: the dam break at three resolutions, speed next to its front error."""

from __future__ import annotations

import tempfile

from tmps import backend
from tmps.app import runner, scene
from tmps.bench.common import record


def _dam_break_rows(arch: str, quick: bool, precision: str = "f64"):
    backend.init(arch, precision)
    sc = scene.load("dam_break")
    a = sc.module.A
    rows = []
    for ratio in ((6, 8, 10) if quick else (8, 12, 20)):
        cfg = sc.config("ci", [{"numerics": {"spacing": a / ratio, "precision": precision},
                                "output": {"vtu": False}}])
        with tempfile.TemporaryDirectory() as tmp:
            info = runner.run(sc, cfg, tmp, progress=False)
        s = info["summary"]
        rows.append(dict(ratio=ratio, particles=info["particles"]["total"], fluid=info["particles"]["fluid"],
                         steps=info["steps"], wall=info["wall_s"], pps=info["particle_steps_per_s"],
                         sim_per_hour=info["t"] / info["wall_s"] * 3600, cg=info["cg_iterations_mean"],
                         err=s["front_rms_error_martin_moyce"], err_ko=s["front_rms_error_koshizuka_oka"]))
    return rows


def bench_dam_break(args) -> None:
    rows = _dam_break_rows(args.arch, args.quick)
    lines = ["Dam break `ci` physics (a = 0.05715 m, quasi-2D, 4 spacings wide, to T = 3.5), f64, "
             "wall time includes kernel compilation of the first resolution.", "",
             "| a/d | particles (fluid) | steps | wall s | particle-steps/s | sim s per wall h | mean CG it "
             "| front RMS err vs M&M | vs K&O MPS |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['ratio']} | {r['particles']} ({r['fluid']}) | {r['steps']} | {r['wall']:.1f} | "
                     f"{r['pps']:.3g} | {r['sim_per_hour']:.3g} | {r['cg']:.1f} | {100 * r['err']:.1f} % | "
                     f"{100 * r['err_ko']:.1f} % |")
    record(args, "dam_break", "Dam break: speed against error", lines)
