"""Child process of ``tmps bench dfsph``: SPlisHSPlasH (``pysplishsplash``) on one scene file.

Run as a script (``python peer_dfsph_child.py SCENE.json OUT.json``), never imported by tmps: it
imports neither Taichi nor the tmps package, so its wall time is SPlisHSPlasH's alone. It steps
the scene headless to its ``stopAt`` and writes, every ``series_interval`` of simulated time (the
scene file's ``tmps`` block), the surge front as tmps measures its own (``scenes/dam_break.py``,
``front``): the farthest fluid particle among those within ``low`` of the floor, plus ``shift``
(the frame change of :func:`tmps.bench.peers.dfsph_scene`). With it: the steps, the wall time of the
initialisation and of the stepping (the time-step callbacks' first to last), and SPlisHSPlasH's
own mean time step and solver iterations are in its log.
"""

import json
import os
import sys
import time

import numpy as np


def main(scene_path: str, out_path: str) -> None:
    t0 = time.perf_counter()
    import pysplishsplash as sph

    with open(scene_path) as f:
        scene = json.load(f)
    meas = scene.pop("tmps")  # ours; SPlisHSPlasH ignores the file's unknown keys, but keep it clean
    with open(scene_path, "w") as f:
        json.dump(scene, f)
    t_end = float(scene["Configuration"]["stopAt"])
    every, low, shift = float(meas["series_interval"]), float(meas["low"]), float(meas["shift"])
    st = {"steps": 0, "first": None, "last": None, "next": 0.0, "t": [], "front": [], "vmax": 0.0}

    def record(fm, t: float) -> None:
        n = fm.numActiveParticles()
        x = np.array(fm.getFieldBuffer("position"), copy=False).reshape(-1, 3)[:n]
        v = np.array(fm.getFieldBuffer("velocity"), copy=False).reshape(-1, 3)[:n]
        m = x[:, 1] < low  # y is up in SPlisHSPlasH
        if not st["t"]:
            st["corner"] = [float(x[:, k].min()) for k in range(3)]  # the frame check: tmps's d/2 off the faces
            st["water"] = int(n)
        st["t"].append(t)
        st["front"].append(float(x[m, 0].max() + shift) if m.any() else 0.0)
        st["vmax"] = max(st["vmax"], float(np.sqrt((v * v).sum(axis=1).max())))

    def step_done() -> None:
        now = time.perf_counter()
        if st["first"] is None:
            st["first"] = now
        st["last"] = now
        st["steps"] += 1
        fm = sph.Simulation.getCurrent().getFluidModel(0)
        t = sph.TimeManager.getCurrent().getTime()
        if t >= st["next"] - 1e-12:
            record(fm, t)
            st["next"] += every

    base = sph.Exec.SimulatorBase()
    base.init(sceneFile=scene_path, useGui=False, initialPause=False, useCache=False, stopAt=t_end,
              outputDir=meas["output_dir"])
    base.setValueFloat(base.STOP_AT, t_end)
    base.setTimeStepCB(step_done)
    base.run()  # SPlisHSPlasH tears the simulation down at its end: everything is read in the callback
    done = time.perf_counter()
    result = {"steps": st["steps"], "t_end": st["t"][-1] if st["t"] else 0.0, "process_s": done - t0,
              "init_s": (st["first"] or done) - t0, "stepping_s": (st["last"] or done) - (st["first"] or done),
              "series": {"t": st["t"], "front": st["front"]}, "vmax": st["vmax"],
              "corner": st.get("corner"), "water": st.get("water", 0)}
    with open(out_path + ".tmp", "w") as f:
        json.dump(result, f)
    os.replace(out_path + ".tmp", out_path)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
