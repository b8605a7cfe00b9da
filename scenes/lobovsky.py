"""Dam break against a wall with pressure gauges: Lobovsky et al. (2014), H = 300 mm.

Source: Lobovsky, Botia-Vera, Castellana, Mas-Soler & Souto-Iglesias (2014), J. Fluids Struct.
48:407-434: a water column H = 300 mm high and 600 mm long against the upstream wall of a tank
1610 mm long and 600 mm high collapses and hits the downstream wall, where pressure sensors
8.4 mm across sit 3, 15, 30 and 80 mm above the floor; four probes read the water level. The
data (``tmps.data``: the ensemble's 2.5 %, median and 97.5 % pressure at sensor 2, the levels)
are in t* = t sqrt(g / H), p* = p / (rho g H), h* = h / H. Quasi-2D, like the dam break: the tank
is ``width_spacings`` spacings wide, with side walls.

Gauges, written to series.csv every ``output.series_interval`` and never averaged in time:

- pressure sensor k (``p1`` .. ``p4``, Pa): the mean pressure of the particles that stand for
  the sensor's face: the downstream wall's first layer of wall particles and the water within
  1.5 d of that wall, whose heights lie within max(r, d/2) of the sensor's centre (r = 4.2 mm,
  the sensor's radius; at d = 10 mm one row of particles), across the tank's width;
- level probe k (``h1`` .. ``h4``, m): the water's volume in a strip 2 d long around the probe's
  x, over the strip's area (the equivalent depth: a splash above the surface adds its volume,
  not its height).

Summary: the first impact's peak at sensor 2 (height and time) against the ensemble's median
peak and its 2.5-97.5 % band, and each probe's RMS level error (in H) up to t* = 7.

Run time on 2 CPU cores: ``ci`` (d = 10 mm, H/d = 30, 7,200 water particles, 1.25 s) a few
minutes; ``fine`` (d = 5 mm) about half an hour.
"""

from dataclasses import dataclass

import numpy as np

from tmps.api import ConfigError, Kind, Layout, data, figure, geometry, param, save_figure

#: sensor centres above the floor (m) and the sensors' radius (m)
SENSORS = (0.003, 0.015, 0.030, 0.080)
SENSOR_RADIUS = 0.0042
#: the first impact at sensor 2 lies in this window of t* (the median's peak: t* = 2.4)
IMPACT_WINDOW = (2.0, 3.5)
#: the level errors are taken up to this t* (the issue's range)
LEVELS_UNTIL = 7.0


@dataclass(frozen=True)
class Params:
    column_height: float = param(0.3, "m", 0.02, 10.0, doc="H: water column height")
    column_length: float = param(0.6, "m", 0.02, 20.0, doc="water column length along x")
    tank_length: float = param(1.61, "m", 0.05, 100.0, doc="tank length along x")
    tank_height: float = param(0.6, "m", 0.05, 100.0, doc="tank (wall) height")
    width_spacings: int = param(4, "", 1, 1000, doc="tank width in spacings (quasi-2D)")


DEFAULTS = {"output": {"interval": 0.05, "series_interval": 0.0005}}

PRESETS = {
    "ci": {"numerics": {"spacing": 0.01}, "run": {"t_end": 1.25}},
    "fine": {"numerics": {"spacing": 0.005}, "run": {"t_end": 1.25}},
}


def validate(cfg) -> None:
    s, d = cfg.scene, cfg.numerics.spacing
    if s.column_length > s.tank_length or s.column_height > s.tank_height:
        raise ConfigError(f"scene: the column ({s.column_length} x {s.column_height} m) must fit the tank "
                          f"({s.tank_length} x {s.tank_height} m)")
    if s.column_height < 4 * d:
        raise ConfigError(f"numerics.spacing = {d} m: the column needs 4 spacings at least "
                          f"(allowed spacing <= {s.column_height / 4:.4g} m)")


def build(cfg) -> Layout:
    s, d = cfg.scene, cfg.numerics.spacing
    w = s.width_spacings * d
    walls = geometry.tank((s.tank_length, w, s.tank_height), d)
    water = geometry.fluid_block((0.0, 0.0, 0.0), (s.column_length, w, s.column_height), d)
    x, kind, normal = geometry.assemble(walls, water)
    m = 4 * d
    return Layout(x=x, kind=kind, normal=normal, lo=(-m, -m, -m),
                  hi=(s.tank_length + m, w + m, s.tank_height + s.column_height + m),
                  extra={"H": s.column_height, "L": s.tank_length, "w": w})


def gauges(x: np.ndarray, p: np.ndarray, kind: np.ndarray, d: float, L: float, width_spacings: int) -> dict:
    """The module docstring's sensors (Pa) and level probes (m) from the particles' arrays."""
    fluid = kind == Kind.FLUID
    face = ((kind == Kind.WALL) & (np.abs(x[:, 0] - (L + 0.5 * d)) < 0.1 * d)) | (fluid & (x[:, 0] > L - 1.5 * d))
    out = {}
    half = max(SENSOR_RADIUS, 0.5 * d) + 1e-9 * d
    for k, z in enumerate(SENSORS, 1):
        at = face & (np.abs(x[:, 2] - z) <= half)
        out[f"p{k}"] = float(p[at].mean()) if at.any() else 0.0
    for k, (xp, _) in enumerate(data.LOBOVSKY_PROBES.values(), 1):
        strip = fluid & (np.abs(x[:, 0] - xp) < d)
        out[f"h{k}"] = float(strip.sum()) * d / (2 * width_spacings)  # N d^3 / (2 d x width)
    return out


def measure(sim) -> dict:
    a = sim.particles.to_numpy(("x", "p", "kind"))
    e = sim.layout.extra
    return {"t": sim.t, **gauges(a["x"], a["p"], a["kind"], sim.derived.d, e["L"], sim.cfg.scene.width_spacings)}


def _scales(config: dict) -> tuple[float, float, float]:
    """(H, sqrt(g / H), rho g H) of a run's config (as run.json holds it)."""
    H = config["scene"]["column_height"]
    g = float(np.linalg.norm(config["physics"]["gravity"]))
    return H, np.sqrt(g / H), config["fluid"]["density"] * g * H


def impact(t_star: np.ndarray, p_star: np.ndarray) -> tuple[float, float]:
    """(t*, p*) of the largest pressure in :data:`IMPACT_WINDOW`; NaNs where the series misses it."""
    m = (t_star >= IMPACT_WINDOW[0]) & (t_star <= IMPACT_WINDOW[1])
    if not m.any():
        return float("nan"), float("nan")
    k = int(np.argmax(np.where(m, p_star, -np.inf)))
    return float(t_star[k]), float(p_star[k])


def summarize(series, cfg, layout) -> dict:
    H, rate, p_scale = _scales(cfg.to_dict())
    ts = series["t"] * rate
    ref = data.lobovsky_sensor2()
    t_sim, p_sim = impact(ts, series["p2"] / p_scale)
    t_med, p_med = impact(ref["t"], ref["median"])
    band = (float(impact(ref["t"], ref["p2.5"])[1]), float(impact(ref["t"], ref["p97.5"])[1]))
    levels = data.lobovsky_levels()
    keep = levels["t"] <= min(LEVELS_UNTIL, float(ts.max()))
    level_err = {}
    for k, name in enumerate(data.LOBOVSKY_PROBES, 1):
        h_exp = levels[name][keep]
        ok = np.isfinite(h_exp)
        h_sim = np.interp(levels["t"][keep][ok], ts, series[f"h{k}"] / H)
        level_err[name] = float(np.sqrt(np.mean((h_sim - h_exp[ok]) ** 2))) if ok.any() else float("nan")
    out = {"impact_t_star": t_sim, "impact_p_star": p_sim, "median_impact_t_star": t_med,
           "median_impact_p_star": p_med, "band_p_star": list(band),
           "impact_in_band": bool(band[0] <= p_sim <= band[1]),
           "impact_time_error": t_sim / t_med - 1.0 if np.isfinite(t_sim) else float("nan"),
           "level_rms_error_H": level_err, "levels_until_t_star": float(levels["t"][keep].max()) if keep.any() else 0.0,
           "t_star_end": float(ts.max())}
    out["headline"] = (f"sensor 2 first peak p* {p_sim:.2f} at t* {t_sim:.2f} (measured median {p_med:.2f} at "
                       f"{t_med:.2f}, band {band[0]:.2f}-{band[1]:.2f}); level RMS "
                       + ", ".join(f"{k} {v:.3f}" for k, v in level_err.items()) + " H")
    return out


def report(run_dir, series, meta) -> list[str]:
    """Sensor 2 against the measured band and median (pressure.png), the levels (levels.png)."""
    H, rate, p_scale = _scales(meta["config"])
    ts = series["t"] * rate
    ref = data.lobovsky_sensor2()
    fig = figure(figsize=(7.0, 4.0))
    ax = fig.add_subplot()
    ax.fill_between(ref["t"], ref["p2.5"], ref["p97.5"], color="0.85", label="measured 2.5-97.5 %")
    ax.plot(ref["t"], ref["median"], color="black", lw=0.8, label="measured median")
    d = meta["config"]["numerics"]["spacing"]
    ax.plot(ts, series["p2"] / p_scale, color="tab:blue", lw=0.8, label=f"tmps, H/d = {H / d:.3g}, instantaneous")
    ax.set(xlabel="t* = t sqrt(g/H)", ylabel="p* = p / (rho g H), sensor 2 (15 mm)", xlim=(0, max(ts.max(), 7.0)))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, run_dir / "pressure.png")
    lv = data.lobovsky_levels()
    fig = figure(figsize=(7.0, 6.0))
    axes = fig.subplots(4, 1, sharex=True)
    for k, (ax, (name, (xp, _))) in enumerate(zip(axes, data.LOBOVSKY_PROBES.items()), 1):
        ax.plot(lv["t"], lv[name], "k-", lw=0.8, label="measured")
        ax.plot(ts, series[f"h{k}"] / H, color="tab:blue", lw=0.8, label="tmps")
        ax.set_ylabel(f"{name} ({xp:g} m)", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t* = t sqrt(g/H)")
    fig.tight_layout()
    save_figure(fig, run_dir / "levels.png")
    s = meta.get("summary", {})
    lines = ["![sensor 2](pressure.png)", "", "![levels](levels.png)", ""]
    if s:
        lines.append(s["headline"])
    return lines
