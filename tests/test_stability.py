"""Hard cases: the surge hitting the far wall, a too-large dt cap, and the NaN guard."""

import math

import numpy as np
import pytest

from tmps.app import runner, scene
from tmps.errors import StabilityError
from tmps.simulation import Simulation


@pytest.mark.slow
def test_surge_hits_far_wall_and_stays_in_the_tank(tmp_path):
    sc = scene.load("dam_break")
    cfg = sc.config("wall", [{"output": {"vtu": False}}])
    info = runner.run(sc, cfg, tmp_path, progress=False)
    s = info["summary"]
    # the run finished at t_end, and the surge reached the far wall (Z = tank_length / a)
    assert info["status"] == "finished"
    assert info["t"] == pytest.approx(cfg.run.t_end)
    series = (tmp_path / "series.csv").read_text().splitlines()
    Z = np.array([float(r.split(",")[3]) for r in series[1:]])
    assert Z.max() >= cfg.scene.tank_length / cfg.scene.column_width - 0.1
    # every fluid particle stayed inside the tank's faces through the impact and run-up (spray
    # thrown over the walls' top is behind no face: with the rate-form compressibility a pair of
    # particles left over the far wall at t = 0.43 s, to 4.5 a over walls 4 a high, 2026-12-18)
    assert s["max_outside"] == 0


@pytest.mark.slow
def test_too_large_dt_cap_is_limited_by_courant_and_force(tmp_path):
    from tmps.bench.common import on_global_defaults

    sc = scene.load("dam_break")  # on the global defaults (C = 0.2), not the dam break's fast set
    cfg = sc.config("ci", [on_global_defaults({"numerics": {"dt_max": 0.5}, "run": {"t_end": 0.1},
                                               "output": {"vtu": False}}, sc.module)])
    with Simulation(cfg, sc.build(cfg)) as sim:
        d = sim.derived
        # at rest only the body-force limit k sqrt(d/|g|) binds: dt_max = 0.5 s is ignored
        assert sim.dt == pytest.approx(d.dt_force)
        worst = 0.0
        while sim.t < cfg.run.t_end:
            info = sim.advance()
            worst = max(worst, info["courant"])
            assert math.isfinite(info["vmax"])
            assert info["dt"] <= max(d.dt_force, cfg.numerics.courant * d.d / max(info["vmax"], 1e-12)) * 1.0001
        # the step that follows a speed-up may overshoot C = 0.2 a little, never the guard's 1
        assert worst < 0.5


@pytest.mark.slow
def test_the_pressure_limit_reads_this_steps_pressure_acceleration():
    # health() reports the water's largest |grad p| / rho of the step (the gradient the correction
    # applied), and the next step is held to k_p sqrt(d / a_p) when that is the tightest limit: on the
    # peer tank's fastest setting the Courant limit alone let a run-up particle jump from 3.9 to 6 m/s
    # in one 2.06 ms step (Courant 1.23, the guard's stop) after its pressure acceleration had climbed
    # from 450 to 2400 m/s^2 over five steps (docs/performance.md, "The pressure limit")
    from tmps.state import Kind

    sc = scene.load("dam_break")
    cfg = sc.config("ci")
    with Simulation(cfg, sc.build(cfg)) as sim:
        d, k = sim.derived.d, cfg.numerics.pressure_number
        for _ in range(5):
            info = sim.advance()
        # the gradient is a work array a sort does not carry: compare on a step with no list build,
        # where it still lines up with the particles
        for _ in range(30):
            builds = sim.neighbors.builds
            info = sim.advance()
            if sim.neighbors.builds == builds:
                break
        assert sim.neighbors.builds == builds
        a = sim.particles.to_numpy(("acc", "kind"))
        water = a["kind"] == Kind.FLUID
        a_p = np.linalg.norm(a["acc"][water], axis=1).max() / cfg.fluid.density
        assert info["amax"] == pytest.approx(a_p, rel=1e-12) and a_p > 0
        assert sim.dt == pytest.approx(sim.next_dt(info["vmax"], info["amax"]), rel=1e-15)
        # a spike of 1e6 m/s^2 (a pair squeezed at a wall) makes the pressure limit the tightest one
        spike = 1e6
        assert sim.next_dt(info["vmax"], spike) == pytest.approx(k * math.sqrt(d / spike), rel=1e-15)
        assert sim.next_dt(info["vmax"], spike) < sim.next_dt(info["vmax"], 0.0)
        # the dam break's SPS eddy viscosity: the step's largest new nu_t (the one the next step
        # reads) is the largest in dyn.nu_t, and the viscous limit k d^2 / (nu + nu_t) reads it; at
        # nu_t = 1 m^2/s (a thousand times the surge's) it is the tightest limit
        nu_t = sim.particles.to_numpy(("nu_t",))["nu_t"]
        assert info["nu_t_max"] == pytest.approx(nu_t.max(), rel=1e-12) and nu_t.max() > 0
        assert sim.dt == pytest.approx(sim.next_dt(info["vmax"], info["amax"], info["nu_t_max"]), rel=1e-15)
        kv = cfg.numerics.viscous_number
        assert sim.next_dt(info["vmax"], 0.0, 1.0) == pytest.approx(kv * d * d / (cfg.fluid.viscosity + 1.0), rel=1e-15)


def test_nan_stops_with_a_clear_message():
    sc = scene.load("dam_break")
    cfg = sc.config("ci")
    with Simulation(cfg, sc.build(cfg)) as sim:
        sim.advance()
        a = sim.particles.to_numpy(("v", "kind"))
        k = int(np.argmax(a["kind"] == 0))
        v = sim.particles.dyn.v.to_numpy()
        v[k] = np.nan
        sim.particles.dyn.v.from_numpy(v)
        with pytest.raises(StabilityError, match=r"non-finite state at step 2, t = .* particle id \d+"):
            sim.advance()


@pytest.mark.slow
def test_cg_not_converging_stops_the_run():
    sc = scene.load("dam_break")
    cfg = sc.config("ci", [{"numerics": {"cg_max_iter": 2}}])  # the first solve needs about 30
    with Simulation(cfg, sc.build(cfg)) as sim:
        with pytest.raises(StabilityError, match=r"pressure CG did not converge at step 1.*cg_max_iter = 2"):
            sim.advance()


@pytest.mark.slow
def test_water_squeezed_into_the_side_gap_stays_bounded():
    # The peer tank at its own 10 mm: the 0.30 m column in the 0.31 m tank leaves a one-spacing
    # gap at the y = 0.31 wall, into which the collapsing water is squeezed. With the lean set at
    # Courant 0.5 and the 1e-5 stop, a pair there met at 0.10 d (the correction sent one in at
    # 1.9 m/s from 0.31 d), and with the gradient's 1/r^2 pair term uncapped
    # (numerics.gradient_floor = 0) the pair shot a particle through the side wall at 37.6 m/s:
    # the run stopped at step 31, t = 0.061 s (this host, 2026-12-18). With the floor (the
    # default, 0.5 d) the top speed peaks at 3.0 m/s by step 27 and falls. The bound: twice the
    # speed of a fall from the column's top, 2 sqrt(2 g 0.6 m) = 6.9 m/s; the surge's front
    # runs at 2 sqrt(g H) = 4.9 m/s only once the column has fallen (t ~ 0.3 s), so at t < 0.08 s
    # a particle past 6.9 m/s was thrown by a pair, not by the flow.
    from tmps.bench.common import on_global_defaults

    sc = scene.load("dam_break")  # the lean set on the global defaults, as measured
    cfg = sc.config("peer", [on_global_defaults({"numerics": {"courant": 0.5, "re_laplacian": 2.1,
                                                              "cg_compression": 1e-5},
                                                 "output": {"vtu": False}}, sc.module)])
    assert cfg.numerics.gradient_floor == 0.5
    bound = 2 * math.sqrt(2 * 9.81 * cfg.scene.column_height)
    with Simulation(cfg, sc.build(cfg)) as sim:
        top = [sim.advance()["vmax"] for _ in range(40)]  # the guard would raise on an escape
    assert sim.t < 0.08
    assert max(top) < bound, f"top speed {max(top):.3g} m/s at step {int(np.argmax(top)) + 1}"
    assert max(top) > 2.0  # the squeeze happened: the gap's water runs up the wall at 2-3 m/s


@pytest.mark.slow
def test_water_thrown_out_of_the_box_stops_the_run_or_is_deleted_and_booked(tmp_path):
    # gravity turned upward (+30 m/s^2) throws the hydrostatic tank's water out of its open top and
    # out of the domain box: with domain.escape = stop (the default) the run stops naming it; with
    # delete it goes on, every particle that left is booked (series.csv and run.json), and the
    # water's books close: the particles left are the initial ones less the escaped
    from tmps.app import runner, scene
    from tmps.errors import StabilityError
    from tmps.io.output import read_series

    sc = scene.load("hydrostatic")
    up = {"physics": {"gravity": [0.0, 0.0, 30.0]}, "run": {"t_end": 0.12}, "output": {"vtu": False}}
    with pytest.raises(StabilityError, match="left the domain"):
        runner.run(sc, sc.config("ci", [up]), tmp_path / "stop", progress=False)
    info = runner.run(sc, sc.config("ci", [up, {"domain": {"escape": "delete"}}]), tmp_path / "delete", progress=False)
    assert info["status"] == "finished"
    gone = info["escaped"]["water"]
    assert gone > 100 and info["escaped"]["water_volume_m3"] == pytest.approx(gone * 0.01 ** 3)
    s = read_series(tmp_path / "delete" / "series.csv")
    assert s["escaped_water"][-1] <= gone and np.all(np.diff(s["escaped_water"]) >= 0)
    assert info["particles"]["fluid"] - gone > 0
