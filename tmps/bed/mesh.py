"""The eroded bed as a triangle mesh: faces from the slots' lattice coordinates, files by format.

The bed's surface particles ("slots", :mod:`tmps.bed.abrasion`) sit on a lattice
of the bed surface with integer coordinates ``uv``; every lattice square
whose four corners are slots gives two triangles (split along the diagonal
of the square, the same way everywhere), so the mesh is the bed's height
field at the slots' current positions. Vertex data: the total wear depth and
the wear by gravel class. Writers:

- ``.ply`` (trimesh): vertex colours by wear depth (viridis, 0 .. the
  largest wear of the file), plus the wear as a vertex property;
- ``.stl`` / ``.obj`` (trimesh): the geometry for CAD and other tools;
- ``.vtu`` (meshio): wear and per-class wear as point data, for ParaView.

Every file is written atomically.
"""

from __future__ import annotations

import numpy as np

from tmps.config import BED_MESH_FORMATS
from tmps.io.atomic import atomic_path

FORMATS = BED_MESH_FORMATS


def faces(uv: np.ndarray) -> np.ndarray:
    """Triangles (vertex indices, counter-clockwise seen from +u x +v) of the lattice ``uv``."""
    uv = np.asarray(uv, np.int64).reshape(-1, 2)
    if len(uv) == 0:
        return np.zeros((0, 3), np.int64)
    lo = uv.min(axis=0)
    size = uv.max(axis=0) - lo + 2
    index = np.full(tuple(size), -1, np.int64)
    index[uv[:, 0] - lo[0], uv[:, 1] - lo[1]] = np.arange(len(uv))
    a = index[:-1, :-1]  # (u, v)
    b = index[1:, :-1]   # (u+1, v)
    c = index[1:, 1:]    # (u+1, v+1)
    e = index[:-1, 1:]   # (u, v+1)
    full = (a >= 0) & (b >= 0) & (c >= 0) & (e >= 0)
    a, b, c, e = a[full], b[full], c[full], e[full]
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, e], 1)])


def oriented_faces(uv: np.ndarray, x: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """:func:`faces`, wound so the triangles face along the bed's (initial) normals."""
    f = faces(uv)
    if len(f) == 0:
        return f
    fn = np.cross(x[f[:, 1]] - x[f[:, 0]], x[f[:, 2]] - x[f[:, 0]])
    if np.sum(fn * normal[f].mean(axis=1)) < 0:
        f = f[:, [0, 2, 1]]
    return f


def quality(x: np.ndarray, f: np.ndarray, normal0: np.ndarray) -> dict:
    """Mesh health: ``flipped`` triangles (facing against the initial normal of their corners) and
    ``degenerate`` ones (area below 1e-6 of the mean), the smallest area ratio."""
    fn = np.cross(x[f[:, 1]] - x[f[:, 0]], x[f[:, 2]] - x[f[:, 0]])
    area = 0.5 * np.linalg.norm(fn, axis=1)
    facing = np.sum(fn * normal0[f].mean(axis=1), axis=1)
    mean = area.mean() if len(area) else 0.0
    return {"triangles": len(f), "flipped": int(np.sum(facing <= 0)), "degenerate": int(np.sum(area < 1e-6 * mean)),
            "min_area_ratio": float(area.min() / mean) if len(area) else 1.0}


def wear_colours(wear: np.ndarray, top: float | None = None) -> np.ndarray:
    """RGBA uint8 per vertex: viridis from 0 to ``top`` (default the largest wear)."""
    from matplotlib import colormaps

    top = float(np.max(wear)) if top is None else float(top)
    s = np.clip(np.asarray(wear) / top, 0.0, 1.0) if top > 0 else np.zeros(len(wear))
    return (colormaps["viridis"](s) * 255).round().astype(np.uint8)


def write(stem, bed: dict, class_names, formats=FORMATS) -> list:
    """Write the bed state ``bed`` (:meth:`tmps.bed.abrasion.Bed.to_numpy`) as ``stem.<format>`` files."""
    import meshio
    import trimesh

    from pathlib import Path

    stem = Path(stem)
    x, wear = np.asarray(bed["x"], float), np.asarray(bed["wear"], float)
    f = oriented_faces(bed["uv"], np.asarray(bed["x0"], float), np.asarray(bed["n0"], float))
    paths = []
    for fmt in formats:
        if fmt not in FORMATS:
            raise ValueError(f"bed mesh format {fmt!r}: allowed {', '.join(FORMATS)}")
        path = stem.with_name(f"{stem.name}.{fmt}")
        with atomic_path(path, keep_extension=True) as tmp:
            if fmt == "vtu":
                data = {"wear": wear, "impacts": np.asarray(bed["impacts"], np.int32)}
                for k, name in enumerate(class_names):
                    data[f"wear_class_{name}"] = np.asarray(bed["wear_class"])[:, k]
                meshio.write(tmp, meshio.Mesh(x, [("triangle", f)], point_data=data), file_format="vtu")
            else:
                mesh = trimesh.Trimesh(vertices=x, faces=f, process=False)
                if fmt == "ply":
                    mesh.visual.vertex_colors = wear_colours(wear)
                    mesh.vertex_attributes["wear"] = wear
                mesh.export(tmp, file_type=fmt)
        paths.append(path)
    return paths
