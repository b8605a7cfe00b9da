"""Drive a simulation to its end time, writing the output folder as it goes.

Nothing is lost when a run stops: every file is written atomically, a
checkpoint is written every ``checkpoint.interval`` simulated seconds or
``checkpoint.wall_interval`` wall seconds (whichever comes first), at the
end, and on SIGINT/SIGTERM; ``resume=True`` continues from the newest
checkpoint, rewinding the particle series and series.csv to it, so frames
are neither duplicated nor skipped. A stability error keeps the last good
checkpoint and records the reason in run.json. So does a file that cannot be
written (a full disk, a folder removed under the run): the run stops at once
with one line naming the file, the cause and the ``--resume`` command, and the
checkpoints already written stay as they were (a new one replaces none until
it is whole).

Series rows, frames and checkpoints are written at the first step at or past
each of their times (a row records its own t): the step is never shortened to
land on one, so the trajectory does not depend on the output settings, and no
step is spent on them (clipping to the peer tank's 5 ms rows took 337 steps
instead of 306 for the lean set, and 1.06x its wall time stepped in turn, at
12.5 % against 12.6 % front error). Only the last steps land on ``t_end``.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from tmps import __version__, backend
from tmps.bed.abrasion import bed_summary
from tmps.config import derive
from tmps.errors import OutputError, StabilityError, TmpsError
from tmps.io import checkpoint as ckpt
from tmps.io.lock import RunLock
from tmps.io.output import OutputDir, read_series
from tmps.simulation import Simulation


class Interrupted(TmpsError):
    """SIGINT or SIGTERM arrived; a checkpoint was written."""


def versions() -> dict:
    import meshio
    import taichi as ti

    return {"tmps": __version__, "taichi": ".".join(map(str, ti.__version__)), "numpy": np.__version__,
            "meshio": meshio.__version__, "python": platform.python_version()}


class _Signals:
    """Turn SIGINT/SIGTERM into a flag the step loop polls (restored on exit)."""

    def __init__(self):
        self.caught = None
        self._old = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread: leave the handlers alone
                pass
        return self

    def _handle(self, signum, frame):
        self.caught = signal.Signals(signum).name

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)


def land(sim, t_end: float) -> None:
    """Shorten the next step so that the last steps land on ``t_end``, none under half a step:
    with less than two steps left, two halves of what is left, or all of it if under one."""
    left = t_end - sim.t
    if left < 2.0 * sim.dt:
        sim.dt = left if left <= sim.dt else 0.5 * left


def next_time(due: float, interval: float, t: float, eps: float) -> float:
    """The first of ``due + k interval`` (k >= 1) after ``t``: the next output time once one is
    written at ``t`` (a step longer than the interval passes several; each is written once)."""
    while due <= t + eps:
        due += interval
    return due


class _Clock:
    """Where a run's wall time goes: ``with clock("series"): ...`` adds that block's seconds to
    ``series``. The parts: ``start`` (the simulation built, a checkpoint restored), ``first_step``
    (its kernels loaded or compiled, as well as stepped), ``steps`` (the others), ``series`` (the
    scene's measurements), ``output`` (frames, bed files, checkpoints)."""

    PARTS = ("start", "first_step", "steps", "series", "output")

    def __init__(self):
        self.s = dict.fromkeys(self.PARTS, 0.0)

    @contextlib.contextmanager
    def __call__(self, part: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.s[part] += time.perf_counter() - t0

    def split(self, wall: float) -> dict:
        """The parts and ``other`` (the loop's own time, the progress bar, run.json), in seconds."""
        return {**self.s, "other": wall - sum(self.s.values())}


def run(scene, cfg, out_dir, progress: bool = True, resume: bool = False) -> dict:
    """Run ``scene`` with ``cfg`` into ``out_dir`` (or continue it), holding its ``run.lock``;
    returns the run.json contents."""
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    with RunLock(out_dir):
        return _run(scene, cfg, out_dir, progress, resume)


def _run(scene, cfg, out_dir, progress: bool, resume: bool) -> dict:
    out = OutputDir(out_dir)
    layout = scene.build(cfg)
    info = {
        "scene": scene.name, "scene_file": str(scene.path), "status": "running",
        "arch": backend.current()["arch"], "precision": cfg.numerics.precision,
        "versions": versions(), "machine": {"platform": platform.platform(), "cpus": os.cpu_count() or 1},
        "config": cfg.to_dict(), "derived": derive(cfg).to_dict(),
        "gravity": list(cfg.physics.gravity), "command": " ".join(sys.argv),
        "render": _render_hints(scene, cfg),
    }
    wall0, clock = time.perf_counter(), _Clock()
    with clock("start"):
        sim = Simulation(cfg, layout)
    info["particles"] = {"total": sim.particles.n, "fluid": sim.fluid_count}
    t_end, out_cfg, ck_cfg = cfg.run.t_end, cfg.output, cfg.checkpoint
    bed_formats = tuple(f.strip() for f in out_cfg.bed_meshes.split(",") if f.strip())
    eps = 1e-9 * max(1.0, t_end)
    book = {"frames": [], "next_frame": out_cfg.interval, "next_series": out_cfg.series_interval,
            "next_ckpt": ck_cfg.interval}
    if resume:
        with clock("start"):
            path, state = ckpt.newest_valid(out.root, warn=lambda m: print(f"tmps: warning: {m}", file=sys.stderr))
            check_resumable(state["meta"], scene.name, cfg, path)
            sim.restore(state)
        book = {k: state["meta"][k] for k in book}
        out.rewind(book["frames"], sim.t + eps)
        info["resumed_from"] = str(path)
    steps0, cg_total, last_ckpt_wall = sim.step, 0, time.perf_counter()
    builds0 = sim.neighbors.builds
    status, bar = "interrupted", _progress(t_end, progress, sim.t)

    def save():
        nonlocal last_ckpt_wall
        with clock("output"):
            out.flush_series()
            book["frames"] = list(out.frames)
            info["last_checkpoint"] = str(ckpt.save(out.root, sim, book, ck_cfg.keep, scene.name))
        last_ckpt_wall = time.perf_counter()

    def measure():
        with clock("series"):
            row = scene.measure(sim)
            if cfg.domain.escape == "delete":  # what left the box so far, beside the scene's own
                row.update({k: sim.books.get(k, 0) for k in ESCAPED})
            out.add_row(row)

    def frame():
        with clock("output"):
            out.write_frame(sim.particles, sim.t, sim.bodies, sim.bed, bed_formats, out_cfg.vtu)
            out.flush_series()

    try:
        with _Signals() as signals:
            if not resume:
                measure()
                frame()
                save()                                    # a failure before the first interval can resume too
            out.write_run_json(info)
            while sim.t < t_end - eps and not (cfg.run.max_steps and sim.step >= cfg.run.max_steps):
                land(sim, t_end)                      # the last steps land on t_end
                with clock("first_step" if sim.step == steps0 else "steps"):
                    step = sim.advance()
                cg_total += step["cg_iterations"]
                if bar is not None:
                    bar.update(step["dt"])
                    rate = (sim.step - steps0) / (time.perf_counter() - wall0)
                    bar.set_postfix(steps=sim.step, steps_s=f"{rate:.1f}", cg=step["cg_iterations"])
                if sim.t >= book["next_series"] - eps:  # the first step at or past a sample time
                    measure()
                    book["next_series"] = next_time(book["next_series"], out_cfg.series_interval, sim.t, eps)
                if sim.t >= book["next_frame"] - eps:
                    frame()
                    book["next_frame"] = next_time(book["next_frame"], out_cfg.interval, sim.t, eps)
                if sim.t >= book["next_ckpt"] - eps or time.perf_counter() - last_ckpt_wall > ck_cfg.wall_interval:
                    book["next_ckpt"] = next_time(book["next_ckpt"], ck_cfg.interval, sim.t, eps)
                    save()
                if signals.caught:
                    save()
                    raise Interrupted(f"{signals.caught} at step {sim.step}, t = {sim.t:.6g} s; "
                                      f"checkpoint written, continue with: tmps run --resume {out.root}")
            save()
            if sim.bed is not None:
                with clock("output"):
                    out.write_bed(sim.bed, sim.t, "final")
            status = "finished"
    except StabilityError as err:
        status = "failed"
        info["error"] = str(err)
        raise
    except Interrupted as err:
        info["error"] = str(err)
        raise
    except OSError as err:
        status = "failed"
        kept = ckpt.latest(out.root)
        info["error"] = (f"writing {err.filename or 'the output'} failed at step {sim.step}, t = {sim.t:.6g} s: "
                         f"{err.strerror or err}; the run is stopped, its newest checkpoint kept "
                         f"({kept.name if kept else 'none'}): make room, then continue with: tmps run --resume {out.root}")
        raise OutputError(info["error"]) from err
    finally:
        if bar is not None:
            bar.close()
        _unless_full(out.flush_series)
        wall = time.perf_counter() - wall0
        done = sim.step - steps0
        info.update(status=status, wall_s=wall, steps=sim.step, steps_this_process=done, t=sim.t,
                    cg_iterations_mean=cg_total / max(1, done),
                    neighbour_builds_per_step=(sim.neighbors.builds - builds0) / max(1, done),
                    particle_steps_per_s=sim.particles.n * done / max(wall, 1e-9), wall_split_s=clock.split(wall))
        if sim.bed is not None:
            info["bed"] = bed_summary(sim.bed.to_numpy(), sim.derived.d)
        if cfg.domain.escape == "delete":
            info["escaped"] = {**{k[len("escaped_"):]: int(sim.books.get(k, 0)) for k in ESCAPED},
                               "water_volume_m3": sim.books.get("escaped_water", 0) * sim.derived.d ** 3}
        if status == "finished":
            finish = getattr(scene.module, "finish", None)
            if finish is not None:
                finish(sim, layout)
            info["summary"] = scene.summarize(read_series(out.root / "series.csv"), cfg, layout)
        _unless_full(out.write_run_json, info)
        sim.destroy()
    return info


def _unless_full(write, *args) -> None:
    """``write(*args)``; where the disk refuses it too, a warning instead of an error that would
    hide the one that stopped the run."""
    try:
        write(*args)
    except OSError as err:
        print(f"tmps: warning: {getattr(write, '__name__', 'write')} failed too: {err.strerror or err}", file=sys.stderr)


#: the books of domain.escape = delete (series.csv columns and run.json's ``escaped``)
ESCAPED = ("escaped_water", "escaped_solid", "escaped_gravel")

#: config sections a resumed run may set anew (they do not change the physics)
RESUME_MAY_CHANGE = ("run", "output", "checkpoint", "domain")


def _first_difference(a, b, where=""):
    """The dotted key of the first value that differs between two nested dicts (None: equal)."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a:  # a key the checkpoint's writer did not have yet: its default holds
                continue
            got = _first_difference(a.get(k), b.get(k), f"{where}.{k}" if where else k)
            if got is not None:
                return got
        return None
    return None if a == b else where


def check_resumable(meta: dict, scene_name: str, cfg, path) -> None:
    """Refuse a checkpoint of another scene or of another physical configuration (the sections
    run, output and checkpoint may change on resume); warn once when another tmps version wrote it."""
    if meta.get("scene") and meta["scene"] != scene_name:
        raise TmpsError(f"{path.name} is a checkpoint of scene {meta['scene']!r}, not {scene_name!r}: "
                        "resume it in its own folder")
    mine = json.loads(json.dumps(cfg.to_dict(), default=float))
    theirs = json.loads(json.dumps(meta.get("config", mine), default=float))
    for c in (mine, theirs):
        for section in RESUME_MAY_CHANGE:
            c.pop(section, None)
    key = _first_difference(theirs, mine)
    if key is not None:
        raise TmpsError(f"{path.name} was written with {key} = {_get(theirs, key)!r}, this run has "
                        f"{_get(mine, key)!r}: resume with the run's own config (tmps run --resume DIR)")
    if meta.get("tmps_version", __version__) != __version__:
        print(f"tmps: warning: {path.name} was written by tmps {meta['tmps_version']}, this is {__version__}",
              file=sys.stderr)


def _get(d: dict, dotted: str):
    for k in dotted.split("."):
        d = d.get(k) if isinstance(d, dict) else None
    return d


def _render_hints(scene, cfg) -> dict:
    """The scene's camera option for the renderer: ``camera(cfg) -> {"box": [lo, hi]}`` frames
    every view on that box instead of the whole scene."""
    camera = getattr(scene.module, "camera", None)
    if camera is None:
        return {}
    hints = dict(camera(cfg))
    unknown = set(hints) - {"box"}
    if unknown:
        raise TmpsError(f"{scene.name}: camera() returned unknown keys {sorted(unknown)} (allowed: box)")
    lo, hi = (list(map(float, v)) for v in hints["box"])
    return {"box": [lo, hi]}


def _progress(total: float, enabled: bool, start: float = 0.0):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=start, unit="s", unit_scale=False, mininterval=1.0, disable=None,
                bar_format="{l_bar}{bar}| {n:.4f}/{total:.4f} s sim [{elapsed}<{remaining}{postfix}]",
                file=sys.stderr)


def run_args(scene: str, preset: str, out, arch: str = "cpu", over: dict | None = None) -> list[str]:
    """The ``tmps`` arguments of :func:`run_apart`'s child: ``over`` (overrides by section) as
    ``--set section.key=value``, the precision as ``--precision``; no particle files."""
    args = ["run", scene, "--preset", preset, "--out", str(out), "--no-progress", "--arch", arch,
            "--set", "output.vtu=false"]
    for section, values in (over or {}).items():
        for k, v in values.items():
            args += (["--precision", v] if (section, k) == ("numerics", "precision")
                     else ["--set", f"{section}.{k}={v}"])
    return args


def run_apart(scene: str, preset: str, out, arch: str = "cpu", over: dict | None = None,
              threads: int | None = None, env: dict | None = None) -> dict:
    """``tmps run`` of ``scene`` in a process of its own (``ti.init`` is once per process: another
    precision, backend or thread count), into ``out``, with ``over`` (overrides by section, the
    precision included), ``env`` added to its environment; returns its run.json. A failed run raises
    with its last error line."""
    cmd = [sys.executable, "-m", "tmps.cli", *run_args(scene, preset, out, arch, over)]
    env = dict(os.environ, **(env or {}), **({"TMPS_THREADS": str(threads)} if threads is not None else {}))
    done = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["failed"])[-1]
        raise TmpsError(f"{arch} run of {scene} {preset} failed: {tail}")
    return json.loads((Path(out) / "run.json").read_text())
