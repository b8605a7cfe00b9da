"""``tmps bench channel``: the channel's ``ci`` preset, throughput next to its discharge and depth
errors, the time of every stage per step, and the ``paper`` preset's projected 10 s."""

from __future__ import annotations

import os
import tempfile
import time

from tmps import backend
from tmps.app import runner, scene
from tmps.boundaries.checks import BASE_BYTES
from tmps.bench.common import record
from tmps.bench.rows import CHANNEL_PAPER_ROWS
from tmps.simulation import Simulation


def bench_channel(args) -> None:
    """The channel's ci preset: throughput next to its discharge and depth errors, and the time of each
    stage per step (the gravel, abrasion and boundary stages included)."""
    backend.init(args.arch, "f64")
    sc = scene.load("channel")
    t_end = 0.1 if args.quick else 0.3
    cfg = sc.config("ci", [{"run": {"t_end": t_end}, "scene": {"spin_up": 0.05}, "output": {"vtu": False}}])
    with tempfile.TemporaryDirectory() as tmp:
        info = runner.run(sc, cfg, tmp, progress=False)
    s = info["summary"]
    lines = [f"Channel `ci` (0.3 m x 1.5 m, d = 2 cm, gravel fed, erodible bed) to t = {t_end} s, f64; wall time "
             "includes kernel compilation.", "",
             "| particles | steps | wall s | particle-steps/s | sim s per wall h | mean CG it | Q error | "
             "depth vs Manning |", "|---|---|---|---|---|---|---|---|",
             f"| {info['particles']['total']} | {info['steps']} | {info['wall_s']:.1f} | "
             f"{info['particle_steps_per_s']:.3g} | {info['t'] / info['wall_s'] * 3600:.3g} | "
             f"{info['cg_iterations_mean']:.1f} | {100 * s['discharge_error']:+.1f} % | "
             f"{100 * (s['depth_measured'] / s['depth_normal_manning'] - 1):+.1f} % |", ""]
    with Simulation(cfg, sc.build(cfg)) as sim:
        for _ in range(30):  # past the first gravel
            sim.advance()
        timers = {}
        steps = 5 if args.quick else 20
        for _ in range(steps):
            sim.advance(timers)
    ms = {k: 1e3 * v / steps for k, v in timers.items()}
    lines += ["Per-stage wall time per step (ms, mean over " + str(steps) + " steps after 30):", "",
              *_stage_table(ms, ".1f")]
    if not args.quick:
        for label, over in CHANNEL_PAPER_ROWS:
            lines += ["", *_paper_projection(sc, label, over)]
    record(args, "channel", "Channel: speed against error", lines)


def _stage_table(ms: dict, fmt: str) -> list[str]:
    """A one-row Markdown table of per-stage milliseconds and their sum, the step."""
    return ["| " + " | ".join(ms) + " | step |", "|" + "---|" * (len(ms) + 1),
            "| " + " | ".join(format(v, fmt) for v in ms.values()) + f" | {format(sum(ms.values()), fmt)} |"]


def _resident_bytes() -> float:
    """This process's resident memory now (Linux /proc; 0 where it cannot be read)."""
    try:
        with open("/proc/self/statm") as fh:
            return float(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0.0


def _paper_projection(sc, label: str = "", over: dict | None = None, warm: int = 5, steps: int = 200) -> list[str]:
    """The channel's ``paper`` preset (the paper's 10.3 m channel) for ``steps`` steps after ``warm``
    from its start at normal flow, at its defaults or with ``over`` (named ``label``): time per step,
    the wall time its 10 s would take at that rate and time step, and the memory it holds."""
    cfg = sc.config("paper", [over] if over else None)
    t0 = time.perf_counter()
    rss0 = _resident_bytes()
    with Simulation(cfg, sc.build(cfg)) as sim:
        build = time.perf_counter() - t0
        for _ in range(warm):
            sim.advance()
        timers, t_sim = {}, sim.t
        for _ in range(steps):
            sim.advance(timers)
        n, dt_mean = sim.particles.n, (sim.t - t_sim) / steps
        rss = _resident_bytes()
    step = sum(timers.values()) / steps
    fits = (24e9 - BASE_BYTES) / max((rss - rss0) / n, 1.0)
    total = cfg.run.t_end / dt_mean * step
    ms = {k: 1e3 * v / steps for k, v in timers.items()}
    return [f"Channel `paper` preset{', ' + label if label else ''} (10.3 m x 0.9 m, {n} particles), {steps} steps "
            f"after {warm} from its start "
            f"at normal flow (built in {build:.0f} s): **{step:.2f} s a step** at dt = {dt_mean:.2e} s, so its "
            f"{cfg.run.t_end:g} s would take **{total / 3600:.2f} h** on this machine (projected, not run). "
            f"Resident memory {rss / 1e9:.2f} GB, {(rss - rss0) / n / 1e3:.1f} kB a particle over the process "
            f"before it: 24 GB holds about {fits:.3g} particles.", "",
            *_stage_table(ms, ".0f")]
