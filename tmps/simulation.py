"""One simulation: its config, its SNode trees, its clock.

A :class:`Simulation` is built from a resolved :class:`~tmps.config.Config`
and a :class:`Layout` (the scene's initial particles and domain box). It owns
every Taichi tree it allocates and frees them in :meth:`destroy`, so a test
process or a sweep can build many in a row. The time step itself is the
stage list in :mod:`tmps.step`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import math

import numpy as np

from tmps import backend
from tmps.solids import bodies as bodies_mod
from tmps.bed.abrasion import Bed, lattice_uv
from tmps.config import Config, derive
from tmps.errors import ConfigError
from tmps.solids.gravel import BodySpec, quat_matrix
from tmps.boundaries.inflow import Inflow, InflowSpec
from tmps.solids.saltation import Saltation
from tmps.boundaries.checks import check_layout, check_memory
from tmps.mps.pressure import PressureSolver
from tmps.mps.reference import lattice_offsets
from tmps.mps.neighbors import GRIDS, GridSpec, NeighborList
from tmps.state import Kind, Particles
from tmps.step import advance as step_advance


def _check_sink_room(sinks, lo, hi, room: float) -> None:
    """Refuse a sink face inside the domain box closer than ``room`` to the box's face beyond it: the
    outflow waits up to ``numerics.outflow_wait`` steps, a particle moves up to d a step (Courant
    <= 1), and one that leaves the box stops the run."""
    axes = "xyz"
    for k, (s_lo, s_hi) in enumerate(sinks):
        s_lo, s_hi = np.asarray(s_lo, float), np.asarray(s_hi, float)
        for a in range(3):
            for face, depth in ((s_lo[a], min(s_hi[a], hi[a]) - s_lo[a]), (s_hi[a], s_hi[a] - max(s_lo[a], lo[a]))):
                if lo[a] < face < hi[a] and depth < room * (1 - 1e-9):
                    raise ConfigError(f"scene: sink {k}'s face {axes[a]} = {face:g} m lies {depth:g} m from the "
                                      f"domain box's edge beyond it; the outflow waits numerics.outflow_wait steps, "
                                      f"so it needs {room:g} m (outflow_wait x d): move the face or the box, or "
                                      "lower numerics.outflow_wait (0 .. 10; 0 deletes every step)")


@dataclass
class Layout:
    """A scene's initial particles (numpy, metres), its gravel and the box everything must stay in.

    ``spare_particles`` / ``spare_bodies``: room for particles and bodies created at run time.
    ``erodible``: mask of the wall particles forming the erodible bed's surface (one layer; the
    wall and dummy particles beneath join their columns); ``bed_uv``: their integer coordinates
    in the bed surface for the bed mesh (default: projected on a plane, :func:`tmps.bed.abrasion.lattice_uv`).
    ``inflow``: a soluble moving wall (:mod:`tmps.boundaries.inflow`); ``sinks``: the outflow, boxes where water
    and gravel are deleted (inside the domain box: the ends of a channel, above its walls); ``feeder``: gravel created during the run (e.g. :class:`tmps.boundaries.feeder.GravelFeeder`).
    """

    x: np.ndarray
    kind: np.ndarray
    lo: tuple
    hi: tuple
    v: np.ndarray | None = None
    normal: np.ndarray | None = None
    bodies: list = field(default_factory=list)  # BodySpec
    spare_particles: int = 0
    spare_bodies: int = 0
    erodible: np.ndarray | None = None
    bed_uv: np.ndarray | None = None
    inflow: InflowSpec | None = None
    sinks: list = field(default_factory=list)  # [(lo, hi), ...]: water and gravel (centre) in them are deleted
    feeder: object | None = None  # .peek(t) -> the BodySpec due, .commit(spec), .state()/.load()
    gauges: tuple = ()  # sections x = const where the water crossing downstream is counted
    saltation: dict | None = None  # width, dip, dip_width, min_height: track hops (tmps.solids.saltation)
    extra: dict = field(default_factory=dict)  # scene facts for measure/summarize

    def __post_init__(self):
        self.x = np.asarray(self.x, dtype=float).reshape(-1, 3)
        self.kind = np.asarray(self.kind, dtype=np.int32).reshape(-1)
        if len(self.kind) != len(self.x):
            raise ConfigError(f"scene layout: x has {len(self.x)} particles, kind {len(self.kind)}: "
                              "every array of a Layout needs one row per particle")
        if self.erodible is not None:
            self.erodible = np.asarray(self.erodible, bool).reshape(-1)
            if len(self.erodible) != len(self.x):
                raise ConfigError(f"scene layout: x has {len(self.x)} particles, erodible {len(self.erodible)}: "
                                  "every array of a Layout needs one row per particle")
            if (self.erodible & (self.kind != Kind.WALL)).any():
                k = int(np.argmax(self.erodible & (self.kind != Kind.WALL)))
                raise ConfigError(f"scene layout: particle {k} is erodible but of kind {int(self.kind[k])}: "
                                  "only wall particles (Kind.WALL) can be erodible")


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
        check_layout(layout.x, layout.kind, layout.normal, d.d)  # gravel overlaps: add_bodies names them
        outside = np.any((layout.x < self.lo) | (layout.x > self.hi), axis=1)
        if outside.any():
            k = int(np.argmax(outside))
            raise ConfigError(f"scene: particle {k} at {layout.x[k].tolist()} lies outside the domain box "
                              f"{self.lo.tolist()} .. {self.hi.tolist()}")
        for b, spec in enumerate(layout.bodies):
            pos = spec.positions()
            out = np.any((pos < self.lo) | (pos > self.hi), axis=1)
            if out.any():
                raise ConfigError(f"scene: gravel {b} (class {spec.cls}, centre {np.round(spec.centre, 4).tolist()}) "
                                  f"has a particle at {np.round(pos[int(np.argmax(out))], 4).tolist()} outside the "
                                  f"domain box {self.lo.tolist()} .. {self.hi.tolist()}")
        _check_sink_room(layout.sinks, self.lo, self.hi, cfg.numerics.outflow_wait * d.d)
        n_solid = sum(len(spec.offsets) for spec in layout.bodies)
        n = len(layout.x) + n_solid + layout.spare_particles
        check_memory(n, d.d)  # before the fields are allocated
        self.particles = Particles(n)
        self.particles.load(layout.x, layout.kind, v=layout.v, normal=layout.normal)
        self.next_id = len(layout.x)
        self.bodies = bodies_mod.Bodies(len(layout.bodies) + layout.spare_bodies)
        margin = d.r_list
        spec = GridSpec(self.lo - margin, self.hi + margin, d.r_list, reach=GRIDS[cfg.numerics.grid].reach)
        self.grid = GRIDS[cfg.numerics.grid](spec, n)
        per_particle = len(lattice_offsets(d.r_list / d.d))
        self.neighbors = NeighborList(n, int(1.3 * per_particle * n) + 64, width=int(1.5 * per_particle) + 8)
        per_row = len(lattice_offsets(cfg.numerics.re_laplacian))
        self.solver = PressureSolver(n, int(1.3 * per_row * n) + 64, cfg.numerics.matrix_precision)
        self.t = 0.0
        self.step = 0
        self.last = {"cg_iterations": 0, "cg_residual": 0.0, "vmax": float(
            np.max(np.linalg.norm(layout.v, axis=1)) if layout.v is not None and n else 0.0)}
        self.dt = self.next_dt(self.last["vmax"])
        self.fluid_count = int(np.sum(layout.kind == Kind.FLUID))
        self.bed = None
        #: particles and gravel created and deleted during the run (the outflow's, the inflow's, the feeder's)
        self.books = {k: 0 for k in ("water_in", "water_out", "water_carved", "solid_in", "solid_out",
                                     "gravel_in", "gravel_out")}
        self.inflow = Inflow(layout.inflow, d.d) if layout.inflow is not None else None
        self.sinks = [tuple(np.asarray(v, float) for v in box) for box in layout.sinks]
        self.drained = 0  # the step of the last outflow deletion (`drain`)
        self.gauges = tuple(float(g) for g in layout.gauges)
        self.crossed = [0 for _ in self.gauges]  # net water particles across each gauge so far
        self.feeder = layout.feeder
        self.saltation = None
        if layout.saltation is not None:
            self.saltation = Saltation(len(layout.bodies) + layout.spare_bodies, **layout.saltation)
        try:
            if layout.bodies:
                self.add_bodies(layout.bodies, count=False)
                self.check_placement()
            if layout.erodible is not None and layout.erodible.any():
                self.bed = self._make_bed(layout)
        except Exception:
            self.destroy()  # a refused placement frees its trees too
            raise

    def _make_bed(self, layout: Layout) -> Bed:
        surf = np.nonzero(layout.erodible)[0]
        d = self.derived.d
        uv = layout.bed_uv if layout.bed_uv is not None else lattice_uv(layout.x[surf], layout.normal[surf], d)
        uv = np.asarray(uv, np.int64).reshape(-1, 2)
        if len(uv) != len(surf):
            raise ConfigError(f"scene: bed_uv has {len(uv)} rows for {len(surf)} erodible particles")
        if len(np.unique(uv, axis=0)) != len(uv):
            raise ConfigError("scene: two erodible particles share bed coordinates (bed_uv): the erodible "
                              "surface must be one layer of a lattice")
        bed = Bed(surf, len(layout.x), uv)  # layout particle k has id k
        self.refresh_neighbors(force=True)
        ab = self.cfg.abrasion  # partners within the footprint and the frame's fit
        bed.attach(self.particles, self.neighbors, max(ab.radius, ab.frame_radius) * d * (1 + 1e-9), d)
        bed.set_room(self.lo, self.hi, d)
        return bed

    def refresh_neighbors(self, force: bool = False, skip_idle: bool = False,
                          near_reach: float | None = None) -> bool:
        """Bring the neighbour list up to date (a Verlet list: rebuilt, the particles sorted by
        cell first, only when one moved more than skin/2 since the last build or the particle set
        changed). ``force``: rebuild now, idle wall particles given rows unless ``skip_idle`` (the
        bed's columns and the placement check read wall rows). ``near_reach`` (m): the next
        kernel reads only the pairs within it from the rows' near part, so the rows hold them
        until a particle moved (r_near - near_reach) / 2, more than skin/2 for a short reach (the
        K&O collision's 0.5 d). Returns whether it rebuilt."""
        d, num = self.derived, self.cfg.numerics
        if force:
            self.neighbors.rebuild(self.grid, self.particles, d.r_list, d.r_near, skip_idle)
            return True
        slack = d.skin if near_reach is None else max(d.r_near - near_reach, 0.0)
        return self.neighbors.refresh(self.grid, self.particles, d.r_list, d.r_near, slack,
                                      num.skip_idle_walls, num.pair_check,
                                      self.drain if self.sinks and num.outflow_wait > 0 else None)

    def drain(self) -> dict:
        """The outflow (:meth:`remove_in` of the sinks), applied where it costs no list build of
        its own. A deletion renumbers the particles and so forces a build; the particles' moves
        bring one every step or two anyway (and so do the inflow's and the feeder's changes), so
        the outflow waits for it: it runs just before any build (`refresh_neighbors`) or, at a
        step's end, once ``numerics.outflow_wait`` steps have passed since the last
        (:meth:`drain_due`). At Courant C <= 1 a particle moves at most C d a step, so a sink needs
        ``outflow_wait`` spacings of room inside the domain box."""
        self.drained = self.step
        return self.remove_in(self.sinks)

    def drain_due(self) -> bool:
        """Whether the outflow has waited its ``numerics.outflow_wait`` steps (see :meth:`drain`)."""
        return bool(self.sinks) and self.step - self.drained >= self.cfg.numerics.outflow_wait

    # ------------------------------------------------------------------ gravel
    @property
    def particle_mass_solid(self) -> float:
        return self.cfg.fluid.density * self.cfg.solid.density_ratio * self.derived.d ** 3

    def add_bodies(self, specs: list[BodySpec], count: bool = True) -> np.ndarray:
        """Create bodies and their solid particles; returns the new bodies' slots (``count``: book
        them as gravel in)."""
        b = self.bodies
        m = len(specs)
        if b.used + m > b.capacity:
            raise ConfigError(f"{b.used} + {m} gravels exceed the room for {b.capacity} "
                              "(Layout.spare_bodies sets it)")
        rho_s = self.cfg.fluid.density * self.cfg.solid.density_ratio
        d = self.derived.d
        props = [bodies_mod.body_properties(spec.offsets, d, rho_s) for spec in specs]
        slots = np.arange(b.used, b.used + m)
        arr = lambda key: np.array([np.asarray(getattr(s, key), float) for s in specs]).reshape(m, -1)
        q = arr("q") / np.linalg.norm(arr("q"), axis=1, keepdims=True)
        # world angular momentum L = R I_b R^T w of the given angular velocity
        L = np.array([quat_matrix(qk) @ p[1] @ quat_matrix(qk).T @ np.asarray(s.w, float)
                      for qk, p, s in zip(q, props, specs)]).reshape(m, 3)
        bodies_mod.set_bodies(b.used, m, arr("centre"), q, arr("v"), L,
                              np.arange(b.next_id, b.next_id + m, dtype=np.int32),
                              np.array([s.cls for s in specs], np.int32),
                              np.array([len(s.offsets) for s in specs], np.int32),
                              np.array([p[0] for p in props], float),
                              np.array([np.linalg.inv(p[1]) for p in props], float),
                              b.state, b.info, b.log)
        b.used += m
        b.next_id += m
        b.added([len(s.offsets) for s in specs])
        x = np.concatenate([s.positions() for s in specs])
        counts = [len(s.offsets) for s in specs]
        body = np.repeat(slots, counts)
        v = np.concatenate([np.asarray(s.v, float) + np.cross(np.asarray(s.w, float), s.positions() - s.centre)
                            for s in specs])
        ids = np.arange(self.next_id, self.next_id + len(x))
        self.particles.append(x, np.full(len(x), Kind.SOLID), ids, v=v, body=body,
                              offset=np.concatenate([s.offsets for s in specs]))
        self.next_id += len(x)
        if count:
            self.books["gravel_in"] += m
            self.books["solid_in"] += len(x)
        return slots

    def remove_past(self, axis: int, x_out: float) -> dict:
        """Outflow: delete the water particles and the gravels (centre) past ``x_out`` along ``axis``."""
        lo = np.full(3, -np.inf)
        lo[axis] = np.nextafter(x_out, np.inf)  # strictly past
        return self.remove_in([(lo, np.full(3, np.inf))])

    def escape(self) -> dict:
        """``domain.escape = delete``: the water particles and the gravels (centre) outside the
        domain box are deleted (:meth:`remove_in` of the six slabs around it) and booked as escaped."""
        big = 1e30
        lo, hi = self.lo, self.hi
        slabs = []
        for a in range(3):
            below_hi, above_lo = np.full(3, big), np.full(3, -big)
            below_hi[a], above_lo[a] = lo[a], hi[a]
            slabs += [(np.full(3, -big), below_hi), (above_lo, np.full(3, big))]
        return self.remove_in(slabs, book="escaped")

    def remove_in(self, sinks, book: str = "out") -> dict:
        """Outflow: delete the water particles and the gravels (centre) inside any of the ``sinks``
        boxes [(lo, hi), ...], compacting the arrays; returns the counts removed (also added to
        :attr:`books`, as water_out, solid_out, gravel_out, or escaped_* with ``book`` = escaped).
        Wall and dummy particles stay."""
        p, b = self.particles, self.bodies
        big = 1e30
        lo = np.ascontiguousarray(np.clip([np.asarray(s[0], float) for s in sinks], -big, big))
        hi = np.ascontiguousarray(np.clip([np.asarray(s[1], float) for s in sinks], -big, big))
        water, solid, gone = (int(v) for v in bodies_mod.flag_outflow(p.n, b.used, p.dyn, p.info, b.state, b.info,
                                                                      len(lo), lo, hi, p.keep))
        removed = p.compact() if water + solid else 0
        assert removed == water + solid
        keys = ("water_out", "solid_out", "gravel_out") if book == "out" else \
            ("escaped_water", "escaped_solid", "escaped_gravel")
        for key, count in zip(keys, (water, solid, gone)):
            self.books[key] = self.books.get(key, 0) + count
        return {"water": water, "solid": solid, "bodies": gone}

    def feed(self, most: int = 16) -> int:
        """Place the feeder's gravel that is due (at most ``most`` this step): where a spot keeps 0.9 d
        from walls and other gravel, the water within d of it is deleted and the gravel created; a
        taken spot waits for the next step. Returns the number placed."""
        p, placed = self.particles, 0
        while placed < most:
            spec = self.feeder.peek(self.t)
            if spec is None:
                break
            pos = np.ascontiguousarray(spec.positions(), np.float64)
            blocked, water = (int(v) for v in bodies_mod.clear_spot(p.n, len(pos), pos, p.dyn, p.info,
                                                                     self.derived.d, p.keep))
            if blocked:
                break
            if water:
                p.compact()
                self.books["water_carved"] += water
            self.add_bodies([spec])
            self.feeder.commit(spec)
            placed += 1
        return placed

    def check_placement(self) -> None:
        """Refuse gravel placed into a wall, another gravel or (closer than d/2) the water."""
        p, d = self.particles, self.derived.d
        self.refresh_neighbors(force=True)
        bad, first, partner = (int(v) for v in bodies_mod.overlap(p.n, p.dyn, p.info, self.neighbors.rows, d))
        if bad:
            a = p.to_numpy(("x", "kind", "body"))
            what = {Kind.FLUID: "a water particle", Kind.WALL: "a wall particle", Kind.DUMMY: "a dummy wall particle",
                    Kind.SOLID: f"gravel {a['body'][partner]}"}[Kind(int(a["kind"][partner]))]
            gap = np.linalg.norm(a["x"][first] - a["x"][partner])
            raise ConfigError(f"scene: gravel {a['body'][first]} overlaps {what}: particles at "
                              f"{np.round(a['x'][first], 4).tolist()} and {np.round(a['x'][partner], 4).tolist()} "
                              f"are {gap / d:.2f} d apart ({bad} such pairs; gravel needs 0.9 d from walls and "
                              "other gravel, 0.5 d from water: carve the water with geometry.carve)")

    def restore(self, state: dict) -> None:
        """Continue from a checkpoint (see :mod:`tmps.io.checkpoint`): particles, clock, dt."""
        meta = state["meta"]
        if meta["n"] > self.particles.capacity:
            raise ConfigError(f"checkpoint holds {meta['n']} particles, more than this scene's capacity "
                              f"{self.particles.capacity}")
        self.particles.load(state["x"], state["kind"], v=state["v"], normal=state["normal"],
                            pressure=state["p"], ids=state["id"], body=state["body"], offset=state["offset"],
                            nu_t=state.get("nu_t"))
        self.next_id = int(meta["next_id"])
        bodies = meta["bodies"]
        if bodies["used"] > self.bodies.capacity:
            raise ConfigError(f"checkpoint holds {bodies['used']} gravels, more than this scene's room "
                              f"{self.bodies.capacity}")
        self.bodies.load(state["bodies"], bodies["used"], bodies["next_id"])
        if self.bed is not None:
            if not state.get("bed"):
                raise ConfigError("checkpoint has no bed state but this scene has an erodible bed")
            self.bed.load(state["bed"])
        if self.saltation is not None:
            self.saltation.load(state["saltation"])
        self.books = dict(meta.get("books", self.books))
        self.crossed = list(meta.get("crossed", self.crossed))
        self.drained = int(meta.get("drained", meta["step"]))
        if self.inflow is not None:
            self.inflow.load(meta["inflow"])
        if self.feeder is not None:
            self.feeder.load(meta["feeder"])
        self.t, self.step, self.dt = float(meta["t"]), int(meta["step"]), float(meta["dt"])
        self.last = dict(meta["last"])
        if meta.get("list_current") and state.get("x_built") is not None:
            self._rebuild_as_built(state["x_built"], bool(meta["list_skip_idle"]))  # else the next refresh

    def _rebuild_as_built(self, x_built, skip_idle: bool) -> None:
        """Rebuild the neighbour rows a checkpoint's list held: searched at the positions of its build,
        with the particles in the order of the sort then (the checkpoint's order), so a restarted run
        rebuilds when and as the uninterrupted one does and repeats it bit for bit."""
        p = self.particles
        now = p.to_numpy(("id", "x"))
        cap = np.zeros((p.capacity, 3), now["x"].dtype)
        cap[: p.n] = x_built
        p.dyn.x.from_numpy(cap)
        self.refresh_neighbors(force=True, skip_idle=skip_idle)  # the stable sort keeps the order
        ids = p.to_numpy(("id",))["id"]       # (and should it not, the positions follow by id)
        by_id = np.argsort(now["id"])
        cap[: p.n] = now["x"][by_id[np.searchsorted(now["id"][by_id], ids)]]
        p.dyn.x.from_numpy(cap)

    def run_state(self) -> dict:
        """The host state a checkpoint needs besides the arrays: books, inflow phase, feeder."""
        out = {"books": dict(self.books), "crossed": list(self.crossed), "drained": self.drained}
        if self.inflow is not None:
            out["inflow"] = self.inflow.state()
        if self.feeder is not None:
            out["feeder"] = self.feeder.state()
        return out

    def next_dt(self, vmax: float, amax: float = 0.0, nu_t: float = 0.0) -> float:
        """min(dt_max, C d / u_max, viscous limit, body-force limit, k_p sqrt(d / a_p)).

        ``nu_t``: the last step's largest SPS eddy viscosity (``physics.turbulence = sps``); the
        viscous limit is then k d^2 / (nu + nu_t).

        ``amax`` (a_p): the water's largest pressure acceleration in the last step. The Courant
        limit reads the last step's speeds; where the water hits a wall its pressure acceleration
        climbs for some steps first (the peer tank's run-up at the far wall: 450 to 2400 m/s^2 over
        five steps, then a particle from 3.9 to 6 m/s in one step of 2.06 ms, a Courant number of
        1.23), and the pressure limit shortens the step before the jump
        (``numerics.pressure_number``)."""
        num, d = self.cfg.numerics, self.derived
        dt = min(num.dt_max, d.dt_visc, d.dt_force)
        if nu_t > 0:
            dt = min(dt, num.viscous_number * d.d ** 2 / (self.cfg.fluid.viscosity + nu_t))
        if vmax > 0:
            dt = min(dt, num.courant * d.d / vmax)
        if amax > 0 and num.pressure_number > 0:
            dt = min(dt, num.pressure_number * math.sqrt(d.d / amax))
        return dt

    def advance(self, timers: dict | None = None) -> dict:
        return step_advance(self, timers)

    def destroy(self) -> None:
        for obj in (self.saltation, self.bed, self.solver, self.neighbors, self.grid, self.bodies, self.particles):
            if obj is not None:
                obj.destroy()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()
