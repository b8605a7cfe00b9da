"""Read a run's output folder: run.json, the frames the .pvd lists, their particles."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import meshio
import numpy as np

from tmps.errors import TmpsError


class RenderError(TmpsError):
    """The folder is not a (complete enough) tmps output folder."""


@dataclass
class Frame:
    index: int
    t: float
    path: Path

    def read(self) -> dict:
        """The frame's particles by name; with the run's bed file of this frame (``bed/NNNNNN.npz``),
        ``wear``: each particle's bed wear depth (m), NaN for particles not on the bed surface."""
        m = meshio.read(self.path)
        out = {"x": np.asarray(m.points, dtype=np.float64), "kind": np.asarray(m.point_data["kind"]).astype(int),
               **{k: np.asarray(v) for k, v in m.point_data.items() if k != "kind"}}
        bed = self.path.parent.parent / "bed" / f"{self.path.stem}.npz"
        if bed.is_file() and "id" in out:
            out["wear"], out["bed_x0"] = bed_wear(bed, out["id"])
        return out


def bed_wear(path, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Wear depth and initial position per particle id from a bed file (NaN off the bed surface)."""
    with np.load(path) as z:
        sid, wear, x0 = z["surface_id"], z["wear"], z["x0"]
    ids = np.asarray(ids, np.int64)
    out = np.full(len(ids), np.nan)
    pos = np.full((len(ids), 3), np.nan)
    if len(sid):
        lookup = np.full(max(int(sid.max()), int(ids.max(initial=0))) + 1, -1, np.int64)
        lookup[sid] = np.arange(len(sid))
        k = lookup[np.clip(ids, 0, len(lookup) - 1)]
        on = (k >= 0) & (ids < len(lookup))
        out[on] = wear[k[on]]
        pos[on] = x0[k[on]]
    return out, pos


class RunFolder:
    def __init__(self, root):
        self.root = Path(root)
        if not self.root.is_dir():
            raise RenderError(f"{self.root}: no such folder")
        meta = self.root / "run.json"
        if not meta.is_file():
            raise RenderError(f"{self.root}: not a tmps output folder (no run.json)")
        self.meta = json.loads(meta.read_text())
        pvd = self.root / "particles.pvd"
        if not pvd.is_file():
            raise RenderError(f"{self.root}: no particle frames yet (no particles.pvd; output.vtu off, "
                              "or the run has not written its first frame)")
        self.frames = []
        for k, (t, name) in enumerate(re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', pvd.read_text())):
            path = self.root / name
            if path.is_file():  # the .pvd lists a frame only after its file was renamed into place
                self.frames.append(Frame(k, float(t), path))
        if not self.frames:
            raise RenderError(f"{self.root}: particles.pvd lists no complete frame")
        self.spacing = float(self.meta["config"]["numerics"]["spacing"])

    def wear_scale(self) -> float:
        """Largest wear depth of the run's newest bed file (0 without a bed): the colour scale of every frame."""
        files = sorted((self.root / "bed").glob("[0-9]*.npz"))
        if not files:
            return 0.0
        with np.load(files[-1]) as z:
            return float(z["wear"].max(initial=0.0))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Box the views frame: the scene's camera box if it gave one, else all particles of frame 0."""
        box = self.meta.get("render", {}).get("box")
        if box is not None:
            return np.asarray(box[0], float), np.asarray(box[1], float)
        x = self.frames[0].read()["x"]
        return x.min(axis=0), x.max(axis=0)
