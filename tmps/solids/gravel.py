"""Gravel shapes: lattice clusters of solid particles, in units of the spacing d.

The paper's four classes (Table 1) are clusters of 1, 8, 32 and 81 solid
particles; the nominal diameter of a class is that of the sphere with the
cluster's volume, D = (6 n / pi)^(1/3) d. Other shapes come from a list of
offsets or from a watertight mesh (trimesh), whose interior lattice points
are found by the generalized winding number (no extra dependency).

Every shape is returned centred on its centroid, as offsets in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tmps.boundaries.meshes import load_triangles, winding_number
from tmps.errors import ConfigError


def _grid(half_integer: bool, reach: int) -> np.ndarray:
    ax = np.arange(-reach, reach + 1, dtype=float)
    if half_integer:
        ax = ax[:-1] + 0.5
    return np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)


def _ball(half_integer: bool, r2: float) -> np.ndarray:
    g = _grid(half_integer, 4)
    return g[(g ** 2).sum(1) <= r2 + 1e-9]


#: class name -> lattice offsets in units of d (Table 1 of the paper; shapes in PAPER.md)
CLASSES = {
    1: np.zeros((1, 3)),
    8: _ball(True, 0.75),       # 2 x 2 x 2 cube
    32: _ball(True, 2.75),      # half-integer lattice points with r^2 <= 11/4
    81: _ball(False, 6.0),      # integer lattice points with r^2 <= 6
}


def nominal_diameter(count: int, d: float) -> float:
    """Diameter of the sphere with the volume of ``count`` cubes of side d."""
    return (6.0 * count / math.pi) ** (1.0 / 3.0) * d


def centred(offsets) -> np.ndarray:
    a = np.asarray(offsets, float).reshape(-1, 3)
    return a - a.mean(axis=0)


def class_offsets(cls: int, d: float) -> np.ndarray:
    """Offsets (metres, centred) of gravel class ``cls`` (1, 8, 32 or 81 particles)."""
    if cls not in CLASSES:
        raise ConfigError(f"gravel class {cls!r}: allowed classes are {', '.join(map(str, CLASSES))} "
                          "(solid particles per gravel, Table 1 of the paper)")
    return centred(CLASSES[cls]) * d


def mesh_offsets(path_or_mesh, d: float, scale: float = 1.0) -> np.ndarray:
    """Lattice points (spacing d) inside a watertight mesh, centred, in metres.

    ``scale`` multiplies the mesh's coordinates (e.g. 0.001 for a mesh in mm).
    Refuses a mesh that is not watertight or holds no lattice point.
    """
    tri = load_triangles(path_or_mesh, scale, "gravel mesh")
    name = "mesh" if not isinstance(path_or_mesh, (str, Path)) else str(path_or_mesh)
    lo, hi = tri.reshape(-1, 3).min(0), tri.reshape(-1, 3).max(0)
    axes = [np.arange(math.floor(lo[k] / d) - 1, math.ceil(hi[k] / d) + 2) * d for k in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    inside = pts[np.abs(winding_number(pts, tri)) > 0.5]
    if len(inside) == 0:
        raise ConfigError(f"gravel mesh {name}: no lattice point of spacing {d} m inside it "
                          f"(extent {np.round(hi - lo, 6).tolist()} m); scale it up or refine d")
    return centred(inside)


def quat_matrix(q) -> np.ndarray:
    """Rotation matrix of the unit quaternion q = (w, x, y, z)."""
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def terminal_velocity(diameter: float, s: float, nu: float, g: float = 9.81,
                      c1: float = 18.0, c2: float = 1.0) -> float:
    r"""Settling velocity of a grain, Ferguson & Church (2004), J. Sed. Res. 74(6):

    .. math:: w_s = \frac{R g D^2}{C_1 \nu + \sqrt{0.75\, C_2 R g D^3}}, \quad R = s - 1

    with C1 = 18, C2 = 1.0 for natural (angular) grains; C2 = 0.4 for smooth spheres.
    """
    rg = (s - 1.0) * g
    return rg * diameter ** 2 / (c1 * nu + math.sqrt(0.75 * c2 * rg * diameter ** 3))


def drag_viscosity(w: float, diameter: float, s: float, g: float = 9.81,
                   c1: float = 18.0, c2: float = 1.0) -> float:
    """The kinematic viscosity at which :func:`terminal_velocity` is ``w``: Ferguson & Church
    solved for nu. A grain that sinks slower than the law at water's viscosity reads as sinking in
    a more viscous fluid; negative where it sinks faster than the law's inviscid limit."""
    rg = (s - 1.0) * g
    return (rg * diameter ** 2 / w - math.sqrt(0.75 * c2 * rg * diameter ** 3)) / c1


@dataclass
class BodySpec:
    """One gravel to create: its class, its particles' offsets (metres, body frame, centred on the
    centroid) and its initial centre, orientation (unit quaternion w, x, y, z), velocity and
    angular velocity."""

    offsets: np.ndarray
    centre: tuple
    cls: int = 0
    q: tuple = (1.0, 0.0, 0.0, 0.0)
    v: tuple = (0.0, 0.0, 0.0)
    w: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        self.offsets = np.asarray(self.offsets, float).reshape(-1, 3)
        if self.cls == 0:
            self.cls = len(self.offsets)

    def positions(self) -> np.ndarray:
        return np.asarray(self.centre, float) + self.offsets @ quat_matrix(self.q).T
