"""``tmps bench startup``: what a simulation's start costs, on an empty and on a warm offline cache."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from tmps.app.runner import run_apart
from tmps.bench.common import record
from tmps.bench.rows import STARTUP_SCENES


def bench_startup(args) -> None:
    """What a simulation's start costs: each scene's ``ci`` preset for a few steps in a process of
    its own, first on an empty Taichi offline cache (every kernel instance compiles, as on a fresh
    install and in the CI, where each simulation's own SNode tree makes its kernels new), then again
    on the cache that run left (the kernels load). The cache's files count the kernel instances."""
    steps = 3
    lines = [f"Each scene's `ci` preset to step {steps} (`tmps run ... --set run.max_steps={steps}`), in a "
             "process of its own, on an empty offline cache (cold) and then on the cache it left (warm): "
             "the process's wall time (Python and Taichi's start included), and the kernel instances it "
             "compiled (the cache's files).", "",
             "| scene | particles | kernel instances | cold s | warm s | cold - warm s |", "|---|---|---|---|---|---|"]
    for name in STARTUP_SCENES:
        with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
            env = {"TI_OFFLINE_CACHE_FILE_PATH": cache}
            walls = []
            for side in ("cold", "warm"):
                t0 = time.perf_counter()
                info = run_apart(name, "ci", Path(out) / side, args.arch, {"run": {"max_steps": steps}}, env=env)
                walls.append(time.perf_counter() - t0)
                if side == "cold":
                    instances = sum(1 for f in Path(cache).rglob("*") if f.is_file() and f.suffix == ".tic")
        lines.append(f"| {name} | {info['particles']['total']} | {instances} | {walls[0]:.1f} | {walls[1]:.1f} | "
                     f"{walls[0] - walls[1]:.1f} |")
    record(args, "startup", "Start-up: kernel compilation per simulation", lines)
