"""Gravel drop: one gravel (or a stack) released above the bed of a tank, falling, hitting, rebounding.

Source: the calibration case of Ikari, Gotoh & Sakai (section 2(2)): a single
solid particle (rho_s / rho_l = 2.65) falling in still water rebounds from
the wall with a restitution coefficient of 0.5, which sets alpha_res of the
repulsion model (eqs. 11-12). ``tmps calibrate restitution`` runs this scene
over a range of alpha_res for every class.

The tank is square, of side ``width_diameters`` gravel diameters; the bed is
its floor (z = 0 at the wall face). The lowest particle of the gravel
starts ``release_height`` above the bed; gravels of a stack are released
one above the other, ``stack_gap`` apart, so they fall onto each other.
Particles sit on the fluid lattice; the water is carved where the gravel is.

With ``erodible`` (the default) the floor wears under the impacts
(eqs. 13-14): the run leaves ``bed/`` (state and meshes) and the report
the bed's wear map and section.

Series: per gravel k: centre ``xK``, ``yK``, ``zK``, vertical velocity ``wK``, lowest
clearance ``gapK`` (lowest particle centre above the bed face, minus d/2:
0 when its cube sits on the bed), contact flag ``touchK`` and impact count
``impactsK``; ``min_pair_gap``: the closest approach of particles of two
gravels (d means touching cubes). Summary: the restitution of the first
impact e = -u_out / u_in (u in the wall's normal, u_out the largest rebound
velocity before the next impact), the sinking speed before impact, and the
settling velocity of the Ferguson & Church (2004) drag law for the class's
nominal diameter, as a measured gap.

Run time on 2 CPU cores: ``ci`` (class 1, d = 1 cm, 0.3 s) about 20 s; ``fine``
(class 1 at d = 5 mm) not timed yet, estimated a few minutes;
``class81`` about a minute; ``hard`` (an 81-particle gravel from 0.5 m
through 6 cm of water, d = 2 cm) about a minute. ``hard`` keeps its bed
fixed: its 3 m/s impact carries an impulse of about 8 kg m/s, which eq. 13
at the paper's alpha_abr = 2.0 s/(kg m) turns into 16 d of wear in one impact,
deeper than the box (0.8 d at the default 0.1).
"""

from dataclasses import dataclass

import numpy as np

from tmps.api import BodySpec, ConfigError, Kind, Layout, figure, geometry, gravel, param, save_figure


@dataclass(frozen=True)
class Params:
    cls: int = param(1, "", 1, 81, doc="gravel class: solid particles per gravel (1, 8, 32, 81)")
    mesh: str = param("", doc="a watertight mesh file for the gravel shape instead of a class ('' = class)")
    mesh_scale: float = param(1.0, "", 1e-6, 1e6, doc="scale of the mesh coordinates to metres")
    depth: float = param(0.14, "m", 0.0, 10.0, doc="still-water depth (0: dry tank)")
    release_height: float = param(0.06, "m", 0.0, 10.0,
                                  doc="clearance of the gravel's lowest particle above the bed at release")
    width_diameters: float = param(6.0, "", 2.0, 100.0, doc="tank side in gravel diameters")
    min_width: float = param(0.1, "m", 0.01, 100.0, doc="smallest tank side")
    freeboard: float = param(0.05, "m", 0.0, 10.0, doc="side-wall height above the water (or above the gravel)")
    stack: int = param(1, "", 1, 4, doc="gravels released one above the other")
    stack_gap: float = param(0.03, "m", 0.0, 10.0, doc="clearance between stacked gravels at release")
    offset_x: float = param(0.0, "d", -10.0, 10.0, doc="horizontal offset of each stacked gravel from the one below")
    erodible: bool = param(True, doc="the tank floor wears under impacts (eqs. 13-14, section abrasion)")
    spill: bool = param(False, doc="water thrown above the side walls is drained (an outflow box over the tank), "
                                   "so a splash of a tall column does not leave the domain")


DEFAULTS = {"output": {"interval": 0.05, "series_interval": 0.002},
            "checkpoint": {"interval": 1.0}}

PRESETS = {
    "ci": {"numerics": {"spacing": 0.01}, "scene": {"release_height": 0.03}, "run": {"t_end": 0.3}},
    "fine": {"numerics": {"spacing": 0.005}, "scene": {"release_height": 0.03}, "run": {"t_end": 0.4}},
    "class8": {"numerics": {"spacing": 0.01}, "scene": {"cls": 8, "depth": 0.16}, "run": {"t_end": 0.4}},
    "class32": {"numerics": {"spacing": 0.01}, "scene": {"cls": 32, "depth": 0.18, "width_diameters": 4.0},
                "run": {"t_end": 0.4}},
    "class81": {"numerics": {"spacing": 0.01}, "scene": {"cls": 81, "depth": 0.2, "width_diameters": 4.0},
                "run": {"t_end": 0.4}},
    "stack": {"numerics": {"spacing": 0.01},
              "scene": {"cls": 8, "stack": 2, "depth": 0.2, "release_height": 0.02, "stack_gap": 0.04,
                        "offset_x": 1.0, "width_diameters": 4.0}, "run": {"t_end": 0.5}},
    "hard": {"numerics": {"spacing": 0.02},
             "scene": {"cls": 81, "depth": 0.06, "release_height": 0.5, "width_diameters": 4.0,
                       "freeboard": 0.3, "erodible": False}, "run": {"t_end": 0.55}},
}


def offsets(cfg) -> np.ndarray:
    s, d = cfg.scene, cfg.numerics.spacing
    if s.mesh:
        return gravel.mesh_offsets(s.mesh, d, s.mesh_scale)
    return gravel.class_offsets(s.cls, d)


def validate(cfg) -> None:
    s = cfg.scene
    if not s.mesh and s.cls not in gravel.CLASSES:
        raise ConfigError(f"scene.cls = {s.cls}: allowed gravel classes are "
                          f"{', '.join(map(str, gravel.CLASSES))} (or give scene.mesh)")


def _extent(off, d):
    return off.min(0) - 0.5 * d, off.max(0) + 0.5 * d


def build(cfg) -> Layout:
    s, d = cfg.scene, cfg.numerics.spacing
    off = offsets(cfg)
    diam = gravel.nominal_diameter(len(off), d)
    lo_g, hi_g = _extent(off, d)
    side = max(s.min_width, s.width_diameters * diam, (hi_g - lo_g).max() * 2)
    side = np.ceil(side / d) * d
    top_of_stack = s.release_height + s.stack * (hi_g[2] - lo_g[2]) + (s.stack - 1) * s.stack_gap
    wall_h = max(s.depth, 0.0) + s.freeboard
    walls = geometry.tank((side, side, wall_h), d)
    parts = [walls]
    if s.depth > 0:
        parts.append(geometry.fluid_block((0, 0, 0), (side, side, s.depth), d))
    x, kind, normal = geometry.assemble(*parts)
    bodies = []
    z_low = s.release_height
    for k in range(s.stack):
        # snap: the gravel's particles on the fluid lattice ((m + 1/2) d from the walls)
        centre = np.array([0.5 * side + k * s.offset_x * d, 0.5 * side, z_low + 0.5 * d - off[:, 2].min()])
        low = centre + off[np.argmin(off[:, 2])]
        centre += np.round(low / d - 0.5) * d + 0.5 * d - low
        bodies.append(BodySpec(offsets=off, centre=tuple(centre)))  # class: its particle count
        z_low = centre[2] + off[:, 2].max() + 0.5 * d + s.stack_gap
    for spec in bodies:
        x, kind, normal = geometry.carve(x, kind, normal, spec.positions(), 0.5 * d)
    m = 4 * d
    top = max(wall_h, z_low + 0.1) + m
    sinks = []
    if s.spill:  # the outflow above the walls, with room for its wait (numerics.outflow_wait, at most 10 d)
        top = max(top, wall_h + 12 * d)
        sinks = [((-m, -m, wall_h + d), (side + m, side + m, top + 1.0))]
    floor = (kind == Kind.WALL) & (normal[:, 2] == 1.0)  # the floor's top layer; corners lean sideways
    return Layout(x=x, kind=kind, normal=normal, bodies=bodies, lo=(-m, -m, -m), hi=(side + m, side + m, top),
                  erodible=floor if s.erodible else None, sinks=sinks,
                  extra={"side": side, "diameter": diam, "top": top_of_stack})


def camera(cfg):
    lay = build(cfg)
    return {"box": [list(lay.lo), list(lay.hi)]}


def measure(sim) -> dict:
    d = sim.derived.d
    row = {"t": sim.t}
    tab = sim.bodies.table()
    a = sim.particles.to_numpy(("x", "kind", "body"))
    solid = a["kind"] == Kind.SOLID
    xs, bs = a["x"][solid], a["body"][solid]
    for k in range(len(tab["id"])):
        mine = bs == tab["slot"][k]
        row[f"x{k}"] = float(tab["c"][k, 0])
        row[f"y{k}"] = float(tab["c"][k, 1])
        row[f"z{k}"] = float(tab["c"][k, 2])
        row[f"w{k}"] = float(tab["v"][k, 2])
        row[f"gap{k}"] = float(xs[mine, 2].min() - 0.5 * d) / d
        row[f"touch{k}"] = int(tab["touching"][k])
        row[f"impacts{k}"] = int(tab["impacts"][k])
    gap = np.inf
    if len(tab["id"]) > 1:
        for k in range(1, len(tab["id"])):
            pa, pb = xs[bs == tab["slot"][k - 1]], xs[bs == tab["slot"][k]]
            gap = min(gap, float(np.sqrt(((pa[:, None] - pb[None]) ** 2).sum(-1)).min()))
    row["min_pair_gap"] = gap / d if np.isfinite(gap) else -1.0
    return row


def first_impact(sim) -> dict:
    """The impact record of gravel 0: u_in, u_out, e and the time of the first impact."""
    a = sim.bodies.to_numpy()
    u_in, u_out = float(a["log_u_in"][0]), float(a["log_u_out"][0])
    hit = int(a["log_impacts"][0]) > 0 and u_out > -1e29  # impacted and separated again
    return {"impacted": hit, "t_impact": float(a["log_t_first"][0]) if hit else -1.0,
            "u_in": u_in if hit else 0.0, "u_out": u_out if hit else 0.0,
            "restitution": (-u_out / u_in) if hit and u_in < 0 else -1.0}


def summarize(series, cfg, layout) -> dict:
    s = cfg.scene
    w = series["w0"]
    impacts = series["impacts0"]
    before = impacts == 0
    if (~before).any():
        k = int(np.argmax(~before))
        before[k:] = False
    sink = float(-w[before].min()) if before.any() else 0.0
    nu, g = cfg.fluid.viscosity, float(np.linalg.norm(cfg.physics.gravity))
    diam = layout.extra["diameter"]
    ws = gravel.terminal_velocity(diam, cfg.solid.density_ratio, nu, g)
    out = {"class": s.cls, "diameter_m": diam, "sinking_speed_before_impact": sink,
           "terminal_velocity_ferguson_church": ws,
           "sinking_speed_gap": (sink / ws - 1.0) if ws > 0 else 0.0,
           "impacts": int(impacts.max()),
           "lowest_clearance_d": float(min(series[k].min() for k in series if k.startswith("gap"))),
           "alpha_res": cfg.solid.repulsion}
    if "restitution" in layout.extra:
        out.update(layout.extra["restitution"])
    out["headline"] = (f"class {s.cls}: sinking {sink:.3f} m/s before impact "
                       f"(Ferguson & Church {ws:.3f} m/s), {out['impacts']} impacts")
    return out


def finish(sim, layout) -> None:
    """Called by the runner at the end: the impact record goes into the summary."""
    layout.extra["restitution"] = first_impact(sim)


def report(run_dir, series, meta) -> list[str]:
    """Gravel height and vertical velocity over time: drop.png."""
    fig = figure(figsize=(6.4, 5.0))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    k = 0
    while f"z{k}" in series:
        ax1.plot(series["t"], series[f"gap{k}"], label=f"gravel {k}")
        ax2.plot(series["t"], series[f"w{k}"], label=f"gravel {k}")
        k += 1
    ax1.set_ylabel("clearance above bed (d)")
    ax1.legend()
    ax1.grid(alpha=0.3)
    ax2.set_ylabel("vertical velocity (m/s)")
    ax2.set_xlabel("t (s)")
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, run_dir / "drop.png")
    s = meta.get("summary", {})
    lines = ["## Gravel drop", "", "![clearance and velocity](drop.png)", ""]
    if "restitution" in s:
        lines += ["", f"First impact: u_in = {s['u_in']:.3f} m/s, u_out = {s['u_out']:.3f} m/s, "
                  f"restitution e = {s['restitution']:.3f} at alpha_res = {s['alpha_res']:g}.", ""]
    return lines
