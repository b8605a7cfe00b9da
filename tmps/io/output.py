"""The output folder of a run.

::

    run.json              resolved config, derived values, versions, arch, status, summary
    particles/NNNNNN.vtu  live particles (meshio), point data picked by name
    particles.pvd         the series, so ParaView opens the run in one click
    bodies/NNNNNN.csv     the gravel at each particle file: id, class, centre, velocity,
                          angular velocity, quaternion (only when the scene has gravel)
    bed/NNNNNN.npz        the erodible bed at each particle file (only when the scene has one):
                          slot positions, normals, wear in total and per gravel class, impacts,
                          impulse and impact count per class, lattice coordinates uv, time t
    bed/NNNNNN.ply|.vtu   its triangle mesh (PLY coloured by wear, VTU with the wear as point data;
                          the formats of output.bed_meshes, STL and OBJ too if asked)
    bed/final.*           the bed at the end: npz, ply, stl, obj, vtu
    series.csv            the scene's measurements against time

The gravel and bed files are written at every frame time, with or without the particle file
(``output.vtu = false`` leaves out only ``particles/``: the bed's history, which Fig. 5's
cross-section over time is drawn from, is a small fraction of a frame's bytes).

Every file is written atomically (see :mod:`tmps.io.atomic`).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import meshio
import numpy as np

from tmps.bed import mesh as bedmesh
from tmps.bed.abrasion import CLASS_NAMES
from tmps.io.atomic import atomic_path, write_json, write_text

#: point arrays written to the VTU files, by name (see Particles.to_numpy)
VTU_FIELDS = {"kind": "kind", "id": "id", "body": "body", "velocity": "v", "pressure": "p",
              "number_density": "nd"}
BODY_COLUMNS = ("id", "class", "cx", "cy", "cz", "vx", "vy", "vz", "wx", "wy", "wz", "qw", "qx", "qy", "qz",
                "impacts")


class OutputDir:
    def __init__(self, root):
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        (self.root / "particles").mkdir(exist_ok=True)
        self.frames: list[tuple[float, str]] = []
        self.rows: list[dict] = []

    # ------------------------------------------------------------------ particles
    def write_frame(self, particles, t: float, bodies=None, bed=None, bed_meshes=("ply", "vtu"),
                    particle_file: bool = True) -> Path | None:
        """Frame ``k`` (the next): ``bodies/k.csv`` and ``bed/k.*`` where the scene has them, and
        ``particles/k.vtu`` unless ``particle_file`` is off (the frame then has no name, and the
        ``.pvd`` does not list it). Returns the particle file's path, or None."""
        k = len(self.frames)
        if bodies is not None and bodies.active:
            self.write_bodies(bodies, k)
        if bed is not None:
            self.write_bed(bed, t, f"{k:06d}", bed_meshes)
        if not particle_file:
            self.frames.append((t, ""))
            return None
        name = f"particles/{k:06d}.vtu"
        arrays = particles.to_numpy(("x",) + tuple(VTU_FIELDS.values()))
        x = arrays["x"]
        point_data = {}
        for out_name, src in VTU_FIELDS.items():
            a = arrays[src]
            point_data[out_name] = a.astype(np.int32) if a.dtype.kind in "iu" else a.astype(np.float32)
        cells = [("vertex", np.arange(len(x), dtype=np.int64).reshape(-1, 1))]
        mesh = meshio.Mesh(points=x.astype(np.float64), cells=cells, point_data=point_data)
        path = self.root / name
        with atomic_path(path) as tmp:
            meshio.write(tmp, mesh, file_format="vtu")
        self.frames.append((t, name))
        self._write_pvd()
        return path

    def write_bodies(self, bodies, k: int) -> Path:
        tab = bodies.table()
        cols = [tab["id"][:, None], tab["cls"][:, None], tab["c"], tab["v"], tab["w"], tab["q"],
                tab["impacts"][:, None]]
        data = np.concatenate([np.asarray(c, float) for c in cols], axis=1)
        lines = [",".join(BODY_COLUMNS)]
        for row in data:
            lines.append(",".join([str(int(row[0])), str(int(row[1]))] + [f"{v:.9g}" for v in row[2:-1]]
                                  + [str(int(row[-1]))]))
        (self.root / "bodies").mkdir(exist_ok=True)
        path = self.root / f"bodies/{k:06d}.csv"
        write_text(path, "\n".join(lines) + "\n")
        return path

    def write_bed(self, bed, t: float, stem: str, formats=bedmesh.FORMATS) -> Path:
        """``bed/<stem>.npz`` (the state) and its meshes in ``formats``."""
        state = bed.to_numpy()
        path = self.root / f"bed/{stem}.npz"
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, t=np.float64(t), class_names=np.array(CLASS_NAMES), **state)
        bedmesh.write(self.root / "bed" / stem, state, CLASS_NAMES, formats)
        return path

    def _write_pvd(self) -> None:
        lines = ['<?xml version="1.0"?>',
                 '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
                 "  <Collection>"]
        for t, name in filter(lambda f: f[1], self.frames):
            lines.append(f'    <DataSet timestep="{t:.9g}" group="" part="0" file="{name}"/>')
        lines += ["  </Collection>", "</VTKFile>", ""]
        write_text(self.root / "particles.pvd", "\n".join(lines))

    def rewind(self, frames, t: float) -> None:
        """Back to a checkpoint: keep ``frames`` and the series rows up to ``t``, drop the rest."""
        self.frames = [(float(ft), str(name)) for ft, name in frames]
        for stale in self.root.rglob(".*.tmp*"):  # temporary files of writes a crash cut short
            stale.unlink()
        keep = {name for _, name in self.frames}
        for f in (self.root / "particles").glob("*.vtu"):
            if f"particles/{f.name}" not in keep:
                f.unlink()
        kept = {f"{k:06d}" for k in range(len(self.frames))}  # frame k's gravel and bed files
        for f in [*(self.root / "bodies").glob("*.csv"), *(self.root / "bed").glob("*.*")]:
            if f.name.split(".")[0] not in kept:  # bed/final.* too: the run is not finished
                f.unlink()
        self._write_pvd()
        path = self.root / "series.csv"
        rows = []
        if path.exists():
            with open(path) as fh:
                for r in csv.DictReader(fh):
                    if float(r["t"]) <= t:
                        rows.append({k: _parse(v) for k, v in r.items()})
        self.rows = rows
        self.flush_series()

    # ------------------------------------------------------------------ series
    def add_row(self, row: dict) -> None:
        self.rows.append(row)

    def flush_series(self) -> None:
        if not self.rows:
            return
        buf = io.StringIO()
        fields = list(self.rows[0])
        w = csv.DictWriter(buf, fieldnames=fields)
        w.writeheader()
        for r in self.rows:
            w.writerow({k: (f"{v:.9g}" if isinstance(v, float) else v) for k, v in r.items()})
        write_text(self.root / "series.csv", buf.getvalue())

    def write_run_json(self, info: dict) -> None:
        write_json(self.root / "run.json", info)


def _parse(v: str):
    try:
        return int(v)
    except ValueError:
        return float(v)


def read_series(path) -> dict[str, np.ndarray]:
    """series.csv as columns of floats."""
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return {}
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
