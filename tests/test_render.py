"""Offscreen rendering of output folders, on both backends (GGUI through lavapipe, and the splatter)."""

import json

import numpy as np
import pytest

from render import api
from render.reader import RenderError, RunFolder
from render.views import make
from tmps import cli
from tmps.app import runner, scene
from tmps.io.output import OutputDir
from tmps.state import Kind, Particles

BACKENDS = ["splat", pytest.param("ggui", marks=pytest.mark.skipif(
    not api.vulkan_available(), reason="no Vulkan driver (CI installs mesa-vulkan-drivers)"))]
SIZE = (320, 240)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("render_run")
    sc = scene.load("dam_break")
    cfg = sc.config("ci", [{"run": {"t_end": 0.04}, "output": {"interval": 0.02}}])
    runner.run(sc, cfg, out, progress=False)
    return out


@pytest.fixture(scope="module")
def gravel_frame(tmp_path_factory):
    """A written frame of a water layer with a gravel cluster resting in it (no solver needed)."""
    root = tmp_path_factory.mktemp("gravel_frame")
    d = 0.01
    ax = (np.arange(30) + 0.5) * d
    water = np.stack(np.meshgrid(ax, ax[:10], ax[:4], indexing="ij"), -1).reshape(-1, 3)
    g = np.stack(np.meshgrid(*[np.arange(3) * d] * 3, indexing="ij"), -1).reshape(-1, 3)
    gravel = g + np.array([0.08, 0.04, 0.035])
    water = water[np.linalg.norm(water[:, None] - gravel[None], axis=-1).min(axis=1) > 0.6 * d]
    x = np.concatenate([water, gravel])
    kind = np.concatenate([np.full(len(water), Kind.FLUID), np.full(len(gravel), Kind.SOLID)]).astype(np.int32)
    p = Particles(len(x))
    p.load(x, kind)
    out = OutputDir(root)
    out.write_frame(p, 0.0)
    p.destroy()
    (root / "run.json").write_text(json.dumps({"scene": "synthetic", "config": {"numerics": {"spacing": d}}}))
    return root, gravel.mean(axis=0), np.array([0.255, 0.045, 0.035])  # a water column's centre


def _nonblank(img):
    return np.mean(np.any(np.abs(img.astype(int) - 255) > 30, axis=-1))


@pytest.mark.slow
@pytest.mark.parametrize("backend", BACKENDS)
def test_frames_have_the_size_and_are_not_blank(small_run, backend):
    out = api.render_run(small_run, size=SIZE, backend=backend, log=lambda m: None)
    assert out["backend"] == backend
    import imageio.v3 as iio

    for view, paths in out["frames"].items():
        assert len(paths) == 3  # t = 0, 0.02, 0.04
        for p in paths:
            img = iio.imread(p)
            assert img.shape == (SIZE[1], SIZE[0], 3)
            # water, walls and the time stamp cover well over 2 % of the picture
            assert _nonblank(img) > 0.02, f"{view} {p.name} is (nearly) blank"


@pytest.mark.parametrize("backend", BACKENDS)
def test_gravel_is_brown_and_water_is_blue(gravel_frame, backend):
    root, gravel_centre, water_point = gravel_frame
    run = RunFolder(root)
    lo, hi = run.bounds()
    view = make("top", lo, hi, run.spacing)
    renderer = api.make_renderer(backend, *SIZE)
    try:
        data = run.frames[0].read()
        img = renderer.draw(view, data["x"][view.select(data)], data["kind"][view.select(data)])
    finally:
        renderer.close()
    from render.views import fit_size

    u0, u1, v0, v1 = fit_size(view, *SIZE)

    def pixel(pt):
        col = int((pt @ view.right - u0) / (u1 - u0) * SIZE[0])
        row = int((v1 - pt @ view.up) / (v1 - v0) * SIZE[1])
        return img[row, col].astype(int)

    r, g, b = pixel(gravel_centre)
    assert r > g > b and r - b > 50, f"gravel pixel {r, g, b} is not brown"  # brown: red > green > blue
    r, g, b = pixel(water_point)
    assert b > r + 60 and b > g, f"water pixel {r, g, b} is not blue"


@pytest.mark.parametrize("backend", BACKENDS)
def test_gravel_under_the_water_shows_from_above_and_the_side(backend):
    # a gravel cluster on the floor of water 12 layers deep (the paper's Fig. 3: the gravel seen
    # through the water), on the water's lattice, so water particles stand right over its centre: in the
    # top and side views it is drawn in front of the water
    # (View.gravel_in_front), so its pixel is brown; in the section view, true depth
    d = 0.01
    ax = (np.arange(30) + 0.5) * d
    water = np.stack(np.meshgrid(ax, ax[:10], ax[:12], indexing="ij"), -1).reshape(-1, 3)
    gravel = np.stack(np.meshgrid(*[np.arange(3) * d] * 3, indexing="ij"), -1).reshape(-1, 3) + [0.085, 0.045, 0.005]
    water = water[np.linalg.norm(water[:, None] - gravel[None], axis=-1).min(axis=1) > 0.6 * d]
    x = np.concatenate([water, gravel])
    kind = np.concatenate([np.full(len(water), Kind.FLUID), np.full(len(gravel), Kind.SOLID)]).astype(np.int32)
    lo, hi = x.min(0) - d, x.max(0) + d
    centre = gravel.mean(axis=0)
    from render.views import fit_size

    renderer = api.make_renderer(backend, *SIZE)
    try:
        for name in ("top", "side"):
            view = make(name, lo, hi, d)
            img = renderer.draw(view, view.gravel_in_front(x, kind), kind)
            u0, u1, v0, v1 = fit_size(view, *SIZE)
            col = int((centre @ view.right - u0) / (u1 - u0) * SIZE[0])
            row = int((v1 - centre @ view.up) / (v1 - v0) * SIZE[1])
            r, g, b = img[row, col].astype(int)
            assert r > g > b and r - b > 50, f"{name}: gravel pixel {r, g, b} is not brown"
    finally:
        renderer.close()
    assert np.array_equal(make("section", lo, hi, d).gravel_in_front(x, kind), x)


@pytest.mark.slow
@pytest.mark.parametrize("backend", BACKENDS)
def test_same_input_renders_the_same_image(small_run, backend):
    run = RunFolder(small_run)
    lo, hi = run.bounds()
    view = make("side", lo, hi, run.spacing)
    data = run.frames[-1].read()
    keep = view.select(data)
    images = []
    for _ in range(2):
        renderer = api.make_renderer(backend, *SIZE)
        try:
            images.append(renderer.draw(view, data["x"][keep], data["kind"][keep]))
        finally:
            renderer.close()
    # the splatter's integer atomics are order-independent: bit-identical; a rasteriser may not
    # promise that, so GGUI is held to a mean difference below one grey level
    if backend == "splat":
        np.testing.assert_array_equal(images[0], images[1])
    else:
        assert np.abs(images[0].astype(int) - images[1].astype(int)).mean() < 1.0


@pytest.mark.slow
def test_mp4_has_one_frame_per_image(small_run):
    import imageio.v2 as iio2

    out = api.render_run(small_run, views=("top",), size=SIZE, mp4=True, backend="splat")
    reader = iio2.get_reader(out["mp4"]["top"])
    try:
        assert reader.count_frames() == 3
    finally:
        reader.close()


@pytest.mark.slow
def test_missing_and_half_written_folders(tmp_path, small_run):
    with pytest.raises(RenderError, match="no such folder"):
        RunFolder(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(RenderError, match="no run.json"):
        RunFolder(tmp_path / "empty")
    half = tmp_path / "half"
    half.mkdir()
    (half / "run.json").write_text((small_run / "run.json").read_text())
    with pytest.raises(RenderError, match="no particle frames yet"):
        RunFolder(half)


@pytest.mark.slow
def test_a_running_folder_renders_its_complete_frames(tmp_path, small_run):
    import shutil

    live = tmp_path / "live"
    shutil.copytree(small_run, live)
    # as if the run were writing frame 2: its temporary file exists, the final one does not yet
    final = live / "particles" / "000002.vtu"
    final.rename(live / "particles" / ".000002.vtu.abc.tmp")
    run = RunFolder(live)
    assert [f.index for f in run.frames] == [0, 1]
    out = api.render_run(live, views=("section",), size=SIZE, backend="splat")
    assert [p.name for p in out["frames"]["section"]] == ["000000.png", "000001.png"]


@pytest.mark.slow
def test_cli_render_bad_size_is_one_line(capsys, small_run):
    assert cli.main(["render", str(small_run), "--size", "321x240"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--size" in err[0] and "even" in err[0]


@pytest.mark.slow
def test_scene_camera_box_frames_the_views(small_run):
    # the dam-break scene's camera() box is written to run.json and used by every view
    run = RunFolder(small_run)
    box = run.meta["render"]["box"]
    lo, hi = run.bounds()
    np.testing.assert_allclose(lo, box[0])
    np.testing.assert_allclose(hi, box[1])
    view = make("side", lo, hi, run.spacing)
    u0, u1, v0, v1 = view.extent()
    # the side view spans the tank's length (plus its margin), not the particles' whole extent
    assert u1 - u0 == pytest.approx((hi[0] - lo[0]) * 1.08)


class _FakeBed:
    """A bed state as tmps.bed.abrasion.Bed.to_numpy gives it: a 20 x 20 floor worn linearly in x."""

    def __init__(self, x, d):
        m = len(x)
        self.state = {"x": x, "x0": x, "n0": np.tile([0, 0, 1.0], (m, 1)), "normal": np.tile([0, 0, 1.0], (m, 1)),
                      "wear": 1e-3 * x[:, 0] / x[:, 0].max(), "impacts": np.zeros(m, np.int32),
                      "members": np.ones(m, np.int32), "wear_class": np.zeros((m, 5)),
                      "class_impulse": np.zeros(5), "class_impacts": np.zeros(5, np.int32),
                      "surface_id": np.arange(m, dtype=np.int32),
                      "uv": np.round(x[:, :2] / d - 0.5).astype(np.int64)}

    def to_numpy(self):
        return self.state


def _wall_sheet(m: int, d: float):
    """An m x m sheet of wall particles half a spacing below z = 0: positions and loaded Particles."""
    ax = (np.arange(m) + 0.5) * d
    x = np.stack(np.meshgrid(ax, ax, [-0.5 * d], indexing="ij"), -1).reshape(-1, 3)
    p = Particles(len(x))
    p.load(x, np.full(len(x), Kind.WALL, np.int32))
    return x, p


@pytest.mark.slow
def test_bed_view_needs_a_bed(small_run):
    with pytest.raises(RenderError, match="no bed/"):
        api.render_run(small_run, views=("bed",), size=SIZE, backend="splat", log=lambda m: None)


@pytest.mark.parametrize("backend", BACKENDS)
def test_bed_is_coloured_by_its_wear(tmp_path, backend):
    from matplotlib import colormaps

    d = 0.01
    x, p = _wall_sheet(20, d)
    out = OutputDir(tmp_path)
    out.write_frame(p, 0.0, bed=_FakeBed(x, d))
    p.destroy()
    (tmp_path / "run.json").write_text(json.dumps({"scene": "synthetic", "config": {"numerics": {"spacing": d}}}))
    import imageio.v3 as iio

    res = api.render_run(tmp_path, views=("top", "bed"), size=(320, 240), backend=backend, log=lambda m: None)
    view = make("top", x.min(0), x.max(0), d)
    u0, u1, v0, v1 = api.views_mod.fit_size(view, 320, 240)

    scale = 320 / (u1 - u0)  # pixels per metre (square pixels)

    def pixel(px, py):
        return img[int((v1 - py) * scale), int((px - u0) * scale)]

    # in both the scene's top view and the bed-only view, the unworn end (x = 0) is the bottom of the
    # colour map, the most worn end (x = 0.2 m) its top (the splatter shades by depth up to 35 %,
    # GGUI by its lights: compare hues, each channel relative to the brightest, within 60 levels)
    for name in ("top", "bed"):
        img = iio.imread(res["frames"][name][0]).astype(int)
        for px, level in ((0.5 * d, 0.0), (19.5 * d, 1.0)):
            want = np.array(colormaps["viridis"](level)[:3]) * 255
            got = pixel(px, 0.1)
            rel = got / max(got.max(), 1)
            assert np.abs(rel - want / want.max()).max() < 60 / 255, (name, px, got, want)


@pytest.mark.slow
def test_at_renders_the_nearest_frame_only(small_run):
    # frames at t = 0, 0.02, 0.04: --at 0.026 picks the one at 0.02 (index 1)
    out = api.render_run(small_run, views=("side",), size=SIZE, backend="splat", at=0.026, log=lambda m: None)
    assert [p.name for p in out["frames"]["side"]] == ["000001.png"]


def test_without_particle_files_the_bed_history_is_still_written_and_rewound(tmp_path, monkeypatch):
    # output.vtu = false leaves out the particle files only: the bed's state at every frame time is
    # what Fig. 5's section over time is drawn from (a 10 s channel run without it drew an empty
    # section), and a resume rewinds it with the frames
    from tmps.bed import plots as bedplots

    d = 0.01
    x, p = _wall_sheet(10, d)
    out, bed = OutputDir(tmp_path), _FakeBed(x, d)
    for k, t in enumerate((0.0, 0.1, 0.2)):
        bed.state["wear"] = np.full(len(x), (k + 1) * 1e-3)
        out.write_frame(p, t, bed=bed, particle_file=False)
    p.destroy()
    out.write_bed(bed, 0.2, "final")
    assert not list((tmp_path / "particles").glob("*.vtu")) and not (tmp_path / "particles.pvd").exists()
    frames, final = bedplots.load(tmp_path)
    assert [t for t, _ in frames] == [0.0, 0.1, 0.2] and final is not None

    drawn = {}
    monkeypatch.setattr(bedplots, "save_figure", lambda fig, path: drawn.setdefault(path.name, fig))
    bedplots.figures(tmp_path, {"config": {"numerics": {"spacing": d}}})
    lines = drawn["bed_section.png"].axes[0].get_lines()
    # one curve a bed file, each the mean wear it holds (1, 2, 3 mm, drawn as bed change: negative)
    assert [float(ln.get_ydata().mean()) for ln in lines] == pytest.approx([-1.0, -2.0, -3.0])

    out.rewind(out.frames[:2], 0.1)  # back to a checkpoint between the second frame and the third
    assert sorted(f.name for f in (tmp_path / "bed").iterdir()) == [
        f"00000{k}.{ext}" for k in (0, 1) for ext in ("npz", "ply", "vtu")]
    # with only the final bed (a run's last frame not yet due), the section still draws it
    for f in (tmp_path / "bed").glob("00000*"):
        f.unlink()
    out.write_bed(bed, 0.2, "final")
    drawn.clear()
    bedplots.figures(tmp_path, {"config": {"numerics": {"spacing": d}}})
    assert len(drawn["bed_section.png"].axes[0].get_lines()) == 1
