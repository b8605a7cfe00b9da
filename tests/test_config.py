"""Bad input stops with one clear line naming the parameter (before any kernel compiles)."""

import pytest

from tmps import cli
from tmps.app import scene
from tmps.config import parse_assignment
from tmps.errors import ConfigError, SceneNotFound

BAD = [
    # (overrides, words the message must contain)
    ({"numerics": {"spacingg": 0.01}}, ["numerics.spacingg", "unknown parameter", "spacing"]),
    ({"numerics": {"spacing": -0.01}}, ["numerics.spacing", "-0.01", "[0.0001, 1.0] m"]),
    ({"numerics": {"spacing": 0.0}}, ["numerics.spacing", "out of range"]),
    ({"numerics": {"re_density": 0.9}}, ["numerics.re_density", "0.9", "[1.5, 4.0] d"]),
    ({"numerics": {"re_laplacian": 1.0}}, ["numerics.re_laplacian", "[1.5, 4.0] d"]),
    ({"numerics": {"spacing": "fine"}}, ["numerics.spacing", "'fine'", "expected a number"]),
    ({"numerics": {"grid": "octree"}}, ["numerics.grid", "'dense', 'sparse'"]),
    ({"numerics": {"precision": "f16"}}, ["numerics.precision", "'f32', 'f64'"]),
    ({"numerics": {"cg_max_iter": 2.5}}, ["numerics.cg_max_iter", "expected an integer"]),
    ({"numerics": {"cg_tol": 1.0}}, ["numerics.cg_tol", "out of range"]),
    ({"numerics": {"courant": 0.0}}, ["numerics.courant", "(0.0, 1.0]"]),
    ({"numerics": {"surface_threshold": 1.0}}, ["numerics.surface_threshold", "[0.5, 1.0)"]),
    ({"numerics": {"dt_max": float("nan")}}, ["numerics.dt_max", "finite"]),
    ({"numerics": {"clamp_negative_pressure": "yes"}}, ["numerics.clamp_negative_pressure", "true/false"]),
    ({"fluid": {"density": -1000}}, ["fluid.density", "kg/m^3"]),
    ({"fluid": {"viscosity": 2.0}}, ["fluid.viscosity", "m^2/s"]),
    ({"physics": {"gravity": [0, -9.81]}}, ["physics.gravity", "3-vector"]),
    ({"physics": {"gravity": [0, 0, "down"]}}, ["physics.gravity[2]"]),
    ({"solver": {"x": 1}}, ["solver", "unknown section"]),
    ({"numerics": 0.01}, ["numerics", "expected a mapping"]),
    ({"run": {"t_end": -1}}, ["run.t_end", "s"]),
    ({"output": {"interval": 0.01, "series_interval": 0.02}}, ["output.series_interval", "output.interval"]),
    ({"scene": {"column_width": -0.1}}, ["scene.column_width", "m"]),
    ({"scene": {"colum_width": 0.1}}, ["scene.colum_width", "unknown parameter"]),
    ({"scene": {"column_width": 0.5, "tank_length": 0.3}}, ["scene.column_width", "scene.tank_length"]),
    ({"scene": {"column_height": 0.2, "tank_height": 0.15}}, ["scene.column_height", "scene.tank_height"]),
    ({"numerics": {"spacing": 0.02}}, ["numerics.spacing", "4 spacings"]),
    ({"numerics": {"source": "density", "relaxation_form": "ecs"}}, ["relaxation_form", "numerics.source = 'mixed'"]),
]


@pytest.mark.parametrize("overrides,words", BAD, ids=[str(b[0]) for b in BAD])
def test_bad_input_is_refused_with_its_own_message(overrides, words):
    sc = scene.load("dam_break")
    with pytest.raises(ConfigError) as err:
        sc.config("ci", [overrides])
    msg = str(err.value)
    assert "\n" not in msg  # one line
    for w in words:
        assert w in msg, f"{w!r} missing from: {msg}"


def test_unknown_scene_and_preset():
    with pytest.raises(SceneNotFound, match="'no_such_scene' not found.*dam_break"):
        scene.load("no_such_scene")
    with pytest.raises(ConfigError, match="--preset 'huge'.*ci"):
        scene.load("dam_break").config("huge")


def test_set_syntax():
    assert parse_assignment("numerics.spacing=0.01") == {"numerics": {"spacing": 0.01}}
    assert parse_assignment("numerics.grid=sparse") == {"numerics": {"grid": "sparse"}}
    with pytest.raises(ConfigError, match="SECTION.KEY=VALUE"):
        parse_assignment("spacing=0.01")


def test_cli_prints_one_line_and_exits_2(capsys):
    assert cli.main(["check", "no_such_scene"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no_such_scene" in err[0]
    assert cli.main(["check", "dam_break", "--set", "numerics.spacing=-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "numerics.spacing" in err[0]


def test_every_preset_of_every_scene_validates():
    # the presets shipped with tmps must themselves pass the strict loader
    for name in scene.available():
        sc = scene.load(name)
        assert "ci" in sc.presets and "fine" in sc.presets
        assert sc.doc, f"scene {name} has no docstring"
        for preset in sc.presets:
            sc.config(preset)


def test_bad_bed_mesh_format_is_refused():
    from tmps.errors import ConfigError

    sc = scene.load("gravel_drop")
    with pytest.raises(ConfigError, match=r"output.bed_meshes.*'stp'.*allowed: ply, stl, obj, vtu"):
        sc.config("ci", [{"output": {"bed_meshes": "ply,stp"}}])


def test_bench_row_filter_refuses_text_that_matches_no_row(capsys, tmp_path):
    # `tmps bench tradeoff --only TEXT` runs the rows whose label holds TEXT: a mistyped TEXT must
    # stop with the labels listed (before ti.init), not run an empty sweep and append an empty table
    from tmps.bench.common import select
    from tmps.errors import TmpsError

    rows = [("d 10 mm (defaults)", {}), ("d 10 mm, lean", {}), ("d 20 mm, lean", {})]
    assert [r[0] for r in select(rows, ["LEAN"], "tradeoff")] == ["d 10 mm, lean", "d 20 mm, lean"]
    assert select(rows, [], "tradeoff") == rows
    # "=TEXT" is the whole label: a setting without the variants whose labels extend it
    assert [r[0] for r in select(rows, ["=D 10 mm, lean"], "tradeoff")] == ["d 10 mm, lean"]
    with pytest.raises(TmpsError, match="matches no"):
        select(rows, ["=d 10 mm"], "tradeoff")
    with pytest.raises(TmpsError, match=r"--only 'leen' matches no tradeoff row; the rows are: d 10 mm \(defaults\)"):
        select(rows, ["lean", "leen"], "tradeoff")
    assert cli.main(["bench", "tradeoff", "--only", "no such row", "--results", str(tmp_path), "--summary", str(tmp_path / "B.md")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no such row" in err[0] and "peer: d 10 mm, lean" in err[0]
    assert cli.main(["bench", "speed", "--only", "lean", "--results", str(tmp_path), "--summary", str(tmp_path / "B.md")]) == 2
    assert "--only selects rows" in capsys.readouterr().err
    # interleave holds every chosen row's simulation in memory at once: it needs --only, and an
    # f32 row, which needs a process of its own, is refused by name
    assert cli.main(["bench", "interleave", "--results", str(tmp_path), "--summary", str(tmp_path / "B.md")]) == 2
    assert "needs --only" in capsys.readouterr().err
    assert cli.main(["bench", "interleave", "--only", "f32", "--results", str(tmp_path), "--summary", str(tmp_path / "B.md")]) == 2
    assert "'d 10 mm, f32' runs in another precision" in capsys.readouterr().err
    # the channel's rows and the peer tank's are two scenes, so one run takes one kind: a channel
    # filter beside a peer one matches no peer row, and the error lists the rows
    assert cli.main(["bench", "interleave", "--only", "channel ci", "--only", "lean", "--results", str(tmp_path), "--summary", str(tmp_path / "B.md")]) == 2
    assert "'channel ci' matches no peer tradeoff row" in capsys.readouterr().err
    # the channel's two presets cannot be stepped in turn in one table
    assert cli.main(["bench", "interleave", "--only", "=channel ci (the defaults)", "--only", "channel paper",
                     "--results", str(tmp_path), "--summary", str(tmp_path / "B.md")]) == 2
    assert "run different presets" in capsys.readouterr().err


def test_a_broken_scene_file_or_output_folder_is_one_line(tmp_path, capsys):
    # a user's scene with a syntax error, or one that raises at import, names the file and line;
    # an output folder that cannot be made names the folder: each one line, exit 2, no traceback
    bad = tmp_path / "broken.py"
    bad.write_text("from dataclasses import dataclass\n\nPRESETS = {'ci': {}\n")
    assert cli.main(["check", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"scene file {bad}, line 3" in err[0]
    raising = tmp_path / "raising.py"
    raising.write_text("import math\n\nx = math.sqrt(-1.0)\n")
    assert cli.main(["check", str(raising)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"scene file {raising}, line 3: ValueError: math domain error" in err[0]
    uneven = tmp_path / "uneven.py"  # a build whose arrays disagree in length
    uneven.write_text("from dataclasses import dataclass\nimport numpy as np\nfrom tmps.api import Kind, Layout, param\n\n"
                      "@dataclass(frozen=True)\nclass Params:\n    size: float = param(0.1, 'm', 0.01, 1.0)\n\n"
                      "PRESETS = {'ci': {}}\n\ndef build(cfg):\n"
                      "    return Layout(x=np.zeros((10, 3)), kind=np.full(9, Kind.FLUID), lo=(-1, -1, -1), hi=(1, 1, 1))\n")
    assert cli.main(["run", str(uneven), "--out", str(tmp_path / "uneven_run"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "x has 10 particles, kind 9" in err[0]
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert cli.main(["run", "hydrostatic", "--out", str(blocker / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--out {blocker / 'run'}: cannot create it" in err[0]
