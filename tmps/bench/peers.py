"""The speed issue's first peer on this host: SPlisHSPlasH's DFSPH on the peer tank.

``tmps bench dfsph`` runs it in turn with tmps's own rows so that the two are timed in the same
hour (the issue's 40.7 simulated s per wall hour was measured in another). It needs SPlisHSPlasH's
Python build, ``pip install pysplishsplash`` (the ``peers`` extra; MIT licence), which tmps does
not otherwise use.

The scene is the project's shared peer scene, ``../shared/peers/dam_break_peer_dfsph.json``
(:func:`shared_scene`; ``TMPS_PEERS`` names another folder): DFSPH with volume-map walls around
the tank box, a fixed 1 ms step, the "Standard" viscosity at nu = 0.01 m^2/s, the density solve
to 0.05 % and the divergence solve to 0.1 %, 30 x 60 x 30 water particles at 10 mm. It is run as
the file says; only its end time and output folder are set, and a ``tmps`` block tells the child
what to measure.

Frames: the shared scene has y up, the box's faces at 0 and the tank's size, the water half a
spacing off the faces: tmps's frame with y and z swapped. tmps's front is the farthest water
particle within 1.5 d of the floor, plus d/2 (``scenes/dam_break.py``, ``front``); the child
measures the same.

:func:`dfsph_scene` is the scene the bench ran before the shared one existed (SPlisHSPlasH's
DamBreakModel.json settings with Akinci boundary particles, which score worse: 22.5 % front
error against the shared scene's 8.8 % in the speed issue); ``tmps bench dfsph --only`` can
still name its rows.
"""

import importlib.util
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from tmps.errors import TmpsError

#: SPlisHSPlasH's settings taken from its DamBreakModel.json, unchanged
DAMBREAK_MODEL = {"simulationMethod": 4, "cflMethod": 1, "cflFactor": 1,
                  "DFSPH": {"minIterations": 2, "maxIterations": 100, "maxError": 0.05, "maxIterationsV": 100,
                            "maxErrorV": 0.1, "enableDivergenceSolver": True}}
#: its boundary handling here: Akinci et al. 2012 particles (0; the scene's own 2, volume maps, blew up)
AKINCI_2012 = 0
#: its viscosity in that scene: the "Standard" form (method 1) at nu = 0.01 m^2/s
STANDARD_VISCOSITY = 1


def find_wheel() -> Path:
    """The folder of the installed ``pysplishsplash`` (its ``.so`` and ``pysplishsplash.libs``); a
    clear error when it is not installed."""
    spec = importlib.util.find_spec("pysplishsplash")
    if spec is None or spec.origin is None:
        raise TmpsError("tmps bench dfsph needs SPlisHSPlasH's Python build: pip install pysplishsplash "
                        "(or pip install -e '.[peers]'); tmps itself does not use it")
    return Path(spec.origin).parent


def child_env(site: Path) -> dict:
    """The child's environment: its wheel's own libGLdispatch and libGLX preloaded. Without them the
    import segfaults in ``__glDispatchInit`` on a host with Mesa's libGLX (the system's libGLX binds
    the wheel's libGLdispatch, built against another); 2 threads, as the issue's peer table ran."""
    env = dict(os.environ)
    libs = site / "pysplishsplash.libs"
    pre = sorted(str(p) for p in libs.glob("libGLdispatch*.so*")) + sorted(str(p) for p in libs.glob("libGLX*.so*"))
    if pre:
        env["LD_PRELOAD"] = ":".join(pre + ([env["LD_PRELOAD"]] if env.get("LD_PRELOAD") else []))
    env.setdefault("OMP_NUM_THREADS", "2")
    return env


def dfsph_scene(cfg, viscosity: float, dt_max: float, box_obj: Path, output_dir: Path) -> dict:
    """SPlisHSPlasH's scene file for the dam break of ``cfg`` (its ``peer`` preset): the module
    docstring's frames and settings, the step capped at ``dt_max``, the viscosity ``viscosity``
    (m^2/s, its Standard form; 0 leaves viscosity out). A ``tmps`` block tells the child what to
    measure: the front among the particles below 1.5 d of tmps's floor, in tmps's frame."""
    s, d = cfg.scene, cfg.numerics.spacing
    if viscosity < 0 or dt_max <= 0:
        raise TmpsError(f"dfsph_scene: viscosity = {viscosity} m^2/s (allowed >= 0), dt_max = {dt_max} s "
                        "(allowed > 0)")
    width = s.width if s.width > 0 else s.width_spacings * d
    span = s.column_span if s.column_span > 0 else width
    box = (s.tank_length + d, s.tank_height + d, width + d)  # x, y up, z: the tank grown by d/2 a side
    gx, gy, gz = cfg.physics.gravity
    conf = {"particleRadius": d / 2, "gravitation": [gx, gz, gy], "timeStepSize": dt_max,
            "cflMaxTimeStepSize": dt_max, "boundaryHandlingMethod": AKINCI_2012, "stopAt": cfg.run.t_end,
            "numberOfStepsPerRenderUpdate": 1, "enablePartioExport": False, "enableVTKExport": False,
            **DAMBREAK_MODEL}
    material = {"id": "Fluid", "density0": cfg.fluid.density,
                "viscosityMethod": STANDARD_VISCOSITY if viscosity > 0 else 0,
                "Standard viscosity": {"viscosity": viscosity}}
    return {"Configuration": conf, "Materials": [material],
            "RigidBodies": [{"geometryFile": str(box_obj), "translation": [b / 2 for b in box],
                             "rotationAxis": [1, 0, 0], "rotationAngle": 0, "scale": list(box),
                             "isDynamic": False, "isWall": True, "mapInvert": True, "mapThickness": 0.0,
                             "mapResolution": [20, 10, 5]}],
            "FluidBlocks": [{"denseMode": 0, "start": [0.0, 0.0, 0.0],
                             "end": [s.column_width + d, s.column_height + d, span + d],
                             "translation": [0, 0, 0], "scale": [1, 1, 1]}],
            "tmps": {"series_interval": cfg.output.series_interval, "low": 1.5 * d + d / 2, "shift": 0.0,
                     "output_dir": str(output_dir)}}


#: the shared peer scene's file, in the project's shared folder beside the repository
SHARED_SCENE = "dam_break_peer_dfsph.json"


def peers_dir() -> Path:
    """``TMPS_PEERS``, or ``../shared/peers`` beside the repository; a clear error when it is absent."""
    env = os.environ.get("TMPS_PEERS")
    root = Path(env) if env else Path(__file__).resolve().parents[3] / "shared" / "peers"
    if not (root / SHARED_SCENE).is_file():
        raise TmpsError(f"tmps bench dfsph: the shared peer scene {root / SHARED_SCENE} is not there; "
                        "set TMPS_PEERS to the folder holding dam_break_peer_dfsph.json and UnitBox.obj")
    return root


def shared_scene(cfg, output_dir: Path) -> dict:
    """The shared peer scene as its file has it, run to ``cfg.run.t_end`` with the box's model given
    by its full path, and the ``tmps`` block of what to measure (the front in tmps's frame)."""
    root = peers_dir()
    scene = json.loads((root / SHARED_SCENE).read_text())
    d = 2 * scene["Configuration"]["particleRadius"]
    if abs(d - cfg.numerics.spacing) > 1e-12:
        raise TmpsError(f"tmps bench dfsph: the shared scene's spacing {d} m differs from the peer preset's "
                        f"{cfg.numerics.spacing} m")
    scene["Configuration"]["stopAt"] = cfg.run.t_end
    for body in scene["RigidBodies"]:
        body["geometryFile"] = str(root / body["geometryFile"])
    scene["tmps"] = {"series_interval": cfg.output.series_interval, "low": 1.5 * d, "shift": 0.5 * d,
                     "output_dir": str(output_dir)}
    return scene


def box_model(site: Path) -> Path:
    """The unit cube the wheel ships (``bin/data/models/UnitBox.obj`` beside its interpreter)."""
    for root in (Path(sys.prefix) / "bin", site.parents[2] / "bin"):  # venv/lib/pythonX.Y/site-packages
        p = root / "data" / "models" / "UnitBox.obj"
        if p.exists():
            return p
    raise TmpsError("tmps bench dfsph: pysplishsplash is installed but its data/models/UnitBox.obj is not "
                    f"beside {sys.executable}; reinstall it in this environment")


def run_dfsph(cfg, viscosity: float | None, dt_max: float | None, work: Path) -> dict:
    """One SPlisHSPlasH run of the peer tank in a child process: the shared scene (``viscosity``
    None) or :func:`dfsph_scene`'s at ``viscosity`` and ``dt_max``. Its result (steps, wall times,
    the front series in tmps's frame, the water's lowest corner at the start) and the whole
    child's wall time, ``wall_s``."""
    site = find_wheel()
    work.mkdir(parents=True, exist_ok=True)
    scene_path, out = work / "scene.json", work / "result.json"
    scene = (shared_scene(cfg, work / "out") if viscosity is None
             else dfsph_scene(cfg, viscosity, dt_max, box_model(site), work / "out"))
    scene_path.write_text(json.dumps(scene))
    child = Path(__file__).with_name("peer_dfsph_child.py")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, str(child), str(scene_path), str(out)], env=child_env(site),
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0 or not out.exists():
        raise TmpsError(f"SPlisHSPlasH's run failed (exit {proc.returncode}); its last output:\n"
                        + (proc.stdout + proc.stderr)[-2000:])
    res = json.loads(out.read_text())
    res["wall_s"] = wall
    res["own_log"] = own_averages(proc.stdout + "\n" + proc.stderr)
    return res


#: SPlisHSPlasH's closing averages kept from its log: (key, the log line's label)
OWN_AVERAGES = (("dt_mean_s", "Average number: Time step size"),
                ("density_iterations", "Average number: DFSPH - iterations"),
                ("divergence_iterations", "Average number: DFSPH - iterationsV"),
                ("step_ms", "Average time: SimStep"),
                ("neighbour_search_ms", "Average time: neighborhood_search"),
                ("pressure_solve_ms", "Average time: pressureSolve"),
                ("divergence_solve_ms", "Average time: divergenceSolve"))


def own_averages(log: str) -> dict:
    """The averages SPlisHSPlasH prints at its end (:data:`OWN_AVERAGES`), those its log holds."""
    out = {}
    for line in log.splitlines():
        for key, label in OWN_AVERAGES:
            if line.startswith(label + ":"):
                try:
                    out[key] = float(line[len(label) + 1:].split()[0])
                except (IndexError, ValueError):
                    pass
    return out
