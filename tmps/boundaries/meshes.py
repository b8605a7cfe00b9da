"""Watertight triangle meshes for scenes: loading, the inside test and the nearest surface point.

Used for gravel shapes (:func:`tmps.solids.gravel.mesh_offsets`) and for walls made from a mesh
(:func:`tmps.boundaries.geometry.mesh_wall`). All numpy, in chunks of points, so a user's mesh of
a few thousand triangles against some ten thousand lattice points takes a second or two.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from tmps.errors import ConfigError

#: points handled at once (each chunk holds points x triangles x 3 floats a few times)
CHUNK = 256


def load_triangles(path_or_mesh, scale: float = 1.0, what: str = "mesh") -> np.ndarray:
    """The (m, 3, 3) triangles of a watertight mesh (a trimesh.Trimesh or a file trimesh reads),
    coordinates times ``scale``; a missing file or an open surface is refused naming ``what``."""
    import trimesh  # the mesh reader; imported here so that scenes without meshes never load it

    mesh, name = path_or_mesh, "mesh"
    if not isinstance(mesh, trimesh.Trimesh):
        name = str(path_or_mesh)
        if not Path(name).is_file():
            raise ConfigError(f"{what} {name}: no such file")
        mesh = trimesh.load(name, force="mesh")
    if not mesh.is_watertight:
        raise ConfigError(f"{what} {name}: not watertight ({len(mesh.faces)} faces, open edges); "
                          "a solid needs a closed surface")
    return np.asarray(mesh.triangles, float) * scale


def winding_number(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Generalized winding number of a closed triangle mesh at each point (1 inside, 0 outside):
    the sum over triangles of the signed solid angle (Van Oosterom & Strackee 1983) over 4 pi."""
    points = np.asarray(points, float).reshape(-1, 3)
    out = np.zeros(len(points))
    for start in range(0, len(points), CHUNK):
        p = points[start:start + CHUNK, None, None, :]
        a, b, c = (triangles[None, :, k, :] - p[:, :, 0, :] for k in range(3))
        la, lb, lc = (np.linalg.norm(v, axis=-1) for v in (a, b, c))
        det = np.einsum("ptk,ptk->pt", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("ptk,ptk->pt", a, b) * lc + np.einsum("ptk,ptk->pt", b, c) * la
               + np.einsum("ptk,ptk->pt", c, a) * lb)
        out[start:start + CHUNK] = 2.0 * np.arctan2(det, den).sum(axis=1) / (4 * math.pi)
    return out


def _closest_on_triangles(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Closest point of every triangle to every point: (points, triangles, 3). The Voronoi-region
    test of Ericson (Real-Time Collision Detection, 5.1.5), vectorised."""
    a, b, c = (tri[None, :, k, :] for k in range(3))
    p = p[:, None, :]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    bp = p - b
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    cp = p - c
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    tiny = 1e-300
    denom = va + vb + vc
    v = vb / np.where(np.abs(denom) > tiny, denom, tiny)
    w = vc / np.where(np.abs(denom) > tiny, denom, tiny)
    out = a + ab * v[..., None] + ac * w[..., None]                       # inside the face
    # the edges, then the vertices, each overriding where its region holds
    t_bc = (d4 - d3) / np.where(np.abs((d4 - d3) + (d5 - d6)) > tiny, (d4 - d3) + (d5 - d6), tiny)
    out = np.where(((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0))[..., None], b + (c - b) * t_bc[..., None], out)
    t_ac = d2 / np.where(np.abs(d2 - d6) > tiny, d2 - d6, tiny)
    out = np.where(((vb <= 0) & (d2 >= 0) & (d6 <= 0))[..., None], a + ac * t_ac[..., None], out)
    t_ab = d1 / np.where(np.abs(d1 - d3) > tiny, d1 - d3, tiny)
    out = np.where(((vc <= 0) & (d1 >= 0) & (d3 <= 0))[..., None], a + ab * t_ab[..., None], out)
    out = np.where(((d6 >= 0) & (d5 <= d6))[..., None], np.broadcast_to(c, out.shape), out)
    out = np.where(((d3 >= 0) & (d4 <= d3))[..., None], np.broadcast_to(b, out.shape), out)
    out = np.where(((d1 <= 0) & (d2 <= 0))[..., None], np.broadcast_to(a, out.shape), out)
    return out


def nearest_surface(points: np.ndarray, triangles: np.ndarray, tie: float = 1e-9) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(the nearest surface point, its distance, the unit direction to it) of each point. Where
    several triangles are nearest within ``tie`` (times the distance; an edge or a corner of the
    surface), the direction points to the mean of their distinct nearest points: the bisector of
    the faces met there. Where those cancel (a point midway between two opposite faces), it is the
    direction to the first nearest one."""
    points = np.asarray(points, float).reshape(-1, 3)
    near = np.zeros_like(points)
    dist = np.zeros(len(points))
    toward = np.zeros_like(points)
    for start in range(0, len(points), CHUNK):
        p = points[start:start + CHUNK]
        rows = np.arange(len(p))
        c = _closest_on_triangles(p, triangles)
        d2 = ((c - p[:, None, :]) ** 2).sum(-1)
        k = np.argmin(d2, axis=1)
        best = d2[rows, k]
        tied = d2 <= best[:, None] * (1 + tie) ** 2
        # the tied triangles' nearest points, each distinct point once (two triangles of one face
        # can share a nearest point on their common edge)
        m = int(tied.sum(1).max())
        idx = np.argsort(~tied, axis=1, kind="stable")[:, :m]
        valid = np.take_along_axis(tied, idx, axis=1)
        cand = c[rows[:, None], idx]
        same = (np.linalg.norm(cand[:, :, None, :] - cand[:, None, :, :], axis=-1)
                <= tie * np.sqrt(best)[:, None, None] + 1e-300) & valid[:, None, :]
        weight = valid / np.maximum(same.sum(2), 1)
        mean = (cand * weight[..., None]).sum(1) / weight.sum(1)[:, None]
        first = c[rows, k] - p
        to_mean = mean - p
        flat = np.linalg.norm(to_mean, axis=1) < 0.5 * np.sqrt(best)
        to_mean[flat] = first[flat]
        near[start:start + CHUNK] = c[rows, k]
        dist[start:start + CHUNK] = np.sqrt(best)
        toward[start:start + CHUNK] = to_mean / np.maximum(np.linalg.norm(to_mean, axis=1), 1e-300)[:, None]
    return near, dist, toward
