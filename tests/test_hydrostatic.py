"""Water at rest in a box: p = rho g h below the surface, no leak, no growing motion."""

import numpy as np
import pytest

from tmps import scene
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


def test_deep_pressure_is_rho_g_h(settled):
    s, cfg = settled, settled["cfg"]
    rho, g, d = cfg.fluid.density, 9.81, s["d"]
    fluid = s["kind"] == Kind.FLUID
    h = s["zs"] - s["x_mean"][:, 2]  # zs: the free surface, half a spacing above the top centres
    deep = fluid & (h > 3 * d)
    assert deep.sum() > 100
    rel = s["p_mean"][deep] / (rho * g * h[deep]) - 1.0
    # issue bound: time-averaged pressure of particles deeper than 3 d within 5 % of rho g h
    # (taken over the layer means: single particles carry MPS's pressure noise)
    layers = np.round(h[deep] / d).astype(int)
    for k in np.unique(layers):
        assert abs(rel[layers == k].mean()) < 0.05, f"layer {k} d deep: {100 * rel[layers == k].mean():.2f} %"
    # and most particles on their own, too
    assert np.mean(np.abs(rel) < 0.05) > 0.8


def test_bottom_pressure(settled):
    s = settled
    # issue bound: bottom (wall-layer) pressure within 3 % of rho g h, time-averaged
    assert s["pb"].mean() / s["pb_ref"].mean() - 1.0 == pytest.approx(0.0, abs=0.03)


def test_no_particle_through_a_wall(settled):
    s = settled
    # the floor's face is at z = 0, the side walls' at x, y = 0 and L
    assert s["zmin"].min() >= -1e-6 * s["d"]  # round-off of the wall guard, which puts particles on the face
    assert s["xy_out"] == 0


def test_kinetic_energy_does_not_grow(settled):
    s = settled
    ke = s["ke"]
    third = len(ke) // 3
    mid, last = ke[third:2 * third].mean(), ke[2 * third:].mean()
    # the initial cubic lattice relaxes into a disordered packing in the first ~0.4 s and the
    # released potential energy becomes particle-scale noise (neighbour velocities are
    # uncorrelated); after that the motion must not grow: the last third may not exceed the
    # middle third (10 % allowance for the sampling noise of 50 samples per third)
    assert last < 1.10 * mid, f"KE middle {mid:.3e} J, last {last:.3e} J"
    # and it stays small: rms speed below 10 % of the shallow-water wave speed sqrt(g H)
    # (measured: about 5 %, MPS's known particle noise at H/d = 16)
    mass = s["cfg"].fluid.density * s["d"] ** 3 * np.sum(s["kind"] == Kind.FLUID)
    v_rms = np.sqrt(2 * ke[2 * third:].max() / mass)
    assert v_rms < 0.10 * np.sqrt(9.81 * s["cfg"].scene.depth), f"v_rms = {v_rms:.3f} m/s"
