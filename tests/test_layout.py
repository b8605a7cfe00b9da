"""The package's layering: scenes use the public API, the simulator never imports the lab."""

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parent.parent


def _imports(path):
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_scenes_import_tmps_only_through_the_api():
    for scene in sorted((ROOT / "scenes").glob("*.py")):
        used = {m for m in _imports(scene) if m.split(".")[0] == "tmps"}
        assert used <= {"tmps.api"}, (scene.name, used)


def test_the_simulator_never_imports_the_lab():
    # tmps.bench holds the benchmarks and the peers; only the command line reaches into it
    for path in sorted((ROOT / "tmps").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith("tmps/bench/") or rel == "tmps/cli.py":
            continue
        lab = {m for m in _imports(path) if m == "tmps.bench" or m.startswith("tmps.bench.")}
        assert not lab, (rel, lab)


def test_the_api_names_exist():
    import tmps.api as api

    assert all(hasattr(api, name) for name in api.__all__)
    assert callable(api.geometry.box_obstacle) and callable(api.geometry.mesh_wall)


def test_the_readme_example_is_the_obstacle_scene_file():
    # the README's "Writing a scene" shows scenes/obstacle.py whole; the scene runs in
    # tests/test_scenes.py, so the example a user copies is one that runs
    text = (ROOT / "README.md").read_text()
    block = text.split("## Writing a scene", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    assert block == (ROOT / "scenes/obstacle.py").read_text()
