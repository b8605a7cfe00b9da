"""Checks on a scene's layout before anything is allocated or compiled; each names the first offender.

- every position and normal finite;
- every wall and dummy particle with a unit normal (within 1e-6);
- no two of the layout's water and wall particles closer than half a spacing: the pressure
  gradient's 1/r^2 and the collision model assume a lattice-like start (a duplicate or a
  half-carved obstacle shows up here; a gravel overlapping them is named when the bodies are
  added). Dummies, which only fill the number density, may crowd where a curved bed's columns
  fan out;
- every dummy particle within ``BACKED_REACH`` lattice cells of a wall particle: a face built of
  dummy layers alone (a builder's rounding that lost the wall layer) leaves the water no wall
  to press on, so its pressure leaks through (:func:`unbacked_dummy`);
- every particle inside the domain box (checked by :class:`tmps.simulation.Simulation`).

And the memory preflight (:func:`check_memory`): a lattice about to be built
(:func:`tmps.boundaries.geometry.lattice`) and a simulation about to be allocated are refused
when their particles would need more memory than is available now, naming the estimate and the
largest spacing that fits.
"""

from __future__ import annotations

import itertools

import numpy as np

from tmps.errors import ConfigError
from tmps.state import Kind

#: two particles closer than this many spacings are refused
MIN_GAP = 0.5

#: a dummy particle needs a wall particle within this many lattice cells on each axis: the
#: outermost of a wall's two dummy layers is 2 cells behind it, in a corner on all three axes
BACKED_REACH = 3

#: the unbacked-dummy check is left out where its grid of cells would be larger than this
BACKED_GRID_MAX = 2e8

#: resident bytes per particle at the default numerics (measured: the dam break's fine and peer
#: presets, 51,288 and 166,986 particles, 483 and 1,152 MB resident: 5.8 kB a particle) and the
#: process's base (Taichi, numpy, the compiled kernels)
BYTES_PER_PARTICLE = 6.0e3
BASE_BYTES = 2.0e8


def available_bytes() -> float:
    """MemAvailable of /proc/meminfo (Linux), else the free physical pages; inf when unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        import os

        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return float("inf")


def check_memory(particles: float, d: float, available: float | None = None) -> None:
    """Refuse ``particles`` at spacing ``d`` when they would need more than the available memory."""
    need = BASE_BYTES + BYTES_PER_PARTICLE * particles
    have = available_bytes() if available is None else available
    if need > have:
        fits = d * (BYTES_PER_PARTICLE * particles / max(have - BASE_BYTES, 1.0)) ** (1.0 / 3.0)
        raise ConfigError(f"numerics.spacing = {d:g} m: about {particles:.3g} particles, {need / 1e9:.3g} GB, more "
                          f"than the {have / 1e9:.3g} GB available; the largest spacing that fits is about {fits:.3g} m")


def check_layout(x: np.ndarray, kind: np.ndarray, normal: np.ndarray | None, d: float) -> None:
    """Raise :class:`ConfigError` naming the first particle that breaks a rule of the module docstring."""
    x = np.asarray(x, float).reshape(-1, 3)
    bad = ~np.isfinite(x).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise ConfigError(f"scene: particle {k} has a non-finite position {x[k].tolist()}")
    if normal is not None:
        normal = np.asarray(normal, float).reshape(-1, 3)
        if len(normal) != len(x):
            raise ConfigError(f"scene layout: x has {len(x)} particles, normal {len(normal)}: "
                              "every array of a Layout needs one row per particle")
        walls = np.isin(kind, (Kind.WALL, Kind.DUMMY))
        length = np.linalg.norm(normal, axis=1)
        off = walls & ~(np.abs(length - 1.0) <= 1e-6)
        if off.any():
            k = int(np.argmax(off))
            what = "wall" if kind[k] == Kind.WALL else "dummy"
            raise ConfigError(f"scene: {what} particle {k} at {x[k].tolist()} has normal {normal[k].tolist()} "
                              f"(length {length[k]:.3g}); every wall and dummy particle needs a unit normal")
    k = unbacked_dummy(x, np.asarray(kind), d)
    if k is not None:
        raise ConfigError(f"scene: dummy particle {k} at {np.round(x[k], 6).tolist()} has no wall particle within "
                          f"{BACKED_REACH} d: a wall face of dummy layers only (is the wall's size a whole number of "
                          "spacings?)")
    live = np.nonzero(np.asarray(kind) != Kind.DUMMY)[0]
    if len(live) < 2:
        return
    pair = closest_pair_below(x[live], MIN_GAP * d)
    if pair is not None:
        i, j, r = int(live[pair[0]]), int(live[pair[1]]), pair[2]
        raise ConfigError(f"scene: particles {i} at {np.round(x[i], 6).tolist()} and {j} at "
                          f"{np.round(x[j], 6).tolist()} are {r / d:.3g} d apart, under {MIN_GAP} d "
                          "(a duplicate, or water not carved where an obstacle is)")


def unbacked_dummy(x: np.ndarray, kind: np.ndarray, d: float) -> int | None:
    """The first dummy particle with no wall particle within ``BACKED_REACH`` cells of side d on
    each axis, or None: the wall particles' cells, dilated by the reach along each axis, must
    cover every dummy's cell."""
    dummy, wall = kind == Kind.DUMMY, kind == Kind.WALL
    if not dummy.any():
        return None
    if not wall.any():
        return int(np.argmax(dummy))
    lo = x.min(axis=0)
    cell = np.floor((x - lo) / d).astype(np.int64) + BACKED_REACH
    dims = cell.max(axis=0) + BACKED_REACH + 1
    if float(np.prod(dims.astype(float))) > BACKED_GRID_MAX:
        return None
    occ = np.zeros(tuple(dims), bool)
    occ[tuple(cell[wall].T)] = True
    for axis in range(3):
        pad = [(0, 0)] * 3
        pad[axis] = (BACKED_REACH, BACKED_REACH)
        window = np.lib.stride_tricks.sliding_window_view(np.pad(occ, pad), 2 * BACKED_REACH + 1, axis=axis)
        occ = window.any(axis=-1)
    bare = dummy & ~occ[tuple(cell.T)]
    return int(np.argmax(bare)) if bare.any() else None


def closest_pair_below(x: np.ndarray, r: float):
    """(i, j, distance) of some pair closer than r, or None: cells of side r/sqrt(3) hold at
    most one particle of a set with no such pair, so a second in a cell, or a close one in the 124
    cells around, is the pair."""
    h = r / np.sqrt(3.0)
    cell = np.floor((x - x.min(axis=0)) / h).astype(np.int64)
    dims = cell.max(axis=0) + 5
    key = ((cell[:, 0] + 2) * dims[1] + cell[:, 1] + 2) * dims[2] + cell[:, 2] + 2
    order = np.argsort(key, kind="stable")
    ks = key[order]
    same = np.nonzero(ks[1:] == ks[:-1])[0]
    if len(same):
        i, j = order[same[0]], order[same[0] + 1]
        return int(i), int(j), float(np.linalg.norm(x[i] - x[j]))
    reach = 2  # r / h = sqrt(3) < 2 cells
    for off in itertools.product(range(-reach, reach + 1), repeat=3):
        if off <= (0, 0, 0):  # each unordered neighbour pair once
            continue
        shift = (off[0] * dims[1] + off[1]) * dims[2] + off[2]
        pos = np.searchsorted(ks, ks + shift)
        pos = np.minimum(pos, len(ks) - 1)
        hit = ks[pos] == ks + shift
        if hit.any():
            a, b = order[hit], order[pos[hit]]
            dist = np.linalg.norm(x[a] - x[b], axis=1)
            close = np.nonzero(dist < r * (1 - 1e-9))[0]
            if len(close):
                k = close[0]
                return int(a[k]), int(b[k]), float(dist[k])
    return None
