"""Dam break: a water column of width a and height 2a collapsing along a tank floor.

Source: Martin, J.C. & Moyce, W.J. (1952) Phil. Trans. R. Soc. A 244:312-324,
the n^2 = 2 case (a = 2.25 in = 0.05715 m), front position in Table 2; the MPS
curve of Koshizuka & Oka (1996) for comparison. The column stands against
the low-x wall and spans the tank's full width in y (a few spacings, side
walls on both sides), so the flow is quasi-2D.

Series: t, front position z (m), T = t sqrt(2g/a), Z = z/a, kinetic energy,
fluid particles behind a wall face (outside the tank below its walls' top, or
under its floor). Summary: RMS relative error of Z(T)
against Table 2 over the table's range, and that error split into the
front's lead in T and the surge's speed ratio (``front_lead``).

Run time on 2 CPU cores: ``ci`` (a/d = 12, ~2k particles) under a minute;
``fine`` (a/d = 24) a few minutes; ``wall`` (a/d = 16, to T = 8, the surge
hits the far wall) about two minutes; ``peer`` (the common peer case of the
speed issue, 54k fluid particles, 167k in all, 0.4 s) about 7 minutes.
"""

from dataclasses import dataclass

import numpy as np
import taichi as ti

from tmps.api import ConfigError, Kind, Layout, data, f64x3, figure, geometry, param, save_figure

FLUID = int(Kind.FLUID)


@dataclass(frozen=True)
class Params:
    column_width: float = param(0.05715, "m", 0.005, 10.0, doc="a: column width along x")
    column_height: float = param(0.1143, "m", 0.005, 20.0, doc="column height (2a for n^2 = 2)")
    tank_length: float = param(0.28575, "m", 0.01, 100.0, doc="tank length along x (5a)")
    tank_height: float = param(0.13, "m", 0.01, 100.0, doc="side-wall height (2.27a)")
    width: float = param(0.0, "m", 0.0, 100.0,
                         doc="tank width in y; 0 means width_spacings * d")
    column_span: float = param(0.0, "m", 0.0, 100.0,
                               doc="column extent in y; 0 means the full tank width")
    width_spacings: int = param(4, "", 1, 1000, doc="tank width in spacings when width = 0")


# The numerics that lead on the peer tank (docs/performance.md): a Courant number of 0.8, the
# 2.1 d Laplacian, the solve stopped at an RMS compression of 1e-4, a surface particle needing
# fewer than 0.8 of a full lattice's neighbours, the density term at gamma 0.1, and no viscous
# term (water's nu = 1e-6 m^2/s moves a velocity by nu dt / d^2 ~ 1e-4 of its neighbours'
# difference a step here, at Re ~ 1e5; the model resolves no boundary layer). Against the
# global defaults, stepped in turn on 2 cores: front RMS error 9.2 % against 11.2 % (ci, 0.8x the
# wall time), 10.3 % against 11.2 % (fine, 0.32x), 9.5 % against 11.6 % (wall, 0.49x), no
# particle behind a wall. The resting tank and the gravel drops fail with them (hydrostatic ci:
# bottom pressure -2.4 % against +0.7 %; class-1 settling 0.23 against 0.27 m/s): those scenes
# keep the global defaults.
FAST = {"numerics": {"courant": 0.8, "re_laplacian": 2.1, "cg_compression": 1e-4, "surface_count": 0.8,
                     "relaxation": 0.1}, "fluid": {"viscosity": 0.0}}
# The surge is a turbulent bore (Re ~ 1e5) that the spacing does not resolve: Gotoh, Shibahara &
# Sakai's (2001) sub-particle-scale eddy viscosity at Lilly's (1967) C_s = 0.17 closes it (the
# global physics.smagorinsky). Its shear at the no-slip floor slows the front: against the fast set
# without it, front RMS error 7.0 % against 9.2 % (ci), 8.2 % against 9.9 % (fine), 8.1 % against
# 9.5 % (wall), 9.35 % against 11.2 % (peer, 1.03x the wall time; SPlisHSPlasH's DFSPH 9.54 %, tmps
# bench dfsph). The channel and lobovsky keep it off: the same wall shear deepens the channel's flow
# 5 % past Manning's normal depth and makes Lobovsky's first impact 8-18 % late (docs/performance.md).
SPS = {"physics": {"turbulence": "sps"}}
DEFAULTS = {**FAST, **SPS, "output": {"interval": 0.02, "series_interval": 0.0025}}

A = 0.05715
PRESETS = {
    "ci": {"numerics": {"spacing": A / 12}, "run": {"t_end": 0.19}},
    "fine": {"numerics": {"spacing": A / 24}, "run": {"t_end": 0.19}},
    "wall": {"numerics": {"spacing": A / 16}, "scene": {"tank_height": 4 * A}, "run": {"t_end": 0.45}},
    "peer": {"numerics": {"spacing": 0.01, "dt_max": 2e-3},
             "scene": {"column_width": 0.3, "column_height": 0.6, "tank_length": 1.6,
                       "tank_height": 0.8, "width": 0.31, "column_span": 0.30},
             "output": {"interval": 0.05, "series_interval": 0.005}, "run": {"t_end": 0.4}},
}


def _tank_width(cfg) -> float:
    s = cfg.scene
    return s.width if s.width > 0 else s.width_spacings * cfg.numerics.spacing


def validate(cfg) -> None:
    s, d = cfg.scene, cfg.numerics.spacing
    if s.column_width > s.tank_length:
        raise ConfigError(f"scene.column_width = {s.column_width} m exceeds scene.tank_length = {s.tank_length} m")
    if s.column_height > s.tank_height:
        raise ConfigError(f"scene.column_height = {s.column_height} m exceeds scene.tank_height = {s.tank_height} m")
    if s.column_span > _tank_width(cfg):
        raise ConfigError(f"scene.column_span = {s.column_span} m exceeds the tank width {_tank_width(cfg)} m")
    if s.column_width < 4 * d or s.column_height < 4 * d:
        raise ConfigError(f"numerics.spacing = {d} m: the column needs at least 4 spacings each way "
                          f"(allowed spacing <= {min(s.column_width, s.column_height) / 4:.4g} m)")


def build(cfg) -> Layout:
    s, d = cfg.scene, cfg.numerics.spacing
    w = _tank_width(cfg)
    span = s.column_span if s.column_span > 0 else w
    walls = geometry.tank((s.tank_length, w, s.tank_height), d)
    fluid = geometry.fluid_block((0.0, 0.0, 0.0), (s.column_width, span, s.column_height), d)
    x, kind, normal = geometry.assemble(walls, fluid)
    margin = 4 * d
    lo = (-margin, -margin, -margin)
    hi = (s.tank_length + margin, w + margin, s.tank_height + 2 * s.column_height)
    return Layout(x=x, kind=kind, normal=normal, lo=lo, hi=hi,
                  extra={"a": s.column_width, "tank": (s.tank_length, w, s.tank_height)})


def camera(cfg) -> dict:
    """Frame the renderer on the tank's inside and its walls, not the empty domain margin above."""
    s, d = cfg.scene, cfg.numerics.spacing
    w = _tank_width(cfg)
    return {"box": [(-d, -d, -d), (s.tank_length + d, w + d, s.tank_height)]}


def front(x: np.ndarray, d: float) -> float:
    """Surge front: the farthest fluid particle in the lowest 1.5 spacings, plus d/2."""
    low = x[:, 2] < 1.5 * d
    return float(x[low, 0].max() + 0.5 * d) if low.any() else 0.0


#: the gauge's sums run over this many fixed slices of the particle slots, each summed in order by
#: one thread; the slices are fixed by the slots, not the threads, so their sum on the host (numpy)
#: is the same bits on any thread count
GAUGE_SLICES = 256


@ti.kernel
def _gauge(n: ti.i32, dyn: ti.template(), info: ti.template(), low: ti.f64, tol: ti.f64, tank: f64x3,
           out: ti.types.ndarray()):
    """Per slice k of the slots: out[k] = (the farthest x of the water below z = ``low``, or -1e300;
    the sum of |v|^2 over the water; the water behind a wall face: outside the tank's x or y faces
    by more than ``tol`` below its walls' top, or under its floor)."""
    chunk = (n + GAUGE_SLICES - 1) // GAUGE_SLICES
    for k in range(GAUGE_SLICES):
        far = ti.f64(-1e300)  # f64 whatever the particles' precision: the sum is the series' own
        vv = ti.f64(0.0)
        behind = 0
        for i in range(k * chunk, ti.min(n, (k + 1) * chunk)):
            if info[i].kind == FLUID:
                x = ti.cast(dyn[i].x, ti.f64)
                v = ti.cast(dyn[i].v, ti.f64)
                if x[2] < low:
                    far = ti.max(far, x[0])
                vv += v.dot(v)
                side = x[0] < -tol or x[0] > tank[0] + tol or x[1] < -tol or x[1] > tank[1] + tol
                if (x[2] <= tank[2] and side) or x[2] < -tol:
                    behind += 1
        out[k, 0] = far
        out[k, 1] = vv
        out[k, 2] = behind


def measure(sim) -> dict:
    """The series' row, read on the device (`_gauge`: three numbers a slice, where reading every
    particle to the host took 37 ms at the peer tank's 167k; `measure_on_host` is the same row from
    the particles' arrays, for the tests)."""
    d = sim.derived.d
    p = sim.particles
    out = np.zeros((GAUGE_SLICES, 3))
    # the wall guard puts particles exactly on a face: allow round-off, nothing more
    _gauge(p.n, p.dyn, p.info, 1.5 * d, 1e-6 * d, f64x3(*sim.layout.extra["tank"]), out)
    far = out[:, 0].max()
    return _row(sim, float(far + 0.5 * d) if far > -1e299 else 0.0, float(out[:, 1].sum()), int(out[:, 2].sum()))


def measure_on_host(sim) -> dict:
    """`measure` from the particles' arrays read to the host (numpy): the reference for its test."""
    a = sim.particles.to_numpy(("x", "v", "kind"))
    f = a["kind"] == Kind.FLUID
    x, v = a["x"][f].astype(np.float64), a["v"][f].astype(np.float64)
    d = sim.derived.d
    lx, ly, lz = sim.layout.extra["tank"]
    tol = 1e-6 * d
    # behind a face that exists: the side walls end at the tank's height, and spray thrown over
    # them (the `wall` preset's run-up sent a pair to 4.5 a over walls 4 a high) is behind none
    below_top = x[:, 2] <= lz
    outside = int(np.sum((below_top & ((x[:, 0] < -tol) | (x[:, 0] > lx + tol) | (x[:, 1] < -tol)
                                       | (x[:, 1] > ly + tol))) | (x[:, 2] < -tol)))
    return _row(sim, front(x, d), float(np.sum(v * v)), outside)


def _row(sim, z: float, vv: float, outside: int) -> dict:
    aw = sim.layout.extra["a"]
    g = float(np.linalg.norm(sim.derived.gravity))
    return {"t": sim.t, "front": z, "T": sim.t * np.sqrt(2 * g / aw), "Z": z / aw,
            "kinetic_energy": 0.5 * sim.cfg.fluid.density * sim.derived.d**3 * vv, "outside": outside}


def front_error(T_sim, Z_sim, T_ref, Z_ref) -> float:
    """RMS of (Z_sim - Z_ref)/Z_ref at the reference times the run covers."""
    m = T_ref <= T_sim.max() + 1e-12
    if not m.any():
        return float("nan")
    Zi = np.interp(T_ref[m], T_sim, Z_sim)
    return float(np.sqrt(np.mean(((Zi - Z_ref[m]) / Z_ref[m]) ** 2)))


#: the surge's lead and speed are read from the reference points at T >= 0.8: before it Martin &
#: Moyce's front has barely left the column (Z = 1.11 at T = 0.41, 1.22 at 0.84), and a run's error
#: there is the start-up, not the surge
SURGE_FROM_T = 0.8


def front_lead(T_sim, Z_sim, T_ref, Z_ref, t_from: float = SURGE_FROM_T) -> tuple[float, float]:
    """The front error split in two, over the reference points from ``t_from`` on:

    - the lead: the median over the points of T_ref - T_sim(Z_ref), T_sim(Z) the first time the
      simulated front (its running maximum) reaches Z;
    - the surge's speed ratio: the least-squares slope dZ/dT of the simulated front at the reference
      times over the slope of the reference's own Z(T) there.

    A front whose error is all lead reads ratio 1; one that leaves on time but runs fast reads lead
    ~0 at the first point and a ratio above 1. NaN for either where fewer than two points qualify."""
    T_sim, Z_sim = np.asarray(T_sim, float), np.asarray(Z_sim, float)
    env = np.maximum.accumulate(Z_sim)
    up = np.r_[True, np.diff(env) > 0]  # strictly increasing knots for the inverse T(Z)
    m = (T_ref >= t_from) & (T_ref <= T_sim.max() + 1e-12)
    reach = m & (Z_ref <= env[-1])
    lead = float(np.median(T_ref[reach] - np.interp(Z_ref[reach], env[up], T_sim[up]))) \
        if reach.sum() >= 2 else float("nan")
    ratio = float("nan")
    if m.sum() >= 2:
        slope_sim = np.polyfit(T_ref[m], np.interp(T_ref[m], T_sim, Z_sim), 1)[0]
        ratio = float(slope_sim / np.polyfit(T_ref[m], Z_ref[m], 1)[0])
    return lead, ratio


def summarize(series, cfg, layout) -> dict:
    T, Z = series["T"], series["Z"]
    Tm, Zm = data.martin_moyce_front()
    Tk, Zk = data.koshizuka_oka_front()
    err_mm = front_error(T, Z, Tm, Zm)
    err_ko = front_error(T, Z, Tk, Zk)
    lead, ratio = front_lead(T, Z, Tm, Zm)
    covered = int(np.sum(Tm <= T.max() + 1e-12))
    return {"front_rms_error_martin_moyce": err_mm, "front_rms_error_koshizuka_oka": err_ko,
            "front_lead_T": lead, "front_speed_ratio": ratio,
            "reference_points_covered": covered, "reference_points": len(Tm),
            "max_outside": int(series["outside"].max()), "T_end": float(T.max()),
            "headline": f"front RMS error {100 * err_mm:.1f}% vs Martin & Moyce ({covered}/{len(Tm)} points)"}


def report(run_dir, series, meta) -> list[str]:
    """Front position Z(T) against Martin & Moyce (1952) and Koshizuka & Oka (1996): front.png."""
    Tm, Zm = data.martin_moyce_front()
    Tk, Zk = data.koshizuka_oka_front()
    fig = figure(figsize=(6.4, 4.2))
    ax = fig.add_subplot()
    a_over_d = meta["config"]["scene"]["column_width"] / meta["config"]["numerics"]["spacing"]
    ax.plot(series["T"], series["Z"], "-", color="tab:blue", label=f"tmps, a/d = {a_over_d:.3g}")
    ax.plot(Tm, Zm, "o", color="black", mfc="none", label="Martin & Moyce 1952, Table 2")
    ax.plot(Tk, Zk, "s--", color="tab:gray", ms=4, label="Koshizuka & Oka 1996 (MPS)")
    ax.set_xlabel("T = t sqrt(2g/a)")
    ax.set_ylabel("Z = z/a (surge front)")
    ax.set_xlim(0, max(series["T"].max(), Tm.max()) * 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left")
    fig.tight_layout()
    save_figure(fig, run_dir / "front.png")
    summary = meta.get("summary", {})
    err = summary.get("front_rms_error_martin_moyce")
    line = f"RMS relative front error vs Martin & Moyce: {100 * err:.1f} %" if err is not None else ""
    lead, ratio = summary.get("front_lead_T"), summary.get("front_speed_ratio")
    if err is not None and lead is not None and np.isfinite(lead) and np.isfinite(ratio):
        line += (f"; from T = {SURGE_FROM_T} on, the front runs {lead:+.2f} in T ahead of the measured one "
                 f"(median) and its speed is {ratio:.3f} of the measured surge's")
    return ["## Surge front", "", "![front position](front.png)", "", line, ""]
