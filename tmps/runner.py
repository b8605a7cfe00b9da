"""Drive a simulation to its end time, writing the output folder as it goes."""

from __future__ import annotations

import platform
import sys
import time

import numpy as np

from . import __version__, backend
from .config import derive
from .errors import StabilityError
from .io.output import OutputDir, read_series
from .simulation import Simulation


def versions() -> dict:
    import meshio
    import taichi as ti

    return {"tmps": __version__, "taichi": ".".join(map(str, ti.__version__)), "numpy": np.__version__,
            "meshio": meshio.__version__, "python": platform.python_version()}


def run(scene, cfg, out_dir, progress: bool = True) -> dict:
    """Run ``scene`` with ``cfg`` into ``out_dir``; returns the run.json contents."""
    out = OutputDir(out_dir)
    layout = scene.build(cfg)
    info = {
        "scene": scene.name, "scene_file": str(scene.path), "status": "running",
        "arch": backend.current()["arch"], "precision": cfg.numerics.precision,
        "versions": versions(), "machine": {"platform": platform.platform(), "cpus": _cpus()},
        "config": cfg.to_dict(), "derived": derive(cfg).to_dict(),
        "gravity": list(cfg.physics.gravity), "command": " ".join(sys.argv),
    }
    wall0 = time.perf_counter()
    sim = Simulation(cfg, layout)
    info["particles"] = {"total": sim.particles.n, "fluid": sim.fluid_count}
    out.write_run_json(info)
    t_end, out_cfg = cfg.run.t_end, cfg.output
    bar = _progress(t_end, progress)
    cg_total = 0
    try:
        out.add_row(scene.measure(sim))
        if out_cfg.vtu:
            out.write_frame(sim.particles, sim.t)
        next_series = out_cfg.series_interval
        next_frame = out_cfg.interval
        eps = 1e-9 * max(1.0, t_end)
        while sim.t < t_end - eps and not (cfg.run.max_steps and sim.step >= cfg.run.max_steps):
            target = min(next_series, t_end)
            if target - sim.t < sim.dt:           # land exactly on the next sample time
                sim.dt = max(target - sim.t, 1e-3 * sim.dt)
            step = sim.advance()
            cg_total += step["cg_iterations"]
            if bar is not None:
                bar.update(step["dt"])
                el = time.perf_counter() - wall0
                bar.set_postfix(steps=sim.step, steps_s=f"{sim.step / el:.1f}", cg=step["cg_iterations"])
            if sim.t >= next_series - eps:
                out.add_row(scene.measure(sim))
                next_series += out_cfg.series_interval
            if sim.t >= next_frame - eps:
                if out_cfg.vtu:
                    out.write_frame(sim.particles, sim.t)
                out.flush_series()
                next_frame += out_cfg.interval
        status = "finished"
    except StabilityError as err:
        status = "failed"
        info["error"] = str(err)
        raise
    finally:
        if bar is not None:
            bar.close()
        out.flush_series()
        wall = time.perf_counter() - wall0
        info.update(status=status if "status" in locals() else "interrupted", wall_s=wall, steps=sim.step,
                    t=sim.t, cg_iterations_mean=cg_total / max(1, sim.step),
                    particle_steps_per_s=sim.particles.n * sim.step / max(wall, 1e-9))
        if info["status"] == "finished":
            info["summary"] = scene.summarize(read_series(out.root / "series.csv"), cfg, layout)
        out.write_run_json(info)
        sim.destroy()
    return info


def _cpus() -> int:
    import os

    return os.cpu_count() or 1


def _progress(total: float, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="s", unit_scale=False, mininterval=1.0, disable=None, bar_format=(
        "{l_bar}{bar}| {n:.4f}/{total:.4f} s sim [{elapsed}<{remaining}{postfix}]"), file=sys.stderr)
