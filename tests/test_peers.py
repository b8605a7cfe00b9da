"""``tmps bench dfsph``'s pieces that need no SPlisHSPlasH: the scene file it writes puts the peer's
water where tmps's own column stands, its rows' child arguments give the row's config, and a
missing ``pysplishsplash`` stops with the install line (no Taichi kernels here)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from tmps.bench import peers
from tmps.bench.common import on_global_defaults
from tmps.bench.rows import TRADEOFF_PEER
from tmps.app import runner, scene
from tmps.cli import _overrides, parser
from tmps.errors import TmpsError
from tmps.state import Kind


def _splishsplash_block(block: dict, d: float) -> np.ndarray:
    """The positions SPlisHSPlasH's fluid block (denseMode 0) fills: a lattice of spacing d = 2 r
    from ``start + d`` to ``end - d`` on each axis (its rule, read off its runs: the bounds
    0 .. 0.31 m gave 0.01 .. 0.30 m, and -0.005 .. 0.305 m gave 0.005 .. 0.295 m, at r = 5 mm)."""
    axes = [np.arange(lo + d, hi - d + 1e-9, d) for lo, hi in zip(block["start"], block["end"])]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def test_dfsph_scene_puts_the_water_where_tmps_does(tmp_path):
    sc = scene.load("dam_break")
    cfg = sc.config("peer")
    d = cfg.numerics.spacing
    layout = sc.build(cfg)
    ours = layout.x[layout.kind == Kind.FLUID]
    walls = layout.x[layout.kind == Kind.WALL]
    s = peers.dfsph_scene(cfg, 0.01, 1e-3, tmp_path / "UnitBox.obj", tmp_path)
    theirs = _splishsplash_block(s["FluidBlocks"][0], d)[:, [0, 2, 1]] - d / 2  # y up -> z up, frame shift
    # the same particles at the same places (the peer case's 54,000), to round-off of the lattices
    assert len(theirs) == len(ours) == 54000
    order = lambda x: x[np.lexsort(np.floor(x / d + 1e-6).T)]  # noqa: E731  (cells of d: no ties)
    assert np.abs(order(theirs) - order(ours)).max() < 1e-9
    # the box's faces are tmps's first wall layer (its boundary particles lie on them): the box,
    # centred on its translation, spans the layer's extent on every axis, lid aside (tmps's is open)
    box = np.array(s["RigidBodies"][0]["scale"])[[0, 2, 1]]
    centre = np.array(s["RigidBodies"][0]["translation"])[[0, 2, 1]] - d / 2
    lo, hi = centre - box / 2, centre + box / 2
    assert np.allclose(lo, walls.min(axis=0), atol=1e-9)
    assert np.allclose(hi[:2], walls.max(axis=0)[:2], atol=1e-9)
    assert hi[2] > ours[:, 2].max()
    # gravity along -y, and the front read below 1.5 d of tmps's floor (2 d of the box's)
    assert s["Configuration"]["gravitation"] == [0.0, -9.81, 0.0]
    assert s["tmps"]["low"] == pytest.approx(2 * d)


def test_the_shared_peer_scene_is_run_as_its_file_says(tmp_path, monkeypatch):
    # the bench runs ../shared/peers/dam_break_peer_dfsph.json with only its end time, the box
    # model's full path and the measuring block set; its fluid block fills the peer case's
    # 30 x 60 x 30 water particles, 10 mm apart, inside a box of tmps's tank length and height
    sc = scene.load("dam_break")
    cfg = sc.config("peer")
    d = cfg.numerics.spacing
    own = __import__("json").loads((peers.peers_dir() / peers.SHARED_SCENE).read_text())
    s = peers.shared_scene(cfg, tmp_path)
    assert s["Configuration"]["stopAt"] == cfg.run.t_end
    s["Configuration"].pop("stopAt")
    assert s["Configuration"] == own["Configuration"] and s["Materials"] == own["Materials"]
    assert s["Configuration"]["boundaryHandlingMethod"] == 2 and s["Configuration"]["cflMethod"] == 0
    body = s["RigidBodies"][0]
    assert Path(body["geometryFile"]).is_file() and body["mapInvert"]
    water = _splishsplash_block(s["FluidBlocks"][0], d)
    assert len(water) == 54000
    assert body["scale"][:2] == pytest.approx([cfg.scene.tank_length, cfg.scene.tank_height])
    # the front, as tmps reads its own: below 1.5 d of the floor face (y = 0 there), plus d/2
    assert s["tmps"]["low"] == pytest.approx(1.5 * d) and s["tmps"]["shift"] == pytest.approx(0.5 * d)
    monkeypatch.setenv("TMPS_PEERS", str(tmp_path))
    with pytest.raises(TmpsError, match="shared peer scene .* is not there; set TMPS_PEERS"):
        peers.peers_dir()


def test_dfsph_scene_rejects_a_bad_setting(tmp_path):
    cfg = scene.load("dam_break").config("peer")
    with pytest.raises(TmpsError, match=r"viscosity = -0.01 m\^2/s \(allowed >= 0\)"):
        peers.dfsph_scene(cfg, -0.01, 1e-3, tmp_path / "b.obj", tmp_path)
    with pytest.raises(TmpsError, match=r"dt_max = 0.0 s \(allowed > 0\)"):
        peers.dfsph_scene(cfg, 0.01, 0.0, tmp_path / "b.obj", tmp_path)


@pytest.mark.parametrize("label", [r[0] for r in TRADEOFF_PEER])
def test_child_args_give_the_rows_config(label):
    """A row run as a child ``tmps run`` gets the config the bench's in-process rows get."""
    sc = scene.load("dam_break")
    over = on_global_defaults(dict(TRADEOFF_PEER)[label], sc.module)
    args = parser().parse_args(runner.run_args("dam_break", "peer", "out", "cpu", over))
    assert sc.config("peer", _overrides(args)) == sc.config("peer", [over, {"output": {"vtu": False}}])


def test_a_missing_wheel_names_the_install(monkeypatch):
    monkeypatch.setattr(importlib.util, "find_spec", lambda name: None)
    with pytest.raises(TmpsError, match="pip install pysplishsplash"):
        peers.find_wheel()


def test_child_env_preloads_the_wheels_gl_pair(tmp_path, monkeypatch):
    """The wheel's own libGLdispatch and libGLX, and only those, go first in LD_PRELOAD."""
    libs = tmp_path / "pysplishsplash.libs"
    libs.mkdir()
    for name in ("libGLdispatch-1.so.0.0.0", "libGLX-2.so.0.0.0", "libGLU-3.so.1", "libgomp-4.so.1"):
        (libs / name).write_text("")
    monkeypatch.setenv("LD_PRELOAD", "/usr/lib/other.so")
    env = peers.child_env(Path(tmp_path))
    assert env["LD_PRELOAD"].split(":") == [str(libs / "libGLdispatch-1.so.0.0.0"), str(libs / "libGLX-2.so.0.0.0"),
                                            "/usr/lib/other.so"]


def test_the_bench_refuses_no_rounds(capsys, tmp_path):
    """``--repeat 0`` stops with the allowed range before anything runs (no record, no summary)."""
    from tmps import cli

    out = tmp_path / "B.md"
    assert cli.main(["bench", "dfsph", "--repeat", "0", "--results", str(tmp_path / "rec"), "--summary", str(out)]) == 2
    assert "--repeat 0: allowed 1 or more rounds" in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "rec").exists()


def test_own_averages_read_splishsplashs_closing_lines():
    """The averages SPlisHSPlasH prints at its end (a log as 2.19.0 writes it) and only those."""
    log = ("Average time: SimStep: 115.527 ms\nAverage time: neighborhood_search: 50.0128 ms\n"
           "Time sum: SimStep: 46000 ms\nAverage number: Time step size: 0.000999996\n"
           "Average number: DFSPH - iterations: 7.66584\nAverage number: DFSPH - iterationsV: 1.10723\n")
    assert peers.own_averages(log) == {"step_ms": 115.527, "neighbour_search_ms": 50.0128, "dt_mean_s": 0.000999996,
                                       "density_iterations": 7.66584, "divergence_iterations": 1.10723}


def test_a_row_on_the_global_defaults_takes_the_scenes_physics_back_too():
    """The dam break's own defaults turn SPS on; a bench row written against the global defaults
    must run without it unless it asks (the rows' labels say what they run)."""
    sc = scene.load("dam_break")
    assert sc.config("peer").physics.turbulence == "sps"
    assert sc.config("peer", [on_global_defaults({}, sc.module)]).physics.turbulence == "none"
    row = dict(TRADEOFF_PEER)["d 10 mm, the fast set without SPS (inviscid)"]
    cfg = sc.config("peer", [on_global_defaults(row, sc.module)])
    assert cfg.physics.turbulence == "none" and cfg.fluid.viscosity == 0.0 and cfg.numerics.courant == 0.8


def test_speedup_table_divides_within_each_round():
    # two rounds of (tmps A, DFSPH, tmps B): each ratio is that round's DFSPH wall over the row's
    # own, so a host twice as slow in round 2 leaves the ratios as they were; a failed run of a
    # row gives "-" for its round, and a round whose DFSPH failed gives no ratio at all
    from tmps.bench.dfsph import speedup_table

    def row(solver, label, wall, failed=False):
        r = {"solver": solver, "label": label, "wall_s": wall}
        return {**r, "failed": "x"} if failed else r

    res = [row("tmps", "A", 20.0), row("dfsph", "D", 30.0), row("tmps", "B", 60.0),
           row("tmps", "A", 40.0), row("dfsph", "D", 60.0), row("tmps", "B", 0.0, failed=True),
           row("tmps", "A", 10.0), row("dfsph", "D", 0.0, failed=True), row("tmps", "B", 5.0)]
    lines = speedup_table(res, 3, 3)
    assert lines[4] == "| A | 1.50x | 1.50x | - | 1.50x |"
    assert lines[5] == "| B | 0.50x | - | - | 0.50x |"
    assert len(lines) == 6
