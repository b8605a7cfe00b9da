"""Lattice builders for scenes: fluid blocks and walled tanks (numpy, metres).

Particles sit on the cubic lattice of spacing d at (k + 1/2) d from the
tank's inner faces. Walls are ``wall_layers`` layers of wall particles (in
the pressure solve) backed by ``dummy_layers`` layers of dummies (number
density only); with re = 2.1 d, one wall and two dummy layers give a fluid
particle on the wall its full lattice of neighbours.
"""

from __future__ import annotations

import numpy as np

from .state import Kind


def lattice(lo, hi, d: float) -> np.ndarray:
    """Points (k + 1/2) d inside the box [lo, hi] (sizes rounded to whole spacings)."""
    lo = np.asarray(lo, float)
    counts = np.maximum(0, np.round((np.asarray(hi, float) - lo) / d).astype(int))
    axes = [lo[a] + (np.arange(counts[a]) + 0.5) * d for a in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def tank(size, d: float, wall_layers: int = 1, dummy_layers: int = 2, open_top: bool = True):
    """Walls of the box [0, size]: (x, kind, normal). Normals point into the tank."""
    size = np.asarray(size, float)
    layers = wall_layers + dummy_layers
    lo = -layers * d * np.ones(3)
    hi = size + layers * d
    if open_top:
        hi[2] = size[2]
    x = lattice(lo, hi, d)
    below = np.maximum(0.0, -x)               # how far outside the low faces
    above = np.maximum(0.0, x - size)         # how far outside the high faces
    depth = np.maximum(below, above).max(axis=1)
    keep = depth > 0
    x, below, above, depth = x[keep], below[keep], above[keep], depth[keep]
    layer = np.floor(depth / d + 1e-9).astype(int)   # 0 for the first layer outside
    kind = np.where(layer < wall_layers, Kind.WALL, Kind.DUMMY).astype(np.int32)
    normal = (below > 0).astype(float) - (above > 0).astype(float)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return x, kind, normal


def assemble(*parts):
    """Concatenate (x, kind, normal) triples."""
    xs, ks, ns = zip(*parts)
    return np.concatenate(xs), np.concatenate(ks), np.concatenate(ns)


def fluid_block(lo, hi, d: float):
    x = lattice(lo, hi, d)
    return x, np.full(len(x), Kind.FLUID, np.int32), np.zeros_like(x)


def carve(x, kind, normal, solid_points, radius: float):
    """Remove the fluid particles closer than ``radius`` to any of ``solid_points`` (gravel placement)."""
    solid_points = np.asarray(solid_points, float).reshape(-1, 3)
    drop = np.zeros(len(x), bool)
    fluid = np.nonzero(kind == Kind.FLUID)[0]
    for start in range(0, len(solid_points), 64):
        s = solid_points[start:start + 64]
        dist2 = ((x[fluid, None, :] - s[None, :, :]) ** 2).sum(-1)
        drop[fluid[(dist2 < radius * radius).any(axis=1)]] = True
    keep = ~drop
    return x[keep], kind[keep], normal[keep]
