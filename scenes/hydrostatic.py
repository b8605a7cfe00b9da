"""Hydrostatic tank: water at rest in a box, settling under gravity.

Source: the textbook check of every MPS code (e.g. Koshizuka & Oka 1996;
Tanaka & Masunaga 2010): after the start-up transient the pressure must be
p = rho g h below the free surface, with the kinetic energy decaying.

h is measured from the free surface z_f = z_s + d/2, where z_s is the mean
height of the particles flagged free-surface (where the PPE sets p = 0):
each particle stands for a cube of side d, so the water ends half a
spacing above the top particles' centres (at t = 0, z_f is the depth H). Series: t,
kinetic energy, surface height, mean pressure of the bottom wall layer
(away from the side walls) and its rho g h, and the mean relative error
of the pressure of fluid particles deeper than 3 spacings.

Run time on 2 CPU cores: ``ci`` (16 x 8 x 8 fluid particles, 1.5 s) about
a minute; ``fine`` (32 x 12 x 12, 2 s) a few minutes.
"""

from dataclasses import dataclass

import numpy as np

from tmps.api import ConfigError, Kind, Layout, figure, geometry, param, save_figure


@dataclass(frozen=True)
class Params:
    depth: float = param(0.16, "m", 0.01, 100.0, doc="water depth H")
    length: float = param(0.08, "m", 0.01, 100.0, doc="tank length (x) and width (y)")
    freeboard: float = param(0.04, "m", 0.0, 100.0, doc="side-wall height above the water")
    deep: float = param(3.0, "d", 0.0, 100.0, doc="particles deeper than this many spacings are checked")


DEFAULTS = {"output": {"interval": 0.25, "series_interval": 0.01}}

PRESETS = {
    "ci": {"numerics": {"spacing": 0.01}, "run": {"t_end": 1.5}},
    "fine": {"numerics": {"spacing": 0.005}, "scene": {"length": 0.06}, "run": {"t_end": 2.0}},
}


def validate(cfg) -> None:
    s, d = cfg.scene, cfg.numerics.spacing
    if s.depth < (s.deep + 3) * d:
        raise ConfigError(f"scene.depth = {s.depth} m: needs at least {(s.deep + 3) * d:.4g} m "
                          f"({s.deep + 3:g} spacings) to have particles deeper than scene.deep")


def build(cfg) -> Layout:
    s, d = cfg.scene, cfg.numerics.spacing
    walls = geometry.tank((s.length, s.length, s.depth + s.freeboard), d)
    fluid = geometry.fluid_block((0, 0, 0), (s.length, s.length, s.depth), d)
    x, kind, normal = geometry.assemble(walls, fluid)
    m = 4 * d
    return Layout(x=x, kind=kind, normal=normal, lo=(-m, -m, -m),
                  hi=(s.length + m, s.length + m, s.depth + s.freeboard + m), extra={})


def profile(sim) -> dict:
    """Instantaneous surface height, bottom pressure and deep-pressure error."""
    a = sim.particles.to_numpy(("x", "v", "p", "kind"))
    surf = sim.particles.surface.to_numpy()[: sim.particles.n]
    d, s = sim.derived.d, sim.cfg.scene
    rho = sim.cfg.fluid.density
    g = float(np.linalg.norm(sim.derived.gravity))
    fluid = a["kind"] == Kind.FLUID
    if not fluid.any():  # every water particle gone (domain.escape = delete)
        return {k: float("nan") for k in ("z_surface", "p_bottom", "p_bottom_ref", "deep_rel_error",
                                          "kinetic_energy", "water_rms_speed", "water_rms_layer_vz",
                                          "water_rms_residual", "water_rms_top", "min_fluid_z")}
    top = fluid & (surf == 1) & (a["x"][:, 2] > 0.5 * s.depth)
    z_s = float(a["x"][top, 2].mean()) if top.any() else float(a["x"][fluid, 2].max())
    x = a["x"]
    inner = (x[:, 0] > 2 * d) & (x[:, 0] < s.length - 2 * d) & (x[:, 1] > 2 * d) & (x[:, 1] < s.length - 2 * d)
    bottom = (a["kind"] == Kind.WALL) & inner & (np.abs(x[:, 2] + 0.5 * d) < 0.1 * d)
    z_f = z_s + 0.5 * d
    vv = float(np.sum(a["v"][fluid] ** 2))  # sum of the water's squared speeds
    h = z_f - x[:, 2]
    deep = fluid & (h > s.deep * d)
    rel = a["p"][deep] / (rho * g * h[deep]) - 1.0
    noise = _noise_split(x[fluid], a["v"][fluid], d)
    return {"z_surface": z_f, "p_bottom": float(a["p"][bottom].mean()),
            "p_bottom_ref": rho * g * (z_f + 0.5 * d), "deep_rel_error": float(np.mean(rel)),
            "kinetic_energy": 0.5 * rho * d**3 * vv,
            # the still water's particle noise (m/s): what a gravel settling through it meets
            "water_rms_speed": float(np.sqrt(vv / int(fluid.sum()))), **noise,
            "min_fluid_z": float(x[fluid, 2].min())}


def _noise_split(x: np.ndarray, v: np.ndarray, d: float) -> dict:
    """The water's speed split into the column's motion and the particles' own.

    water_rms_layer_vz: RMS over the particles of their layer's mean vertical velocity (layers
    one spacing thick): the column breathing as a whole (the compressibility's swing).
    water_rms_residual: RMS of what is left, |v - (0, 0, layer mean)|: particle-scale noise.
    water_rms_top: RMS speed of the top three layers, where the noise is largest."""
    z = x[:, 2]
    layer = np.rint((z - z.min()) / d).astype(int)
    count = np.bincount(layer)
    vz_layer = (np.bincount(layer, v[:, 2]) / np.maximum(count, 1))[layer]
    resid = v.copy()
    resid[:, 2] -= vz_layer
    top = z > z.max() - 3 * d
    return {"water_rms_layer_vz": float(np.sqrt(np.mean(vz_layer ** 2))),
            "water_rms_residual": float(np.sqrt(np.mean(np.sum(resid ** 2, axis=1)))),
            "water_rms_top": float(np.sqrt(np.mean(np.sum(v[top] ** 2, axis=1))))}


def measure(sim) -> dict:
    return {"t": sim.t, **profile(sim)}


def summarize(series, cfg, layout) -> dict:
    t = series["t"]
    late = t >= 0.5 * t[-1]
    pb = series["p_bottom"][late].mean()
    pref = series["p_bottom_ref"][late].mean()
    out = {"bottom_pressure_rel_error": float(pb / pref - 1.0),
           "deep_pressure_rel_error": float(series["deep_rel_error"][late].mean()),
           "kinetic_energy_first_half_mean": float(series["kinetic_energy"][~late].mean()),
           "kinetic_energy_second_half_mean": float(series["kinetic_energy"][late].mean()),
           "water_rms_speed_second_half_mean": float(series["water_rms_speed"][late].mean()),
           "water_rms_layer_vz_second_half_mean": float(series["water_rms_layer_vz"][late].mean()),
           "water_rms_residual_second_half_mean": float(series["water_rms_residual"][late].mean()),
           "water_rms_top_second_half_mean": float(series["water_rms_top"][late].mean()),
           "min_fluid_z": float(series["min_fluid_z"].min())}
    out["headline"] = (f"bottom pressure {100 * out['bottom_pressure_rel_error']:+.2f}%, "
                       f"deep pressure {100 * out['deep_pressure_rel_error']:+.2f}% vs rho g h, "
                       f"water RMS speed {out['water_rms_speed_second_half_mean']:.3f} m/s "
                       f"({out['water_rms_residual_second_half_mean']:.3f} m/s of it the particles' own)")
    return out


def report(run_dir, series, meta) -> list[str]:
    """Bottom pressure against rho g h and the kinetic energy over time: rest.png."""
    fig = figure(figsize=(6.4, 5.0))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(series["t"], series["p_bottom"], label="bottom wall layer, mean")
    ax1.plot(series["t"], series["p_bottom_ref"], "--", color="black", label="rho g h")
    ax1.set_ylabel("pressure (Pa)")
    ax1.legend(loc="lower right")
    ax1.grid(alpha=0.3)
    ax2.semilogy(series["t"], np.maximum(series["kinetic_energy"], 1e-12))
    ax2.set_ylabel("kinetic energy (J)")
    ax2.set_xlabel("t (s)")
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, run_dir / "rest.png")
    return ["## Water at rest", "", "![bottom pressure and kinetic energy](rest.png)", ""]
