"""``tmps sweep``: one ``tmps run`` per point of a parameter grid, scheduled by Dask distributed.

A grid is one or more axes ``SECTION.KEY=V1,V2,...``; the points are their product, or with
``zip`` their element-wise pairing. Each point runs as a child process (``python -m tmps run``)
in its own folder under the sweep's folder, named by its values, so that

- a finished point (its run.json says finished) is never run again;
- a point that stopped (the sweep interrupted, its worker lost) continues with ``--resume``
  from its newest checkpoint: a child whose worker dies gets SIGTERM (Linux: the parent-death
  signal), writes a checkpoint and lets its lock go, and the point's next try waits for that;
- a point that fails is recorded with its one-line message and the others go on.

Every point's configuration is resolved and checked before anything runs (an unknown key or a
value out of range refuses the whole grid, naming the point). The work is scheduled by Dask:
with no address, a ``LocalCluster`` of ``workers`` threads in this process (each only waits on
its child, which gets ``TMPS_THREADS`` = cores / workers); with ``scheduler``, any running Dask
cluster (the workers need tmps installed and the sweep's folder on a shared file system); with
``slurm``, a ``dask_jobqueue.SLURMCluster`` of ``workers`` jobs (the ``cluster`` extra).

``sweep.json`` (the grid and every point's status, message and summary) is rewritten after
each point ends; ``sweep.csv`` (one row a point, its swept values and the summary's numbers
flattened as ``a.b.c`` columns) and the plots (``sweep_KEY.png``: the scene's ``SWEEP``
results against each swept key) at the end.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from tmps import config as config_mod
from tmps.errors import ConfigError, TmpsError
from tmps.io import lock
from tmps.io.atomic import write_json, write_text


@dataclass(frozen=True)
class Axis:
    key: str             # SECTION.KEY
    values: tuple        # as given on the command line (strings)


@dataclass
class Point:
    values: dict                                   # key -> value string, in axis order
    folder: Path
    particles: int = 0                             # at the start
    steps: int = 0                                 # t_end / dt_max: a lower bound
    status: str = "queued"                         # queued | running | finished | failed
    message: str = ""
    summary: dict = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def sets(self) -> list[str]:
        return [f"{k}={v}" for k, v in self.values.items()]

    def row(self) -> dict:
        return {"folder": self.folder.name, "values": self.values, "status": self.status, "message": self.message,
                "particles": self.particles, "steps_at_least": self.steps, "wall_s": self.wall_s,
                "summary": self.summary}


def split_values(text: str) -> list[str]:
    """``"0.1,0.2"`` -> ``["0.1", "0.2"]``; commas inside brackets stay (``[0,0,-9.81],[1,0,-9.8]``)."""
    out, depth, cur = [], 0, ""
    for ch in text:
        depth += ch in "[{(" and 1 or (-1 if ch in "]})" else 0)
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    out.append(cur)
    return [v.strip() for v in out]


def parse_grid(specs: list[str]) -> list[Axis]:
    axes = []
    for spec in specs:
        if "=" not in spec:
            raise ConfigError(f"--grid {spec!r}: expected SECTION.KEY=V1,V2,..., e.g. scene.discharge=0.1,0.2")
        key, raw = (s.strip() for s in spec.split("=", 1))
        if len(key.split(".")) != 2 or not all(key.split(".")):
            raise ConfigError(f"--grid {spec!r}: the key must be SECTION.KEY, e.g. scene.discharge")
        values = split_values(raw)
        if not all(values):
            raise ConfigError(f"--grid {spec!r}: an empty value; give V1,V2,... without empty entries")
        if key in (a.key for a in axes):
            raise ConfigError(f"--grid {key}: given twice; give each key once with all its values")
        axes.append(Axis(key, tuple(values)))
    if not axes:
        raise ConfigError("tmps sweep: give at least one --grid SECTION.KEY=V1,V2,...")
    return axes


def combinations(axes: list[Axis], zipped: bool) -> list[dict]:
    if zipped:
        lengths = {len(a.values) for a in axes}
        if len(lengths) != 1:
            raise ConfigError("--zip: every --grid needs the same number of values (got "
                              + ", ".join(f"{a.key}: {len(a.values)}" for a in axes) + ")")
        return [dict(zip((a.key for a in axes), vals)) for vals in zip(*(a.values for a in axes))]
    return [dict(zip((a.key for a in axes), vals)) for vals in itertools.product(*(a.values for a in axes))]


def folder_name(values: dict) -> str:
    """A point's folder from its values: ``discharge=0.1_supply=0.2`` (the key's last part; other
    characters than letters, digits, ``.+-=`` become ``-``)."""
    return "_".join(re.sub(r"[^A-Za-z0-9.+=-]", "-", f"{k.split('.')[-1]}={v}") for k, v in values.items())


def plan(sc, preset: str, axes: list[Axis], zipped: bool, out, sets: list[str] = (), build: bool = True) -> list[Point]:
    """The points, each checked as ``tmps check`` would (and built, for its particle count, with
    ``build``); the first bad point refuses the grid with one line naming it."""
    from tmps.config import derive

    points, names = [], set()
    for values in combinations(axes, zipped):
        label = ", ".join(f"{k}={v}" for k, v in values.items())
        over = [config_mod.parse_assignment(s) for s in list(sets) + [f"{k}={v}" for k, v in values.items()]]
        try:
            cfg = sc.config(preset, over)
            derive(cfg)
            lay = sc.build(cfg) if build else None
        except TmpsError as err:
            raise ConfigError(f"sweep point ({label}): {err}") from err
        name = folder_name(values)
        if name in names:
            raise ConfigError(f"sweep point ({label}): the same folder as another point ({name}); give distinct values")
        names.add(name)
        n = 0 if lay is None else len(lay.x) + sum(len(b.offsets) for b in lay.bodies)
        steps = math.ceil(cfg.run.t_end / cfg.numerics.dt_max - 1e-9)
        points.append(Point(values=values, folder=Path(out) / name, particles=n,
                            steps=min(steps, cfg.run.max_steps) if cfg.run.max_steps else steps))
    return points


def state_of(folder: Path) -> str:
    """new (nothing there), finished, resumable (a checkpoint), or restart (a run.json, no checkpoint)."""
    meta = folder / "run.json"
    if not meta.is_file():
        return "new"
    try:
        if json.loads(meta.read_text()).get("status") == "finished":
            return "finished"
    except (OSError, ValueError):
        pass
    return "resumable" if any((folder / "checkpoints").glob("ckpt_*.npz")) else "restart"


def child_args(spec: dict) -> list[str]:
    folder = Path(spec["folder"])
    st = state_of(folder)
    sets = [a for s in spec["sets"] for a in ("--set", s)]  # on a resume too: the sweep's run.t_end, say, may have grown
    if st == "resumable":
        return ["run", "--resume", str(folder), "--no-progress", "--arch", spec["arch"], *sets]
    args = ["run", spec["scene"], "--preset", spec["preset"], "--out", str(folder), "--no-progress", "--arch", spec["arch"]]
    return args + sets + (["--overwrite"] if st == "restart" else [])


def run_point(spec: dict) -> dict:
    """Run one point in a child process (on whichever Dask worker holds it): skip it if finished,
    resume it if it has a checkpoint; its stderr goes to ``sweep.log`` in its folder."""
    folder = Path(spec["folder"])
    _wait_for_lock(folder, LOCK_WAIT_S)
    if state_of(folder) == "finished":
        meta = json.loads((folder / "run.json").read_text())
        return {"status": "finished", "message": "finished before", "summary": meta.get("summary", {}),
                "wall_s": float(meta.get("wall_s", 0.0)), "ran": False}
    folder.parent.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    if spec.get("threads"):
        env["TMPS_THREADS"] = str(spec["threads"])
    if spec["arch"] == "cuda" and spec.get("gpu_per_worker"):
        env["CUDA_VISIBLE_DEVICES"] = str(_worker_index())  # local worker k runs on GPU k
    t0 = time.perf_counter()
    log = folder.parent / f".{folder.name}.log"
    with open(log, "w") as fh:
        done = subprocess.run([sys.executable, "-m", "tmps", *child_args(spec)], stdout=fh, stderr=subprocess.STDOUT,
                              env=env, cwd=spec.get("cwd"), preexec_fn=_die_with_parent)
    wall = time.perf_counter() - t0
    text = log.read_text(errors="replace")
    if folder.is_dir():
        os.replace(log, folder / "sweep.log")
    lines = [ln for ln in text.strip().splitlines() if ln.startswith("tmps:")] or text.strip().splitlines() or [""]
    if done.returncode != 0:
        return {"status": "failed", "message": f"exit {done.returncode}: {lines[-1]}", "summary": {}, "wall_s": wall,
                "ran": True}
    meta = json.loads((folder / "run.json").read_text())
    return {"status": "finished", "message": "", "summary": meta.get("summary", {}), "wall_s": wall, "ran": True}


#: how long a point's try waits for an earlier child of it (its worker lost) to checkpoint and exit
LOCK_WAIT_S = 120.0


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the worker that started it dies (Linux prctl
    PR_SET_PDEATHSIG; elsewhere nothing), so a lost worker's run checkpoints and stops instead of
    running on unseen beside the point's next try."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)  # 1: PR_SET_PDEATHSIG


def _wait_for_lock(folder: Path, limit_s: float) -> None:
    """Wait while ``folder``'s run lock names a live holder (at most ``limit_s``): a live process on
    this host, or any process on another host, which this one cannot check (:func:`tmps.io.lock.holder`);
    the child's own lock check then names it if it is still there."""
    end = time.monotonic() + limit_s
    while folder.is_dir() and lock.holder(folder) is not None and time.monotonic() < end:
        time.sleep(0.2)


def _worker_index() -> int:
    try:
        from dask.distributed import get_worker

        return int(get_worker().name)
    except (ImportError, ValueError, TypeError):
        return 0


# --------------------------------------------------------------------------- the cluster


def open_client(workers: int, scheduler: str | None = None, slurm: dict | None = None):
    """(client, cluster or None, threads per run or None): a Dask client of ``workers`` workers."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as err:
        raise TmpsError("tmps sweep needs Dask distributed: pip install 'dask[distributed]'") from err
    if scheduler:
        try:
            return Client(scheduler, timeout="30s"), None, None
        except OSError as err:
            raise TmpsError(f"--scheduler {scheduler}: no Dask scheduler answers there ({err})") from err
    if slurm is not None:
        cluster = slurm_cluster(slurm)
        cluster.scale(jobs=workers)
        return Client(cluster), cluster, None
    # threads, not processes: a worker only waits on its child run, which does the work
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=False, dashboard_address=None)
    return Client(cluster), cluster, max(1, (os.cpu_count() or 1) // workers)


def slurm_cluster(options: dict):
    """A ``dask_jobqueue.SLURMCluster`` whose jobs each hold one Dask worker of one thread, so a
    job runs one point at a time: ``cores`` (default 1) are the CPUs Slurm books for the job
    (``job_cpu``) and its run's ``TMPS_THREADS``. ``gres=gpu:1`` asks for one GPU a job (Slurm then
    sets the job's ``CUDA_VISIBLE_DEVICES``); other keys go to SLURMCluster as they are (queue,
    account, walltime, memory, ...)."""
    try:
        from dask_jobqueue import SLURMCluster
    except ImportError as err:
        raise TmpsError("--slurm needs dask-jobqueue: pip install -e '.[cluster]'") from err
    opts = {"memory": "4GB", **options}
    cpus = int(opts.pop("cores", 1))
    gres = opts.pop("gres", None)
    extra = list(opts.pop("job_extra_directives", [])) + ([f"--gres={gres}"] if gres else [])
    prologue = list(opts.pop("job_script_prologue", [])) + [f"export TMPS_THREADS={cpus}"]
    return SLURMCluster(cores=1, processes=1, job_cpu=cpus, job_extra_directives=extra,
                        job_script_prologue=prologue, **opts)


def slurm_options(items: list[str]) -> dict:
    """``["queue=gpu", "cores=8", "memory=32GB"]`` -> SLURMCluster keyword arguments (numbers parsed)."""
    out = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--slurm {item!r}: expected KEY=VALUE, e.g. queue=gpu cores=8 memory=32GB walltime=04:00:00")
        k, v = item.split("=", 1)
        out[k.strip()] = int(v) if v.strip().isdigit() else v.strip()
    return out


# --------------------------------------------------------------------------- the sweep


def sweep(sc, preset: str, axes: list[Axis], out, zipped: bool = False, sets: list[str] = (), workers: int = 1,
          scheduler: str | None = None, slurm: dict | None = None, arch: str = "cpu", progress: bool = True,
          log=print) -> dict:
    """Run every point of the grid not yet finished; returns sweep.json's contents."""
    out = Path(out).resolve()
    points = plan(sc, preset, axes, zipped, out, sets)
    out.mkdir(parents=True, exist_ok=True)
    record = {"scene": sc.name, "scene_file": str(sc.path), "preset": preset, "sets": list(sets),
              "grid": {a.key: list(a.values) for a in axes}, "zip": zipped, "arch": arch, "command": " ".join(sys.argv)}

    slots = [workers]  # the runs that can be under way at once: the cluster's worker threads, once known

    def save():
        left = sum(p.status in ("queued", "running") for p in points)
        for p in points:  # those left run in the order submitted: the first `slots` of them are under way
            if p.status in ("queued", "running"):
                p.status = "running" if sum(q.status == "running" for q in points) < min(slots[0], left) else "queued"
        record["points"] = [p.row() for p in points]
        record["counts"] = {s: sum(p.status == s for p in points) for s in ("finished", "failed", "running", "queued")}
        write_json(out / "sweep.json", record)

    client, cluster, threads = open_client(workers, scheduler, slurm)
    if scheduler:
        slots[0] = max(1, sum(client.nthreads().values()))
    try:
        from dask.distributed import as_completed

        futures = {}
        for p in points:
            spec = {"scene": str(sc.path), "preset": preset, "sets": list(sets) + p.sets, "folder": str(p.folder),
                    "arch": arch, "threads": threads, "cwd": str(Path.cwd()),
                    "gpu_per_worker": cluster is not None and slurm is None}  # local workers: one GPU each
            futures[client.submit(run_point, spec, key=f"tmps-sweep-{p.folder.name}", pure=False, retries=1)] = p
            p.status = "queued"
        save()
        bar = _bar(len(points), progress)
        for fut in as_completed(futures):
            p = futures[fut]
            try:
                res = fut.result()
            except Exception as err:  # the worker died twice, or the task could not run at all
                res = {"status": "failed", "message": f"{type(err).__name__}: {err}", "summary": {}, "wall_s": 0.0}
            p.status, p.message, p.summary, p.wall_s = res["status"], res["message"], res["summary"], res["wall_s"]
            save()
            if bar is not None:
                c = record["counts"]
                bar.set_postfix(done=c["finished"], failed=c["failed"], running=c["running"], queued=c["queued"])
                bar.update(1)
            if p.status == "failed":
                log(f"tmps sweep: point {p.folder.name} failed: {p.message}")
        if bar is not None:
            bar.close()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    write_text(out / "sweep.csv", table(points, axes))
    record["figures"] = figures(sc, points, axes, out)
    save()
    return record


def _bar(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="point", file=sys.stderr, mininterval=1.0, disable=None)


def flatten(d: dict, prefix: str = "") -> dict:
    """Numbers and booleans of a nested summary as ``a.b.c`` keys (strings and lists left out)."""
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        elif isinstance(v, bool):
            out[key] = int(v)
        elif isinstance(v, (int, float)) and v is not None:
            out[key] = v
    return out


def table(points: list[Point], axes: list[Axis]) -> str:
    flat = [flatten(p.summary) for p in points]
    cols = sorted(set().union(*flat)) if flat else []
    head = ["folder", "status"] + [a.key for a in axes] + ["wall_s"] + cols
    lines = [",".join(head)]
    for p, f in zip(points, flat):
        row = [p.folder.name, p.status] + [str(p.values[a.key]) for a in axes] + [f"{p.wall_s:.1f}"]
        row += [repr(f[c]) if c in f else "" for c in cols]
        lines.append(",".join(_csv(v) for v in row))
    return "\n".join(lines) + "\n"


def _csv(v: str) -> str:
    return f'"{v}"' if ("," in v or '"' in v) else v


def figures(sc, points: list[Point], axes: list[Axis], out: Path) -> list[str]:
    """``sweep_KEY.png`` for each swept key with numeric values: one panel per group of the scene's
    ``SWEEP`` (``{panel title: [summary keys]}``; without it, the summary's first six numbers),
    one line per combination of the other keys' values."""
    done = [p for p in points if p.status == "finished"]
    if not done:
        return []
    groups = getattr(sc.module, "SWEEP", None)
    if not groups:
        keys = [k for k in flatten(done[0].summary)][:6]
        groups = {k: [k] for k in keys}
    from tmps.io.figures import figure, save_figure

    written = []
    for a in axes:
        try:
            xs = {p.values[a.key]: float(p.values[a.key]) for p in done}
        except ValueError:
            continue  # a key of words (a choice): a table, not a plot
        others = [b.key for b in axes if b.key != a.key]
        fig = figure(figsize=(6.4, 2.4 * len(groups)))
        panels = fig.subplots(len(groups), 1, sharex=True, squeeze=False)[:, 0]
        for ax, (title, keys) in zip(panels, groups.items()):
            for key in keys:
                lines = {}
                for p in done:
                    val = flatten(p.summary).get(key)
                    if val is not None:
                        tag = tuple(p.values[o] for o in others)
                        lines.setdefault(tag, []).append((xs[p.values[a.key]], val))
                for tag, pts in sorted(lines.items()):
                    pts.sort()
                    label = key.split(".", 1)[-1] if len(keys) > 1 else ""
                    label += (" " if label else "") + ", ".join(f"{o.split('.')[-1]}={v}" for o, v in zip(others, tag))
                    ax.plot([x for x, _ in pts], [y for _, y in pts], "o-", label=label or None)
            ax.set_ylabel(title, fontsize=8)
            ax.grid(alpha=0.3)
            if any(line.get_label() and not line.get_label().startswith("_") for line in ax.get_lines()):
                ax.legend(fontsize=7)
        panels[-1].set_xlabel(a.key)
        name = f"sweep_{a.key.split('.')[-1]}.png"
        save_figure(fig, out / name)
        written.append(name)
    return written


def dry_run(points: list[Point]) -> str:
    """The points, their folders, state and cost, as the table ``tmps sweep --dry-run`` prints."""
    lines = [f"{'folder':40s} {'state':10s} {'particles':>10s} {'steps>=':>8s} {'cost (particle-steps)':>22s}"]
    total = 0
    for p in points:
        cost = p.particles * p.steps
        total += cost if state_of(p.folder) != "finished" else 0
        lines.append(f"{p.folder.name:40s} {state_of(p.folder):10s} {p.particles:10d} {p.steps:8d} {cost:22.3g}")
    lines.append(f"{len(points)} points under {points[0].folder.parent if points else '-'}; "
                 f"{total:.3g} particle-steps still to run (at dt_max: a lower bound)")
    return "\n".join(lines)
