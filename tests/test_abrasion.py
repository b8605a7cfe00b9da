"""The wear footprint of eqs. 13-14 on a flat bed (kernels of tmps.bed.abrasion, no flow)."""

import numpy as np
import pytest

from tmps.bed import abrasion
from tmps.bed import mesh as bedmesh
from tmps.state import Kind

from helpers import make_cfg
from tmps.simulation import Layout, Simulation

D = 0.01
M = 11  # an 11 x 11 surface, one wall and one dummy layer beneath


def _bed_layout():
    ax = (np.arange(M) - M // 2) * D
    gx, gy = np.meshgrid(ax, ax, indexing="ij")
    top = np.stack([gx.ravel(), gy.ravel(), np.full(M * M, -0.5 * D)], 1)
    below = top - [0, 0, D]
    x = np.concatenate([top, below])
    kind = np.concatenate([np.full(M * M, Kind.WALL), np.full(M * M, Kind.DUMMY)]).astype(np.int32)
    normal = np.tile([0.0, 0.0, 1.0], (len(x), 1))
    return Layout(x=x, kind=kind, normal=normal, lo=(-0.1, -0.1, -0.1), hi=(0.1, 0.1, 0.1),
                  erodible=np.arange(len(x)) < M * M, spare_bodies=4)


def _hit(impulses, cls=8, **numerics):
    """One step of impacts: gravel k hits surface particle ``centre`` with impulse impulses[k]."""
    lay = _bed_layout()
    x = lay.x.copy()
    centre = (M * M) // 2
    with Simulation(make_cfg(numerics={"spacing": D, **numerics}), lay) as sim:
        parts, bodies, bed = sim.particles, sim.bodies, sim.bed
        ids = parts.to_numpy(("id",))["id"]
        for k, J in enumerate(impulses):
            bodies.info.alive[k] = 1
            bodies.info.cls[k] = cls
            bodies.log.hit[k] = int(np.nonzero(ids == centre)[0][0])  # the hit particle's array index
            bodies.log.impulse[k] = J
            bodies.log.closed[k], bodies.log.event_impulse[k] = 1, bodies.log.impulse[k]  # a collision closes
            bodies.log.event_hit[k] = int(ids[bodies.log.hit[k]])  # on the wall particle it hit (id)
        bodies.used = len(impulses)
        ab = sim.cfg.abrasion
        bed.apply(parts, bodies, ab, D)
        out = bed.to_numpy()
        a = parts.to_numpy(("x", "id", "normal"))
        order = np.argsort(a["id"])
        out["particles"], out["normals"] = a["x"][order], a["normal"][order]
        out["members"] = bed.members.to_numpy()[:bed.slots]
    out["x_start"], out["centre"], out["alpha"] = x, centre, ab.alpha
    return out


def test_single_impact_footprint_follows_eq_14():
    J = 0.05  # kg m/s
    out = _hit([J])
    peak = out["alpha"] * J * D  # eq. 13: alpha_abr M |u' - u| d
    r = np.linalg.norm(out["x0"] - out["x0"][out["centre"]], axis=1) / D
    expect = np.where(r <= 3.1, peak * np.exp(-0.5 * r * r), 0.0)
    # the footprint is eq. 14 to round-off, including the cut-off: r = 3 d is in, r = sqrt(10) d out
    assert np.allclose(out["wear"], expect, rtol=1e-12, atol=1e-18)
    assert out["wear"][np.argmin(np.abs(r - 3.0))] > 0 and out["wear"][np.argmin(np.abs(r - np.sqrt(10)))] == 0
    assert out["wear"].argmax() == out["centre"]
    # the worn volume is the sum of the slots' wear times their area d^2
    vol = D * D * out["wear"].sum()
    assert vol == pytest.approx(D * D * expect.sum(), rel=1e-12)


def test_footprint_reaches_past_a_short_neighbour_list():
    # the 2.1 d Laplacian with the default 0.2 d skin: a neighbour list of 2.3 d, short of the
    # footprint's 3.1 d; the partners come from the slots' positions, so eq. 14 holds to its cut-off
    J = 0.05
    out = _hit([J], re_laplacian=2.1)
    r = np.linalg.norm(out["x0"] - out["x0"][out["centre"]], axis=1) / D
    expect = np.where(r <= 3.1, out["alpha"] * J * D * np.exp(-0.5 * r * r), 0.0)
    assert np.allclose(out["wear"], expect, rtol=1e-12, atol=1e-18)
    assert np.sum((r > 2.3) & (out["wear"] > 0)) == np.sum((r > 2.3) & (r <= 3.1))  # the slots past 2.3 d


def test_slot_partners_match_brute_force():
    # a jittered, curved 24 x 24 sheet at spacing 1 and a few strays; radius 3.1 (the footprint's)
    rng = np.random.default_rng(7)
    u, v = np.meshgrid(np.arange(24.0), np.arange(24.0), indexing="ij")
    sheet = np.stack([u.ravel(), v.ravel(), 0.02 * (v.ravel() - 12) ** 2], 1) + rng.normal(0, 0.05, (576, 3))
    x = np.concatenate([sheet, rng.uniform(-5, 30, (20, 3))])
    count, table = abrasion.slot_partners(x, 3.1)
    dist = np.linalg.norm(x[:, None] - x[None], axis=2)
    for s in range(len(x)):  # brute force, slot by slot (596 slots)
        want = [s] + [t for t in np.nonzero(dist[s] <= 3.1)[0] if t != s]
        assert table[s, :count[s]].tolist() == want
        assert np.all(table[s, count[s]:] == -1)
    # a pair exactly at the radius counts (<=), as eq. 14's cut-off does
    c, t = abrasion.slot_partners(np.array([[0.0, 0, 0], [3.0, 0, 0], [6.5, 0, 0]]), 3.0)
    assert c.tolist() == [2, 2, 1] and t[0, :2].tolist() == [0, 1]


@pytest.mark.slow
def test_double_impulse_doubles_the_wear_and_classes_sum_to_total():
    one, two = _hit([0.05]), _hit([0.10])
    # eq. 13 is linear in M (u' - u): twice the mass at the same speed, twice the depth
    assert two["wear"].max() == pytest.approx(2 * one["wear"].max(), rel=1e-12)
    both = _hit([0.05, 0.05], cls=32)
    assert np.allclose(both["wear_class"].sum(axis=1), both["wear"], rtol=1e-12)
    assert both["class_impacts"][abrasion.CLASS_INDEX[32]] == 2
    assert both["class_impulse"][abrasion.CLASS_INDEX[32]] == pytest.approx(0.1)


def test_a_collision_of_several_steps_wears_once_by_its_whole_impulse():
    # eq. 13 is the impulse of a collision, M |u' - u| from its first touch to the end of its
    # rebound: a collision of three steps of repulsion wears once, when it closes, by the sum of
    # the three; the steps of contact are booked apart (Fig. 7 per collision and per step)
    from tmps.bed.abrasion import bed_summary

    lay = _bed_layout()
    centre = (M * M) // 2
    with Simulation(make_cfg(numerics={"spacing": D}), lay) as sim:
        parts, bodies, bed = sim.particles, sim.bodies, sim.bed
        ids = parts.to_numpy(("id",))["id"]
        at = int(np.nonzero(ids == centre)[0][0])
        bodies.info.alive[0], bodies.info.cls[0], bodies.used = 1, 8, 1
        ab = sim.cfg.abrasion
        peaks = []
        # (repulsion impulse this step, the collision closes this step with this impulse)
        for J, closed in ((0.01, 0.0), (0.02, 0.0), (0.03, 0.0), (0.0, 0.06), (0.04, 0.0), (0.0, 0.04)):
            bodies.log.hit[0] = at if J > 0 else -1
            bodies.log.impulse[0] = J
            bodies.log.closed[0], bodies.log.event_impulse[0], bodies.log.event_hit[0] = int(closed > 0), closed, centre
            bed.apply(parts, bodies, ab, D)
            peaks.append(float(bed.to_numpy()["wear"][centre]))
        s = bed_summary(bed.to_numpy(), D)["classes"]["8"]
    # nothing wears while the collision goes on; each wears alpha_abr J d once, when it closes
    assert peaks[:3] == [0.0, 0.0, 0.0] and peaks[4] == peaks[3]
    assert peaks[3] == pytest.approx(ab.alpha * 0.06 * D, rel=1e-12)
    assert peaks[5] == pytest.approx(ab.alpha * 0.10 * D, rel=1e-12)
    assert (s["impacts"], s["contacts"]) == (4, 2)
    assert s["mean_impulse"] == pytest.approx(0.10 / 4, rel=1e-12)
    assert s["mean_impulse_per_contact"] == pytest.approx(0.10 / 2, rel=1e-12)


def test_energy_model_wears_sklar_and_dietrichs_volume():
    # abrasion.model = energy: one collision of a gravel of mass M that began at normal velocity
    # u_n erodes F (1/2) M u_n^2 / eps_v, eps_v = k_v sigma_T^2 / (2 Y), spread by eq. 14: the
    # bed's worn volume (sum of wear times d^2) is that volume to round-off
    from tmps.bed.abrasion import volumetric_energy

    lay = _bed_layout()
    centre = (M * M) // 2
    mass, un = 0.17, -0.8  # kg, m/s
    cfg = make_cfg(numerics={"spacing": D}, abrasion={"model": "energy", "time_factor": 7200.0})
    with Simulation(cfg, lay) as sim:
        parts, bodies, bed, ab = sim.particles, sim.bodies, sim.bed, sim.cfg.abrasion
        bodies.info.alive[0], bodies.info.cls[0], bodies.info.mass[0], bodies.used = 1, 81, mass, 1
        bodies.log.closed[0], bodies.log.event_impulse[0], bodies.log.event_un[0] = 1, 0.3, un
        bodies.log.event_hit[0] = centre
        bed.apply(parts, bodies, ab, D)
        out = bed.to_numpy()
    eps_v = ab.abrasion_coefficient * ab.tensile_strength ** 2 / (2 * ab.youngs_modulus)
    assert volumetric_energy(ab) == pytest.approx(eps_v, rel=1e-15)
    want = ab.time_factor * 0.5 * mass * un * un / eps_v
    assert D * D * out["wear"].sum() == pytest.approx(want, rel=1e-12)
    # the footprint's shape is eq. 14's, its peak at the collision's wall particle
    r = np.linalg.norm(out["x0"] - out["x0"][centre], axis=1) / D
    shape = np.where(r <= 3.1, np.exp(-0.5 * r * r), 0.0)
    assert np.allclose(out["wear"], out["wear"][centre] * shape, rtol=1e-12, atol=1e-18)


def test_no_impact_no_wear():
    out = _hit([0.0])
    assert not out["wear"].any() and np.array_equal(out["particles"], out["x_start"])


def test_columns_move_together_and_keep_their_spacing():
    out = _hit([0.05])
    x0, x1 = out["x_start"], out["particles"]
    n = M * M
    # every column is the surface particle and the dummy beneath it
    assert np.all(out["members"] == 2)
    # each column (surface particle and the dummy beneath) moved down by its slot's wear ...
    assert np.allclose(x0[:n, 2] - x1[:n, 2], out["wear"], rtol=1e-12, atol=1e-18)
    assert np.allclose(x0[n:, 2] - x1[n:, 2], out["wear"], rtol=1e-12, atol=1e-18)
    # ... so the layer spacing is still exactly d and nothing moved sideways
    assert np.allclose(x1[:n, 2] - x1[n:, 2], D, rtol=0, atol=1e-15)
    assert np.array_equal(x0[:, :2], x1[:, :2])


def test_normals_follow_the_worn_surface():
    out = _hit([0.05])
    n, c = out["normal"], out["centre"]
    east = c + M  # the slot one spacing in +x of the impact
    # the crater's floor faces up, its flanks lean toward the centre, all normals stay unit
    assert n[c] == pytest.approx([0, 0, 1], abs=1e-9)
    assert n[east][0] < -1e-3 and abs(n[east][1]) < 1e-9
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    # every member of the column takes the slot's normal (the repulsion and the guard push along the bed)
    assert np.allclose(out["normals"][east + M * M], n[east], atol=1e-12)


def test_frame_fit_is_exact_for_a_planar_wear():
    # a wear growing linearly in x and y tilts the surface x0 - w n0 into a plane of normal
    # (n0 + grad w) / |.|: the least-squares fit reproduces it to round-off, edges and corners included
    lay = _bed_layout()
    with Simulation(make_cfg(numerics={"spacing": D}), lay) as sim:
        bed = sim.bed
        x0 = bed.x0.to_numpy()[:bed.slots]
        g = np.array([0.03, -0.02, 0.0])
        w = 1e-4 + x0 @ g
        bed.wear.from_numpy(w)
        abrasion.reframe(bed.slots, bed.x0, bed.n0, bed.normal, bed.wear, bed.partners, bed.npartners,
                         sim.cfg.abrasion.frame_radius * D)
        n = bed.normal.to_numpy()[:bed.slots]
    expect = (np.array([0, 0, 1.0]) + g) / np.linalg.norm([0, 0, 1.0] + g)
    assert np.allclose(n, expect, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_stream_of_impacts_keeps_the_bed_valid():
    # the hard case: 3000 impacts on one spot (jittered over the 3 x 3 slots around it, as a stream of
    # single-particle gravel would land) dig a crater many spacings deep; the bed mesh keeps every
    # triangle facing up and of finite area, and no column member passes through the one below it
    from tmps.bed import mesh as bedmesh

    lay = _bed_layout()
    rng = np.random.default_rng(7)
    centre = (M * M) // 2
    spots = centre + np.array([-M - 1, -M, -M + 1, -1, 0, 1, M - 1, M, M + 1])
    # the paper's alpha_abr = 2 s/(kg m): the deep crater the bed's mechanics must survive
    with Simulation(make_cfg(numerics={"spacing": D}, abrasion={"alpha": 2.0}), lay) as sim:
        parts, bodies, bed, ab = sim.particles, sim.bodies, sim.bed, sim.cfg.abrasion
        ids = parts.to_numpy(("id",))["id"]
        index = np.argsort(ids)  # particle id -> array index (nothing reorders here)
        bodies.info.alive[0] = 1
        bodies.info.cls[0] = 1
        bodies.used = 1
        for k in range(3000):
            bodies.log.hit[0] = int(index[spots[rng.integers(len(spots))]])
            bodies.log.impulse[0] = 4e-3 * rng.uniform(0.5, 1.5)  # peak 0.008 d per impact
            bodies.log.closed[0], bodies.log.event_impulse[0] = 1, bodies.log.impulse[0]  # a collision closes
            bodies.log.event_hit[0] = int(ids[bodies.log.hit[0]])  # on the wall particle it hit (id)
            bed.apply(parts, bodies, ab, D)
        state = bed.to_numpy()
        x = parts.to_numpy(("x", "id"))
        x = x["x"][np.argsort(x["id"])]
    n = M * M
    assert state["wear"].max() > 8 * D  # a crater deeper than 8 spacings (measured 9.1 d)
    f = bedmesh.oriented_faces(state["uv"], state["x0"], state["n0"])
    q = bedmesh.quality(state["x"], f, state["n0"])
    assert q["flipped"] == 0 and q["degenerate"] == 0 and q["triangles"] == 2 * (M - 1) ** 2
    # each dummy stays exactly d below its surface particle, straight beneath it
    assert np.allclose(x[:n] - x[n:], [0, 0, D], rtol=0, atol=1e-12)
    assert np.all(np.isfinite(state["normal"])) and np.all(state["normal"][:, 2] > 0)


@pytest.mark.slow
def test_bed_survives_checkpoint_and_restore(tmp_path):
    from tmps.io import checkpoint

    lay = _bed_layout()
    cfg = make_cfg(numerics={"spacing": D})
    with Simulation(cfg, lay) as sim:
        ids = sim.particles.to_numpy(("id",))["id"]
        sim.bodies.info.alive[0] = 1
        sim.bodies.info.cls[0] = 32
        sim.bodies.log.hit[0] = int(np.nonzero(ids == (M * M) // 2 + 3)[0][0])
        sim.bodies.log.impulse[0] = 0.05
        sim.bodies.log.closed[0], sim.bodies.log.event_impulse[0] = 1, sim.bodies.log.impulse[0]  # a collision closes
        sim.bodies.log.event_hit[0] = int(ids[sim.bodies.log.hit[0]])  # on the wall particle it hit (id)
        sim.bodies.used = 1
        ab = cfg.abrasion
        sim.bed.apply(sim.particles, sim.bodies, ab, D)
        sim.bodies.used = 0
        before = sim.bed.to_numpy()
        path = checkpoint.save(tmp_path, sim, {}, keep=1)
    with Simulation(cfg, _bed_layout()) as sim:
        sim.restore(checkpoint.load(path))
        after = sim.bed.to_numpy()
        normals = sim.particles.to_numpy(("normal", "id"))
    # the wear, its frame and the per-class books come back exactly (a file round trip of the arrays)
    for key in ("x", "x0", "n0", "normal", "wear", "wear_class", "impacts", "class_impulse", "class_impacts"):
        assert np.array_equal(before[key], after[key]), key
    # and the particles' normals (the worn frame) with them
    k = np.nonzero(normals["id"] == (M * M) // 2 + 4)[0][0]
    assert np.array_equal(normals["normal"][k], after["normal"][(M * M) // 2 + 4])


def test_wearing_through_the_box_stops_the_run():
    from tmps.errors import StabilityError
    from tmps.step import _bed_guard, _pit_hint

    lay = _bed_layout()  # the box ends 0.085 m = 8.5 d below the bed's dummies
    # the paper's alpha_abr = 2 s/(kg m), read in SI units: centimetres a collision
    with Simulation(make_cfg(numerics={"spacing": D}, abrasion={"alpha": 2.0}), lay) as sim:
        ids = sim.particles.to_numpy(("id",))["id"]
        sim.bodies.info.alive[0] = 1
        sim.bodies.info.cls[0] = 81
        sim.bodies.log.hit[0] = int(np.nonzero(ids == (M * M) // 2)[0][0])
        ab = sim.cfg.abrasion
        # 4 kg m/s -> 2.0 x 4 x d = 8 d: still inside; a second impact passes the box
        sim.bodies.log.impulse[0] = 4.0
        sim.bodies.log.closed[0], sim.bodies.log.event_impulse[0] = 1, sim.bodies.log.impulse[0]  # a collision closes
        sim.bodies.log.event_hit[0] = int(ids[sim.bodies.log.hit[0]])  # on the wall particle it hit (id)
        sim.bodies.used = 1
        assert _pit_hint(sim) == ""  # an unworn bed is no way out of the domain
        sim.bed.apply(sim.particles, sim.bodies, ab, D)
        _bed_guard(sim)
        # a pit 8 d deep: particles that leave the domain now are told of it (a channel run at
        # that alpha stopped so once, a column worn 10 d by t = 1.0 s)
        assert "worn 8 d" in _pit_hint(sim) and "abrasion.alpha = 2" in _pit_hint(sim)
        sim.bed.apply(sim.particles, sim.bodies, ab, D)
        with pytest.raises(StabilityError, match=r"bed wore through the domain box.*abrasion.alpha"):
            _bed_guard(sim)


def test_concave_channel_bed_has_whole_columns_along_its_normals():
    from tmps.boundaries import geometry

    d, width, dip, dip_w = 0.02, 0.3, 0.04, 0.24
    x, kind, normal, top, uv = geometry.channel_bed((0.0, 0.2), width, d, dip=dip, dip_width=dip_w)
    wx, wk, wn = geometry.side_walls((0.0, 0.2), width, (-0.1, 0.1), d)
    lay = Layout(x=np.concatenate([x, wx]), kind=np.concatenate([kind, wk]), normal=np.concatenate([normal, wn]),
                 lo=(-0.1, -0.1, -0.2), hi=(0.3, 0.4, 0.2), erodible=np.concatenate([top, np.zeros(len(wx), bool)]),
                 bed_uv=uv)
    with Simulation(make_cfg(numerics={"spacing": d}), lay) as sim:
        b = sim.bed.to_numpy()
    # every slot owns its wall particle and both dummies beneath it along its tilted normal, and
    # nothing of the side walls (the claim is along each slot's own normal, within d/2 sideways)
    assert np.all(b["members"] == 3)
    # the surface is the parabola d/2 below the face, deepest at the centre, flat outside the dip
    y = b["x0"][:, 1] + 0.5 * d * b["n0"][:, 1]  # back on the face along the normal
    face = b["x0"][:, 2] + 0.5 * d * b["n0"][:, 2]
    assert np.allclose(face, -geometry.section_depth(y, width, dip, dip_w), atol=1e-12)
    # normals: unit, up, leaning toward the centre line on the dip's flanks, vertical outside it
    n = b["n0"]
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0) and np.all(n[:, 2] > 0)
    off = b["x0"][:, 1] - 0.5 * width
    flank = (np.abs(off) > d) & (np.abs(off) < 0.5 * dip_w)
    assert np.all(np.sign(n[flank, 1]) == -np.sign(off[flank]))
    assert np.allclose(n[np.abs(off) > 0.5 * dip_w + d], [0, 0, 1])


@pytest.mark.slow
def test_a_stream_of_gravel_on_one_spot_keeps_the_bed_valid():
    # the physical hard case: single-particle gravel dropped one after another onto one spot of a dry,
    # tilted bed (they bounce, slide off downslope and leave through a sink) until thousands of
    # repulsion impacts have hit the same few slots; the mesh stays valid, every column keeps its
    # members exactly d apart along its normal, and no gravel particle ever gets behind the bed face
    import math

    from tmps.boundaries import geometry
    from tmps.boundaries.feeder import GravelFeeder

    d, W, L, slope = 0.02, 0.1, 0.4, 0.3
    bx, bk, bn, top, uv = geometry.channel_bed((0.0, L + 4 * d), W, d)
    sx, sk, sn = geometry.side_walls((0.0, L + 4 * d), W, (-3 * d, 0.1), d)
    feeder = GravelFeeder(rate=50 * d ** 3, shares={1: 1.0}, d=d, entry_x=0.05, y_points=[0.5 * W],
                          z_of=lambda c: 0.5 * d + 0.03, velocity=(0.0, 0.0, -0.5))
    n_wall = len(bx) + len(sx)
    lay = Layout(x=np.concatenate([bx, sx]), kind=np.concatenate([bk, sk]), normal=np.concatenate([bn, sn]),
                 lo=(-0.1, -0.1, -0.3), hi=(L + 0.2, W + 0.1, 0.3), erodible=np.concatenate([top, np.zeros(len(sx), bool)]),
                 bed_uv=uv, feeder=feeder, sinks=[((L, -1.0, -1.0), (9.0, 9.0, 9.0))], spare_bodies=700,
                 spare_particles=700)
    th = math.atan(slope)
    # the paper's alpha_abr = 2 s/(kg m): wear past a spacing, the hard case for the columns and mesh;
    # every return to the bed counts (the sliding grains' slow ones too), so the spot takes its
    # thousands of hits in a few simulated seconds
    cfg = make_cfg(numerics={"spacing": d}, physics={"gravity": [9.81 * math.sin(th), 0, -9.81 * math.cos(th)]},
                   abrasion={"alpha": 2.0}, solid={"impact_threshold": 0.0})
    lowest = np.inf
    with Simulation(cfg, lay) as sim:
        while sim.t < 8.0 and sim.bed.impacts.to_numpy().sum() < 2000:
            sim.advance()
            if sim.step % 10 == 0:
                a = sim.particles.to_numpy(("x", "kind"))
                xs = a["x"][a["kind"] == Kind.SOLID]
                if len(xs):
                    lowest = min(lowest, float((xs[:, 2]).min()))
        state = sim.bed.to_numpy()
        a = sim.particles.to_numpy(("x", "id"))
        x = a["x"][np.argsort(a["id"])][:n_wall]
    hits = state["impacts"]
    assert hits.sum() >= 2000, hits.sum()  # thousands of collisions ...
    # ... the deepest wear under the entry point, where the first and hardest collisions land
    # (a fall of 3 cm at 0.5 m/s; measured 3.1 d), and downslope, where the gravel arrives after
    # bouncing and sliding with less normal speed, less: the deepest beyond 10 d from the entry at
    # most half the entry's (measured 0.72 d, a quarter; the bounces differ from run to run)
    entry = np.array([0.05, 0.5 * W])
    assert np.linalg.norm(state["x0"][np.argmax(state["wear"]), :2] - entry) <= d + 1e-12
    assert state["wear"].max() > d
    r = np.linalg.norm(state["x0"][:, :2] - entry, axis=1)
    assert state["wear"][r > 10 * d].max() < 0.5 * state["wear"].max()
    f = bedmesh.oriented_faces(state["uv"], state["x0"], state["n0"])
    q = bedmesh.quality(state["x"], f, state["n0"])
    assert q["flipped"] == 0 and q["degenerate"] == 0
    m = len(top) // 3  # three layers, the surface first: each column stays exactly d apart
    assert np.allclose(x[:m] - x[m:2 * m], [0, 0, d], atol=1e-12) and np.allclose(x[m:2 * m] - x[2 * m:3 * m], [0, 0, d], atol=1e-12)
    # no gravel centre below the worn bed face at the spot (the face is d/2 above the surface particles)
    assert lowest > -state["wear"].max() - 1e-9, (lowest, state["wear"].max())


@pytest.mark.slow
def test_a_gravel_resting_on_the_bed_wears_it_no_more():
    # a class-8 gravel set down on the bed in still water settles within a few tenths of a second
    # (it rattles first: measured 95 collisions in 0.45 s, each of its small rebounds one); once it
    # rests, its steps of contact go on (the repulsion holds it up every step) but open no
    # collision, so the bed's wear stays as it is to the bit. Every return counts here
    # (solid.impact_threshold = 0), so that the rattle wears first; at the default threshold its
    # slow returns are no collisions at all
    from tmps.app import scene

    sc = scene.load("gravel_drop")
    cfg = sc.config("class8", [{"scene": {"release_height": 0.0, "depth": 0.08}, "run": {"t_end": 0.8},
                               "solid": {"impact_threshold": 0.0}}])
    with Simulation(cfg, sc.build(cfg)) as sim:
        while sim.t < 0.55:
            sim.advance()
        before = sim.bed.to_numpy()
        while sim.t < 0.8:
            sim.advance()
        after = sim.bed.to_numpy()
    steps = int(after["class_impacts"].sum() - before["class_impacts"].sum())
    assert steps > 200  # in contact nearly every one of the 250 steps
    assert after["class_contacts"].sum() == before["class_contacts"].sum()
    assert np.array_equal(after["wear"], before["wear"]) and before["wear"].max() > 0


@pytest.mark.slow
def test_a_gravel_set_down_on_the_bed_makes_no_collision_at_the_default_threshold():
    # the same class-8 gravel set down on the bed: its rattle returns to the bed at a few cm/s, far
    # under 0.2 of its settling velocity (about 0.7 m/s at d = 1 cm), so none of its contacts is a
    # collision and the bed does not wear; a drop from 3 cm (about 0.5 m/s at impact) is one
    from tmps.app import scene

    sc = scene.load("gravel_drop")
    worn = {}
    for h in (0.0, 0.03):
        cfg = sc.config("class8", [{"scene": {"release_height": h, "depth": 0.08}, "run": {"t_end": 0.4}}])
        with Simulation(cfg, sc.build(cfg)) as sim:
            while sim.t < 0.4 - 1e-9:
                sim.advance()
            a = sim.bed.to_numpy()
            worn[h] = (int(a["class_contacts"].sum()), int(a["class_impacts"].sum()), float(a["wear"].max()))
    assert worn[0.0][1] > 100 and worn[0.0][0] == 0 and worn[0.0][2] == 0.0  # in contact, no collision
    assert worn[0.03][0] >= 1 and worn[0.03][2] > 0.0


def test_sklar_dietrich_estimate_has_the_published_form():
    # eq. 24 of Sklar & Dietrich (2004): linear in Y, as 1/(k_v sigma_T^2), zero where the grains
    # rest (tau* <= tau*_c), are suspended (u* >= w_f) or cover the bed (q_s >= q_t), and largest
    # at half the transport capacity (q_s (1 - q_s / q_t) peaks there)
    from tmps.bed.estimates import sklar_dietrich

    base = dict(D=0.05, u_star=0.2, w_f=0.9, rho_s=2650.0, rho=1000.0, g=9.81, youngs_modulus=3e10,
                tensile_strength=3.5e6, k_v=1e5)
    q_t = sklar_dietrich(q_s=0.0, **base)["q_t"]
    rate = lambda **kw: sklar_dietrich(**{"q_s": 0.3 * q_t, **base, **kw})["E"]
    e = rate()
    assert e > 0
    assert rate(youngs_modulus=6e10) == pytest.approx(2 * e, rel=1e-12)
    assert rate(k_v=2e5) == pytest.approx(e / 2, rel=1e-12)
    assert rate(tensile_strength=7e6) == pytest.approx(e / 4, rel=1e-12)
    assert rate(u_star=0.05) == 0.0 and rate(w_f=0.15) == 0.0
    assert sklar_dietrich(q_s=1.01 * q_t, **base)["E"] == 0.0
    qs = np.linspace(0.01, 0.99, 99) * q_t
    assert abs(qs[int(np.argmax([sklar_dietrich(q_s=q, **base)["E"] for q in qs]))] / q_t - 0.5) < 0.011
    # the value itself: 0.08 R_b g Y / (k_v sigma_T^2) q_s (tau*/tau*_c - 1)^-0.5 (1 - q_s/q_t)(1 - (u*/w_f)^2)^1.5
    tau = 0.2 ** 2 / (1.65 * 9.81 * 0.05)
    want = 0.08 * 1.65 * 9.81 * 3e10 / (1e5 * 3.5e6 ** 2) * 0.3 * q_t * (tau / 0.03 - 1) ** -0.5 * 0.7 * (1 - (0.2 / 0.9) ** 2) ** 1.5
    assert e == pytest.approx(want, rel=1e-12)
