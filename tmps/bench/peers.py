"""The speed issue's first peer on this host: SPlisHSPlasH's DFSPH on the peer tank.

``tmps bench dfsph`` runs it in turn with tmps's own rows so that the two are timed in the same
hour (the issue's 40.7 simulated s per wall hour was measured in another). It needs SPlisHSPlasH's
Python build, ``pip install pysplishsplash`` (the ``peers`` extra; MIT licence), which tmps does
not otherwise use.

The scene is SPlisHSPlasH's own dam break (``data/Scenes/DamBreakModel.json`` of its wheel:
DFSPH, the "Standard" viscosity at nu = 0.01 m^2/s, the CFL step at factor 1, the density solve
to 0.05 % and the divergence solve to 0.1 %) with the issue's geometry (:func:`dfsph_scene`). Two
changes, each because the scene's own setting blew up at the peer's particle radius, 5 mm
(SPlisHSPlasH 2.19.0 from PyPI, 0.03-0.05 s runs): its volume-map boundaries
(Bender et al. 2019, maps of 80 x 40 x 16 and 96 x 56 x 32 cells) and its 5 ms step cap both took
the median water speed to 10-17 m/s by t = 0.03 s and the mean step to 0.23-0.25 ms; with
Akinci et al. (2012) boundary particles and the step capped at 1 or 2 ms it runs through, the
fastest speed under 4 m/s.

Frames: SPlisHSPlasH has y up and its boundary particles on the box's faces, where tmps's first
wall layer lies d/2 outside its tank's faces (``geometry.tank``). The box is therefore the tank
grown by d/2 on every side, and a position in it is tmps's plus d/2 on each axis; the fluid block,
SPlisHSPlasH's lattice from ``start + d`` to ``end - d`` at spacing d, then holds the same
30 x 60 x 30 particles at the same places as tmps's column.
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


def box_model(site: Path) -> Path:
    """The unit cube the wheel ships (``bin/data/models/UnitBox.obj`` beside its interpreter)."""
    for root in (Path(sys.prefix) / "bin", site.parents[2] / "bin"):  # venv/lib/pythonX.Y/site-packages
        p = root / "data" / "models" / "UnitBox.obj"
        if p.exists():
            return p
    raise TmpsError("tmps bench dfsph: pysplishsplash is installed but its data/models/UnitBox.obj is not "
                    f"beside {sys.executable}; reinstall it in this environment")


def run_dfsph(cfg, viscosity: float, dt_max: float, work: Path) -> dict:
    """One SPlisHSPlasH run of the peer tank in a child process: its result (steps, wall times, the
    front series in tmps's frame) and the whole child's wall time, ``wall_s``."""
    site = find_wheel()
    work.mkdir(parents=True, exist_ok=True)
    scene_path, out = work / "scene.json", work / "result.json"
    scene_path.write_text(json.dumps(dfsph_scene(cfg, viscosity, dt_max, box_model(site), work / "out")))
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
