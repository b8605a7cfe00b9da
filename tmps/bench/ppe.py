"""``tmps bench ppe``: source term, relaxation, compressibility, Laplacian radius and CG tolerance
against accuracy (dam-break front, hydrostatic pressure, resting kinetic energy)."""

from __future__ import annotations

import tempfile
from pathlib import Path

from tmps import backend
from tmps.app import runner, scene
from tmps.bench.common import on_global_defaults, record, select
from tmps.bench.rows import PPE_VARIANTS
from tmps.errors import TmpsError
from tmps.io.output import read_series


def bench_ppe(args) -> None:
    """Source term, relaxation gamma, compressibility alpha, Laplacian radius and CG tolerance against
    accuracy (dam-break front, hydrostatic pressure, resting kinetic energy) and CG iterations."""
    variants = select(PPE_VARIANTS, args.only, "ppe")  # before ti.init
    variants = variants[:2] if args.quick else variants
    backend.init(args.arch, "f64")
    db, hs = scene.load("dam_break"), scene.load("hydrostatic")
    lines = ["Dam break `ci` (a/d = 12) and hydrostatic `ci` (1.5 s), f64. KE: mean kinetic energy of the "
             "hydrostatic tank in the middle and last third of the run (J; 1 kg of water).", "",
             "| variant | dam-break front err | CG it | wall s | hydrostatic bottom p err | deep p err "
             "| KE middle third | KE last third | CG it | wall s |", "|---|---|---|---|---|---|---|---|---|---|"]
    for label, num in variants:
        row = [label]
        for sc in (db, hs):
            cfg = sc.config("ci", [on_global_defaults({"numerics": num}, sc.module), {"output": {"vtu": False}}])
            with tempfile.TemporaryDirectory() as tmp:
                try:
                    info = runner.run(sc, cfg, tmp, progress=False)
                except TmpsError as err:  # a variant that blows up is a result too
                    why = "failed: " + str(err).splitlines()[0][:70].replace("|", "/")
                    row += [why, "", ""] if sc is db else [why] + [""] * 5
                    continue
                series = read_series(Path(tmp) / "series.csv")
            s = info["summary"]
            if sc is db:
                row += [f"{100 * s['front_rms_error_martin_moyce']:.1f} %", f"{info['cg_iterations_mean']:.1f}",
                        f"{info['wall_s']:.0f}"]
            else:
                ke = series["kinetic_energy"]
                k = len(ke) // 3
                row += [f"{100 * s['bottom_pressure_rel_error']:+.2f} %", f"{100 * s['deep_pressure_rel_error']:+.2f} %",
                        f"{ke[k:2 * k].mean():.2e}", f"{ke[2 * k:].mean():.2e}", f"{info['cg_iterations_mean']:.1f}",
                        f"{info['wall_s']:.0f}"]
        lines.append("| " + " | ".join(row) + " |")
    record(args, "ppe", "PPE source, relaxation, compressibility, Laplacian radius and CG tolerance against accuracy", lines)
