"""One simulation: its config, its SNode trees, its clock.

A :class:`Simulation` is built from a resolved :class:`~tmps.config.Config`
and a :class:`Layout` (the scene's initial particles and domain box). It owns
every Taichi tree it allocates and frees them in :meth:`destroy`, so a test
process or a sweep can build many in a row. The time step itself is the
stage list in :mod:`tmps.step`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import backend
from .config import Config, derive
from .errors import ConfigError
from .mps.pressure import PressureSolver
from .mps.reference import lattice_offsets
from .neighbors import GRIDS, GridSpec, NeighborList
from .state import Kind, Particles


@dataclass
class Layout:
    """A scene's initial particles (numpy, metres) and the box they must stay in."""

    x: np.ndarray
    kind: np.ndarray
    lo: tuple
    hi: tuple
    v: np.ndarray | None = None
    normal: np.ndarray | None = None
    extra: dict = field(default_factory=dict)  # scene facts for measure/summarize

    def __post_init__(self):
        self.x = np.asarray(self.x, dtype=float).reshape(-1, 3)
        self.kind = np.asarray(self.kind, dtype=np.int32).reshape(-1)
        if len(self.kind) != len(self.x):
            raise ValueError("layout: x and kind differ in length")


class Simulation:
    def __init__(self, cfg: Config, layout: Layout):
        state = backend.current()
        if state["precision"] != cfg.numerics.precision:
            raise ConfigError(
                f"numerics.precision = {cfg.numerics.precision!r} but Taichi runs {state['precision']}; "
                "start a new process (tmps run sets it from the config)"
            )
        self.cfg = cfg
        self.derived = d = derive(cfg)
        self.layout = layout
        self.lo = np.asarray(layout.lo, dtype=float)
        self.hi = np.asarray(layout.hi, dtype=float)
        outside = np.any((layout.x < self.lo) | (layout.x > self.hi), axis=1)
        if outside.any():
            k = int(np.argmax(outside))
            raise ConfigError(f"scene: particle {k} at {layout.x[k].tolist()} lies outside the domain box "
                              f"{self.lo.tolist()} .. {self.hi.tolist()}")
        n = len(layout.x)
        self.particles = Particles(n)
        self.particles.load(layout.x, layout.kind, v=layout.v, normal=layout.normal)
        margin = d.r_list
        spec = GridSpec(self.lo - margin, self.hi + margin, d.r_list)
        self.grid = GRIDS[cfg.numerics.grid](spec, n)
        per_particle = len(lattice_offsets(d.r_list / d.d))
        self.neighbors = NeighborList(n, int(1.3 * per_particle * n) + 64)
        per_row = len(lattice_offsets(cfg.numerics.re_laplacian))
        self.solver = PressureSolver(n, int(1.3 * per_row * n) + 64)
        self.t = 0.0
        self.step = 0
        self.last = {"cg_iterations": 0, "cg_residual": 0.0, "vmax": float(
            np.max(np.linalg.norm(layout.v, axis=1)) if layout.v is not None and n else 0.0)}
        self.dt = self.next_dt(self.last["vmax"])
        self.fluid_count = int(np.sum(layout.kind == Kind.FLUID))

    def restore(self, state: dict) -> None:
        """Continue from a checkpoint (see :mod:`tmps.io.checkpoint`): particles, clock, dt."""
        meta = state["meta"]
        if meta["n"] > self.particles.capacity:
            raise ConfigError(f"checkpoint holds {meta['n']} particles, more than this scene's capacity "
                              f"{self.particles.capacity}")
        self.particles.load(state["x"], state["kind"], v=state["v"], normal=state["normal"],
                            pressure=state["p"], ids=state["id"])
        self.t, self.step, self.dt = float(meta["t"]), int(meta["step"]), float(meta["dt"])
        self.last = dict(meta["last"])

    def next_dt(self, vmax: float) -> float:
        """min(dt_max, C d / u_max, viscous limit, body-force limit)."""
        num, d = self.cfg.numerics, self.derived
        dt = min(num.dt_max, d.dt_visc, d.dt_force)
        if vmax > 0:
            dt = min(dt, num.courant * d.d / vmax)
        return dt

    def advance(self, timers: dict | None = None) -> dict:
        from .step import advance

        return advance(self, timers)

    def destroy(self) -> None:
        for obj in (self.solver, self.neighbors, self.grid, self.particles):
            obj.destroy()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()
