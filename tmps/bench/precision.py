"""``tmps bench precision``: the dam break ``ci`` preset in float32 and float64, one process each
(the precision is fixed at ``ti.init``)."""

from __future__ import annotations

import tempfile

from tmps.app.runner import run_apart
from tmps.bench.common import record


def bench_precision(args) -> None:
    lines = ["Dam break `ci` preset, one process per precision.", "",
             "| precision | particles | steps | wall s | particle-steps/s | mean CG it | front RMS err vs M&M |",
             "|---|---|---|---|---|---|---|"]
    for prec in ("f32", "f64"):
        with tempfile.TemporaryDirectory() as tmp:
            info = run_apart("dam_break", "ci", tmp, args.arch, {"numerics": {"precision": prec}})
        s = info["summary"]
        lines.append(f"| {prec} | {info['particles']['total']} | {info['steps']} | {info['wall_s']:.1f} | "
                     f"{info['particle_steps_per_s']:.3g} | {info['cg_iterations_mean']:.1f} | "
                     f"{100 * s['front_rms_error_martin_moyce']:.1f} % |")
    record(args, "precision", "Precision: float32 vs float64", lines)
