"""Lattice builders for scenes: fluid blocks, walled tanks, channels, box obstacles and walls
made from meshes (numpy, metres).

Particles sit on the cubic lattice of spacing d at (k + 1/2) d from the
tank's inner faces. Walls are ``wall_layers`` layers of wall particles (in
the pressure solve) backed by ``dummy_layers`` layers of dummies (number
density only); with re = 2.1 d, one wall and two dummy layers give a fluid
particle on the wall its full lattice of neighbours.
"""

from __future__ import annotations

import numpy as np

from tmps.boundaries.checks import check_memory
from tmps.boundaries.meshes import load_triangles, nearest_surface, winding_number
from tmps.errors import ConfigError
from tmps.state import Kind


def lattice(lo, hi, d: float) -> np.ndarray:
    """Points (k + 1/2) d inside the box [lo, hi] (sizes rounded to whole spacings)."""
    lo = np.asarray(lo, float)
    counts = np.maximum(0, np.round((np.asarray(hi, float) - lo) / d).astype(int))
    check_memory(float(np.prod(counts.astype(float))), d)  # before numpy allocates them
    axes = [lo[a] + (np.arange(counts[a]) + 0.5) * d for a in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def tank(size, d: float, wall_layers: int = 1, dummy_layers: int = 2, open_top: bool = True):
    """Walls of the box [0, size]: (x, kind, normal). Normals point into the tank. Each walled side
    must be a whole number of spacings (the particles sit at (m + 1/2) d; at 80.5 spacings the far
    wall would be built of dummy layers only): a fraction is refused, naming the two sizes that fit."""
    size = np.asarray(size, float)
    for a in range(2 if open_top else 3):
        n = size[a] / d
        if abs(n - round(n)) > 1e-6:
            lo_, hi_ = np.floor(n) * d, np.ceil(n) * d
            raise ConfigError(f"geometry.tank: side {'xyz'[a]} = {size[a]:g} m is {n:.4g} spacings of {d:g} m; "
                              f"a walled side must be a whole number of spacings ({lo_:.6g} or {hi_:.6g} m)")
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


def section_depth(y, width: float, dip: float, dip_width: float) -> np.ndarray:
    """Depth of the channel's concave centre below the bed plane at spanwise ``y`` (0 .. width):
    a parabola ``dip (1 - (2 (y - width/2) / dip_width)^2)`` over the central ``dip_width``, 0 outside."""
    s = 2.0 * (np.asarray(y, float) - 0.5 * width) / dip_width if dip_width > 0 else np.full(np.shape(y), 2.0)
    return np.where(np.abs(s) < 1.0, dip * (1.0 - s * s), 0.0)


def channel_bed(x_range, width: float, d: float, dip: float = 0.0, dip_width: float = 0.0,
                wall_layers: int = 1, dummy_layers: int = 2):
    """The bed of a straight channel in its own frame (x streamwise, y spanwise 0 .. width, z normal
    to the bed plane; the face of the flat part at z = 0), built column by column.

    The surface particles sit on a regular (x, y) lattice of spacing d, d/2 below the bed face
    z_b(y) = -section_depth(y); each one's column continues along its normal n0 = (0, z_b', 1)/|.|
    with ``wall_layers + dummy_layers - 1`` more particles spaced d. Returns (x, kind, normal,
    surface mask, bed uv): the uv are the surface particles' lattice indices (for the bed mesh).
    """
    nx = int(round((x_range[1] - x_range[0]) / d))
    ny = int(round(width / d))
    xs = x_range[0] + (np.arange(nx) + 0.5) * d
    ys = (np.arange(ny) + 0.5) * d
    zb = -section_depth(ys, width, dip, dip_width)
    h = 1e-6 * d
    slope = -(section_depth(ys + h, width, dip, dip_width) - section_depth(ys - h, width, dip, dip_width)) / (2 * h)
    n_y = np.stack([np.zeros(ny), -slope, np.ones(ny)], 1)
    n_y /= np.linalg.norm(n_y, axis=1, keepdims=True)
    face = np.stack([np.zeros(ny), ys, zb], 1)
    layers = wall_layers + dummy_layers
    pts, kinds, normals, top = [], [], [], []
    for k in range(layers):  # a loop over the few layers, each one a whole (x, y) sheet
        sheet = face - (k + 0.5) * d * n_y
        p = np.repeat(sheet[None], nx, 0)
        p[:, :, 0] = xs[:, None]
        pts.append(p.reshape(-1, 3))
        kinds.append(np.full(nx * ny, Kind.WALL if k < wall_layers else Kind.DUMMY, np.int32))
        normals.append(np.tile(n_y, (nx, 1)))
        top.append(np.full(nx * ny, k == 0))
    iu, iv = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    uv = np.stack([iu.ravel(), iv.ravel()], 1)
    return (np.concatenate(pts), np.concatenate(kinds), np.concatenate(normals), np.concatenate(top), uv)


def side_walls(x_range, width: float, z_range, d: float, wall_layers: int = 1, dummy_layers: int = 2):
    """The two side walls of a channel (y < 0 and y > width) over x_range and z_range, layers of
    spacing d outward from the faces y = 0 and y = width; normals point into the channel."""
    nx = int(round((x_range[1] - x_range[0]) / d))
    nz = int(round((z_range[1] - z_range[0]) / d))
    xs = x_range[0] + (np.arange(nx) + 0.5) * d
    zs = z_range[0] + (np.arange(nz) + 0.5) * d
    gx, gz = (a.ravel() for a in np.meshgrid(xs, zs, indexing="ij"))
    pts, kinds, normals = [], [], []
    for k in range(wall_layers + dummy_layers):
        kind = Kind.WALL if k < wall_layers else Kind.DUMMY
        for y, ny in ((-(k + 0.5) * d, 1.0), (width + (k + 0.5) * d, -1.0)):
            pts.append(np.stack([gx, np.full(gx.shape, y), gz], 1))
            kinds.append(np.full(len(gx), kind, np.int32))
            normals.append(np.tile([0.0, ny, 0.0], (len(gx), 1)))
    return np.concatenate(pts), np.concatenate(kinds), np.concatenate(normals)


def _layers(depth: np.ndarray, d: float, wall_layers: int, dummy_layers: int):
    """Keep the points less than ``wall_layers + dummy_layers`` spacings deep in a solid and give
    each its kind: the first ``wall_layers`` layers are wall particles, the rest dummies."""
    layer = np.floor(depth / d + 1e-9).astype(int)
    keep = layer < wall_layers + dummy_layers
    kind = np.where(layer < wall_layers, Kind.WALL, Kind.DUMMY).astype(np.int32)
    return keep, kind


def box_obstacle(lo, hi, d: float, wall_layers: int = 1, dummy_layers: int = 2):
    """A solid box [lo, hi] standing in the water (a pier, a block, a step): (x, kind, normal).

    Its lattice points (k + 1/2) d from the box's faces (sizes rounded to whole spacings) less than
    ``wall_layers + dummy_layers`` spacings inside it, wall particles outermost; the interior
    deeper than that stays empty (no water reaches it). Each normal points out of the box, from
    the nearest face; at an edge or corner (two or three faces equally near) it is the normalised
    sum of theirs. A point equally near two opposite faces (a box 2 x layers spacings thick or
    thinner) takes the lower face's normal, so every normal is a unit vector.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    x = lattice(lo, hi, d)
    gaps = np.concatenate([x - lo, hi - x], axis=1)          # distance to each face: -x, -y, -z, +x, +y, +z
    depth = gaps.min(axis=1) - 0.5 * d                       # 0 for the outermost layer
    keep, kind = _layers(depth, d, wall_layers, dummy_layers)
    x, gaps, kind = x[keep], gaps[keep], kind[keep]
    faces = np.concatenate([-np.eye(3), np.eye(3)])
    near = gaps <= gaps.min(axis=1, keepdims=True) + 1e-9 * d
    normal = near.astype(float) @ faces
    size = np.linalg.norm(normal, axis=1)
    flat = size < 0.5                                         # opposite faces tie: the lower face's normal
    normal[flat] = faces[np.argmax(near[flat], axis=1)]
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return x, kind, normal


def mesh_wall(mesh, d: float, wall_layers: int = 1, dummy_layers: int = 2, solid: str = "inside",
              scale: float = 1.0, origin=(0.0, 0.0, 0.0)):
    """A wall made from a watertight triangle mesh (a trimesh.Trimesh or a file trimesh reads, its
    coordinates times ``scale``): (x, kind, normal).

    The lattice points (k + 1/2) d from ``origin`` on the ``solid`` side of the surface (``inside``:
    an obstacle; ``outside``: a vessel the water fills) less than ``wall_layers + dummy_layers``
    spacings from it, wall particles nearest the surface. Each normal points from the particle
    to its nearest surface point, toward the water: the face normal on a face, the bisector of
    the faces met at an edge or corner (:func:`tmps.boundaries.meshes.nearest_surface`). A box's
    mesh gives :func:`box_obstacle`'s particles and normals.
    """
    if solid not in ("inside", "outside"):
        raise ValueError(f"mesh_wall: solid = {solid!r}: allowed 'inside' (an obstacle) or 'outside' (a vessel)")
    tri = load_triangles(mesh, scale, "wall mesh")
    layers = wall_layers + dummy_layers
    origin = np.asarray(origin, float)
    pad = layers * d if solid == "outside" else 0.0
    lo = np.floor((tri.reshape(-1, 3).min(0) - pad - origin) / d) * d + origin
    hi = np.ceil((tri.reshape(-1, 3).max(0) + pad - origin) / d) * d + origin
    x = lattice(lo, hi, d)
    inside = np.abs(winding_number(x, tri)) > 0.5
    x = x[inside] if solid == "inside" else x[~inside]
    _, dist, normal = nearest_surface(x, tri)
    keep, kind = _layers(dist - 0.5 * d, d, wall_layers, dummy_layers)
    x, dist, normal, kind = x[keep], dist[keep], normal[keep], kind[keep]
    if (dist < 1e-9 * d).any():
        k = int(np.argmax(dist < 1e-9 * d))
        raise ValueError(f"mesh_wall: the lattice point {x[k].round(6).tolist()} lies on the mesh's surface; "
                         "shift origin by d/2 or the mesh, so its faces fall between lattice planes")
    return x, kind, normal
