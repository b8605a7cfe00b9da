"""Checkpoints: the complete state of a run, written atomically, the last K kept.

A checkpoint ``checkpoints/ckpt_SSSSSSSSS.npz`` (S = step) holds every live
particle array (position, velocity, pressure, eddy viscosity, id, kind, normal, body, rest
offset) in the order the simulation holds them, every body array (state,
properties, impact log), the bed's wear state when the scene has one, the clock (t, step, and the dt chosen for
the next step), the output bookkeeping (frames written, next frame and
series times), the neighbour list's build positions (``x_built``: the
Verlet list is rebuilt from them, so it holds the rows it had) and the resolved config it was made with. Restoring it and
stepping on reproduces the uninterrupted run bit for bit on the CPU (every
sum there adds in a fixed order; the restart test asks the same bits), and
up to the round-off of atomic sums on CUDA.

Each checkpoint carries the tmps version and the scene it was written by and
a SHA-256 of its arrays; :func:`newest_valid` falls back from a truncated or
altered newest one to the one before, naming what it skipped and why.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path

import numpy as np

from tmps import __version__
from tmps.errors import TmpsError
from tmps.io.atomic import atomic_path

ARRAYS = ("x", "v", "p", "nu_t", "id", "kind", "normal", "body", "offset")


def folder(run_dir) -> Path:
    return Path(run_dir) / "checkpoints"


def digest(arrays: dict) -> str:
    """SHA-256 over the arrays by sorted name: name, dtype, shape and bytes of each."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save(run_dir, sim, bookkeeping: dict, keep: int, scene: str = "") -> Path:
    """Write the state of ``sim`` plus the runner's ``bookkeeping``; prune to the newest ``keep``."""
    d = folder(run_dir)
    d.mkdir(parents=True, exist_ok=True)
    arrays = sim.particles.to_numpy(ARRAYS + ("x_built",))
    bodies = {f"bodies_{k}": v for k, v in sim.bodies.to_numpy().items()}
    if sim.bed is not None:
        bodies.update({f"bed_{k}": v for k, v in sim.bed.to_numpy().items()})
    if sim.saltation is not None:
        bodies.update({f"salt_{k}": v for k, v in sim.saltation.to_numpy().items()})
    meta = {"t": sim.t, "step": sim.step, "dt": sim.dt, "last": sim.last, "n": sim.particles.n,
            "list_current": sim.neighbors.version == sim.particles.version,
            "list_skip_idle": sim.neighbors.skip_idle,
            "next_id": sim.next_id, "bodies": {"used": sim.bodies.used, "next_id": sim.bodies.next_id},
            "config": sim.cfg.to_dict(), **sim.run_state(), **bookkeeping,
            "tmps_version": __version__, "scene": scene, "sha256": digest({**arrays, **bodies})}
    path = d / f"ckpt_{sim.step:09d}.npz"
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, meta=np.frombuffer(json.dumps(meta, default=float).encode(), dtype=np.uint8), **arrays,
                     **bodies)
    for old in sorted(d.glob("ckpt_*.npz"))[:-keep]:
        old.unlink()
    return path


def latest(run_dir) -> Path | None:
    files = sorted(folder(run_dir).glob("ckpt_*.npz"))
    return files[-1] if files else None


def load(path) -> dict:
    """``{"meta": {...}, "x": ..., ...}`` from a checkpoint file; a checkpoint whose arrays do not
    match its SHA-256 raises :class:`TmpsError` (one written before the digest loads unchecked)."""
    with np.load(path) as z:
        stored = {k: z[k] for k in z.files if k != "meta"}
        meta = json.loads(bytes(z["meta"]).decode())
        if "sha256" in meta and digest(stored) != meta["sha256"]:
            raise TmpsError("its arrays do not match its SHA-256")
        out = {k: z[k] for k in ARRAYS if k in z.files}  # one written before nu_t: restored as 0
        out["x_built"] = z["x_built"] if "x_built" in z.files else None
        out["bodies"] = {k[len("bodies_"):]: z[k] for k in z.files if k.startswith("bodies_")}
        out["bed"] = {k[len("bed_"):]: z[k] for k in z.files if k.startswith("bed_")}
        out["saltation"] = {k[len("salt_"):]: z[k] for k in z.files if k.startswith("salt_")}
        out["meta"] = meta
    return out


def newest_valid(run_dir, warn=None) -> tuple[Path, dict]:
    """The newest checkpoint that loads and matches its digest, and its contents; each one skipped
    is reported to ``warn`` with the reason. None valid (or none at all): :class:`TmpsError`."""
    files = sorted(folder(run_dir).glob("ckpt_*.npz"))
    if not files:
        raise TmpsError(f"--resume {run_dir}: no checkpoint in {folder(run_dir)}")
    bad = []
    for path in reversed(files):
        try:
            if not zipfile.is_zipfile(path):
                raise TmpsError("not a zip archive: truncated or overwritten")
            return path, load(path)
        except Exception as exc:  # a truncated zip, a bad member, a digest mismatch, unreadable JSON
            why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            bad.append(f"{path.name}: {why}")
            if warn is not None:
                warn(f"checkpoint {path.name} is unusable ({why}); trying the one before")
    raise TmpsError(f"--resume {run_dir}: no valid checkpoint ({'; '.join(bad)}); the run must start again")
