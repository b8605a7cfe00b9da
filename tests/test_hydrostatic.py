"""Water at rest in a box: p = rho g h below the surface, no leak, no growing motion."""

import numpy as np
import pytest

from tmps.app import scene
from tmps.simulation import Simulation
from tmps.state import Kind


@pytest.fixture(scope="module")
def settled():
    sc = scene.load("hydrostatic")
    cfg = sc.config("ci")
    layout = sc.build(cfg)
    mod = sc.module
    rec = {"t": [], "ke": [], "pb": [], "pb_ref": [], "zmin": [], "xy_out": 0}
    p_sum = x_sum = None
    count = 0
    with Simulation(cfg, layout) as sim:
        t_end = cfg.run.t_end
        while sim.t < t_end - 1e-9:
            sim.advance()
            if sim.step % 10:
                continue
            prof = mod.profile(sim)
            rec["t"].append(sim.t)
            rec["ke"].append(prof["kinetic_energy"])
            rec["zmin"].append(prof["min_fluid_z"])
            a = sim.particles.to_numpy(("x", "p", "id", "kind"))
            order = np.argsort(a["id"])
            x, pr, kind = a["x"][order], a["p"][order], a["kind"][order]
            fluid = kind == Kind.FLUID
            L = cfg.scene.length
            tol = 1e-6 * sim.derived.d
            rec["xy_out"] += int(np.sum(fluid & ((x[:, :2] < -tol) | (x[:, :2] > L + tol)).any(axis=1)))
            if sim.t >= 0.5 * t_end:  # average over the settled second half
                rec["pb"].append(prof["p_bottom"])
                rec["pb_ref"].append(prof["p_bottom_ref"])
                p_sum = pr if p_sum is None else p_sum + pr
                x_sum = x if x_sum is None else x_sum + x
                rec.setdefault("zs", []).append(prof["z_surface"])
                count += 1
        d = sim.derived.d
    rec.update(p_mean=p_sum / count, x_mean=x_sum / count, kind=kind, d=d, cfg=cfg,
               zs=float(np.mean(rec["zs"])))
    return {k: (np.asarray(v) if isinstance(v, list) else v) for k, v in rec.items()}


@pytest.mark.slow
def test_deep_pressure_is_rho_g_h(settled):
    s, cfg = settled, settled["cfg"]
    rho, g, d = cfg.fluid.density, 9.81, s["d"]
    fluid = s["kind"] == Kind.FLUID
    h = s["zs"] - s["x_mean"][:, 2]  # zs: the free surface, half a spacing above the top centres
    deep = fluid & (h > 3 * d)
    assert deep.sum() > 100
    p, h = s["p_mean"][deep], h[deep]
    rel = p / (rho * g * h) - 1.0
    # Measured over eight runs on one machine at a9f39dc, whose 2-thread runs differed in the last
    # bits of parallel sums (the CPU now adds them in a fixed order: one result on any thread
    # count). The resting tank's particle-scale motion is chaotic, so that spread is what any
    # last-bit change (a summation order, a compiler, another CPU) moves these figures by.
    # issue bound: the time-averaged pressure of particles deeper than 3 d within 5 % of rho g h,
    # over those particles together (measured -0.2 to +2.1 %)
    assert abs(rel.mean()) < 0.05, f"mean of p / rho g h - 1 = {100 * rel.mean():+.2f} %"
    # and the hydrostatic law itself, p = rho g (h - h0), fitted over the deep particles: its
    # slope is the weight the PPE carries, held to the same 5 % of rho g (seven of the runs: +0.05 to
    # +0.64 %); h0 is where the pressure's own surface lies against zs. The surface of a particle
    # packing is defined only to a fraction of a spacing (zs and the volume level N d^3 / L^2
    # differ by 0.16 d here), so h0 is held to half a spacing, the distance to the next particle
    # layer (seven runs: -0.07 to +0.05 d; the eighth, whose 3 d layer was 3.5 % high, had an
    # excess of 0.12-0.18 rho g d at every depth, so h0 of about -0.15 d).
    # A 5 % on each layer's mean is not asserted: a 0.15 d surface offset alone is 5 % at 3 d,
    # and the shallowest layer measured -0.5 to +3.5 % in these runs and +5.1 % on a CI machine.
    slope, icpt = np.polyfit(h, p, 1)
    assert abs(slope / (rho * g) - 1.0) < 0.05, f"dp/dh = {slope / (rho * g):.4f} rho g"
    h0 = -icpt / slope
    assert abs(h0) < 0.5 * d, f"the pressure's surface lies {h0 / d:+.3f} d from zs"
    # and most particles on their own, too (measured 98-100 %)
    assert np.mean(np.abs(rel) < 0.05) > 0.8


@pytest.mark.slow
def test_bottom_pressure(settled):
    s = settled
    # issue bound: bottom (wall-layer) pressure within 3 % of rho g h, time-averaged
    assert s["pb"].mean() / s["pb_ref"].mean() - 1.0 == pytest.approx(0.0, abs=0.03)


@pytest.mark.slow
def test_no_particle_through_a_wall(settled):
    s = settled
    # the floor's face is at z = 0, the side walls' at x, y = 0 and L
    assert s["zmin"].min() >= -1e-6 * s["d"]  # round-off of the wall guard, which puts particles on the face
    assert s["xy_out"] == 0


@pytest.mark.slow
def test_kinetic_energy_does_not_grow(settled):
    s = settled
    ke = s["ke"]
    third = len(ke) // 3
    mid, last = ke[third:2 * third].mean(), ke[2 * third:].mean()
    # the initial cubic lattice relaxes into a disordered packing in the first ~0.4 s and the
    # released potential energy becomes particle-scale noise (neighbour velocities are
    # uncorrelated), near its peak until ~1.2 s, then slowly decaying (two 3 s runs: 2.7-3.0e-3 J in
    # 0.75-1.25 s, 1.5e-3 J in 2.5-3 s). Here the middle third (0.5-1 s) and the last (1-1.5 s)
    # both sit on that peak, so their ratio is noise around 1: 0.95 to 1.07 in seven runs that
    # differed in the last bits of parallel sums (a9f39dc; see above). A growing
    # rest state is what the bound must catch: the textbook number-density source (gamma 1,
    # re_lap 2.1), whose rest state grows, gives 1.84 in `tmps bench ppe`, the mixed source with
    # gamma 0.2 1.25-1.58; 1.25 sits above the default's spread and at or below those.
    assert last < 1.25 * mid, f"KE middle {mid:.3e} J, last {last:.3e} J"
    # and it stays small: rms speed below 10 % of the shallow-water wave speed sqrt(g H)
    # (measured: 6.6-7.0 % in the seven runs, MPS's known particle noise at H/d = 16)
    mass = s["cfg"].fluid.density * s["d"] ** 3 * np.sum(s["kind"] == Kind.FLUID)
    v_rms = np.sqrt(2 * ke[2 * third:].max() / mass)
    assert v_rms < 0.10 * np.sqrt(9.81 * s["cfg"].scene.depth), f"v_rms = {v_rms:.3f} m/s"


def test_the_noise_split_separates_the_column_motion_from_the_particles_own():
    """Reference values on a synthetic 4-layer column (no simulation): a uniform sinking is all
    column motion; a horizontal shake, or opposite vertical speeds within one layer, is all the
    particles' own. Bounds: round-off."""
    split = scene.load("hydrostatic").module._noise_split
    d = 0.02
    g = np.stack(np.meshgrid(np.arange(4), np.arange(4), np.arange(4), indexing="ij"), -1).reshape(-1, 3)
    x = g * d + 1e-3 * d  # off the rounding boundary
    sink = np.tile([0.0, 0.0, -0.3], (len(x), 1))
    r = split(x, sink, d)
    assert abs(r["water_rms_layer_vz"] - 0.3) < 1e-12 and r["water_rms_residual"] < 1e-12
    shake = np.zeros_like(x)
    shake[:, 0] = np.where(g[:, 0] % 2, 0.1, -0.1)
    shake[:, 2] = np.where(g[:, 1] % 2, 0.2, -0.2)  # each layer holds both signs equally
    r = split(x, shake, d)
    assert r["water_rms_layer_vz"] < 1e-12
    assert abs(r["water_rms_residual"] - np.sqrt(0.1 ** 2 + 0.2 ** 2)) < 1e-12
    assert abs(r["water_rms_top"] - np.sqrt(0.1 ** 2 + 0.2 ** 2)) < 1e-12
