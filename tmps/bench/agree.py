"""Do two runs of one scene agree? The same code on two backends or thread counts.

On the CPU every sum over particles adds in a fixed order, so any two thread
counts give the same bits. On CUDA some sums are atomic, in the order the
hardware picks, so CPU and CUDA runs differ by round-off, amplified by a
chaotic free-surface flow; and the CG stops at a relative residual, so each
step's pressures differ by up to about that tolerance. This module runs a scene twice, in two processes (``ti.init``
is once per process), each to the same step count, and compares the final
checkpoints particle by particle (matched by stable id):

- ``dx``: max |x_a - x_b| over the particles, in spacings d;
- ``dv``: max |v_a - v_b| over the particles, relative to the run's max |v|;
- ``dp``: max |p_a - p_b| relative to the peak pressure.

``tmps bench agree`` records it for CPU against CUDA (or 1 CPU thread
against all of them); the tests ask the same bits for the thread count.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from tmps.app.runner import run_apart
from tmps.bench.common import record
from tmps.bench.rows import AGREE_CASES
from tmps.config import deep_merge
from tmps.errors import TmpsError
from tmps.io import checkpoint as ckpt


def final_state(run_dir) -> dict:
    """The newest checkpoint of ``run_dir``: meta, and x, v, p, kind sorted by particle id."""
    path = ckpt.latest(run_dir)
    if path is None:
        raise TmpsError(f"{run_dir}: no checkpoint to compare (did the run finish?)")
    s = ckpt.load(path)
    order = np.argsort(s["id"])
    return {"meta": s["meta"], **{k: s[k][order] for k in ("id", "x", "v", "p", "kind")}}


def compare(run_a, run_b) -> dict:
    """Particle-by-particle difference of the final states of two runs of one scene."""
    a, b = final_state(run_a), final_state(run_b)
    if a["meta"]["step"] != b["meta"]["step"]:
        raise TmpsError(f"the runs stopped at different steps ({a['meta']['step']} and {b['meta']['step']})")
    if not np.array_equal(a["id"], b["id"]):
        raise TmpsError("the runs hold different particles (ids differ)")
    d = float(a["meta"]["config"]["numerics"]["spacing"])
    vmax = max(float(np.abs(a["v"]).max()), 1e-300)
    pmax = max(float(np.abs(a["p"]).max()), 1e-300)
    return {"step": int(a["meta"]["step"]), "t": float(a["meta"]["t"]),
            "dx": float(np.linalg.norm(a["x"] - b["x"], axis=1).max() / d),
            "dv": float(np.linalg.norm(a["v"] - b["v"], axis=1).max() / vmax),
            "dp": float(np.abs(a["p"] - b["p"]).max() / pmax)}


def run(scene: str, preset: str, steps: int, out, arch: str = "cpu", threads: int | None = None,
        over: dict | None = None) -> Path:
    """``scene`` to ``steps`` steps (f64) in a process of its own, with ``over`` (overrides by
    section); its output folder."""
    run_apart(scene, preset, out, arch, deep_merge(over or {}, {"run": {"max_steps": steps}}), threads)
    return Path(out)


def bench_agree(args) -> None:
    """The same code on two sides: one CPU thread (the reference) against all CPU threads and,
    with ``--arch cuda``, against CUDA; final states compared particle by particle."""
    steps_of = (lambda n: 20) if args.quick else (lambda n: n)
    sides = [("cpu, all threads", "cpu")] + ([("cuda", "cuda")] if args.arch == "cuda" else [])
    lines = ["Each scene run to the same step count in processes of its own, f64, CG tolerance 1e-6; "
             "the reference is the CPU backend on 1 thread. dx: max |x - x_ref| in spacings; dv: max "
             "|v - v_ref| / max |v|; dp: max |p - p_ref| / max p (see `tmps/bench/agree.py`).", "",
             "| scene | steps | t (s) | against 1 CPU thread | dx (d) | dv | dp |", "|---|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        for scene_name, preset, n in AGREE_CASES:
            ref = run(scene_name, preset, steps_of(n), Path(tmp) / f"{scene_name}_ref", "cpu", threads=1)
            for label, arch in sides:
                other = run(scene_name, preset, steps_of(n), Path(tmp) / f"{scene_name}_{arch}", arch)
                c = compare(ref, other)
                lines.append(f"| {scene_name} {preset} | {c['step']} | {c['t']:.4g} | {label} | {c['dx']:.2e} | "
                             f"{c['dv']:.2e} | {c['dp']:.2e} |")
    record(args, "agree", "Agreement: the same code on one CPU thread, all of them and CUDA", lines)
