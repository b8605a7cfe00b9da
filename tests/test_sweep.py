"""``tmps sweep``: the grid, its checks before any run, and a sweep that fails, resumes and skips."""

import json

import pytest

from tmps import cli
from tmps.app import scene
from tmps.app import sweep
from tmps.errors import ConfigError


def test_grid_product_zip_and_folder_names():
    axes = sweep.parse_grid(["scene.discharge=0.1,0.2,0.3", "scene.supply=0.5,1"])
    pts = sweep.combinations(axes, zipped=False)
    assert len(pts) == 6 and pts[1] == {"scene.discharge": "0.1", "scene.supply": "1"}  # the last key varies fastest
    assert sweep.folder_name(pts[1]) == "discharge=0.1_supply=1"
    with pytest.raises(ConfigError, match=r"--zip: .*scene.discharge: 3, scene.supply: 2"):
        sweep.combinations(axes, zipped=True)
    two = sweep.parse_grid(["scene.discharge=0.1,0.2", "scene.supply=0.5,1"])
    assert sweep.combinations(two, zipped=True) == [{"scene.discharge": "0.1", "scene.supply": "0.5"},
                                                    {"scene.discharge": "0.2", "scene.supply": "1"}]
    # a list value keeps its commas: gravity for two slopes
    g = sweep.parse_grid(["physics.gravity=[0.49,0,-9.8],[0.98,0,-9.76]"])
    assert g[0].values == ("[0.49,0,-9.8]", "[0.98,0,-9.76]")
    for bad, why in (("scene.discharge", "expected SECTION.KEY=V1,V2"), ("discharge=1,2", "SECTION.KEY"),
                     ("scene.discharge=1,,2", "empty value")):
        with pytest.raises(ConfigError, match=why):
            sweep.parse_grid([bad])


def test_a_bad_point_refuses_the_grid_before_anything_runs(tmp_path):
    sc = scene.load("channel")
    # an unknown key and a value out of its range: one line naming the point and the allowed range
    with pytest.raises(ConfigError, match=r"sweep point \(scene\.dischrage=0\.1\).*dischrage"):
        sweep.plan(sc, "ci", sweep.parse_grid(["scene.dischrage=0.1"]), False, tmp_path, build=False)
    with pytest.raises(ConfigError, match=r"sweep point \(scene\.slope=0\.05, scene\.discharge=-1\).*discharge"):
        sweep.plan(sc, "ci", sweep.parse_grid(["scene.slope=0.05", "scene.discharge=0.1,-1"]), False, tmp_path,
                   build=False)
    assert cli.main(["sweep", "channel", "--grid", "scene.supply=0.1,200", "--out", str(tmp_path / "s")]) == 2
    assert not (tmp_path / "s").exists()  # refused before a folder was made


def test_dry_run_lists_points_and_cost_and_runs_nothing(tmp_path, capsys):
    out = tmp_path / "s"
    assert cli.main(["sweep", "hydrostatic", "--grid", "fluid.density=1000,1025", "--set", "run.max_steps=7",
                     "--out", str(out), "--dry-run"]) == 0
    text = capsys.readouterr().out
    rows = [ln for ln in text.splitlines() if ln.startswith("density=")]
    assert [r.split()[0] for r in rows] == ["density=1000", "density=1025"] and all(" new " in r for r in rows)
    assert all(int(r.split()[3]) == 7 for r in rows)  # steps: the max_steps cap
    assert "2 points" in text and not out.exists()


@pytest.mark.slow
def test_a_sweep_runs_resumes_records_a_failure_and_never_reruns_a_finished_point(tmp_path):
    out = tmp_path / "s"
    common = ["--set", "run.max_steps=3", "--set", "output.vtu=false", "--no-progress"]
    grid = ["--grid", "fluid.density=1000,1010,1020"]
    # point 1010 stopped after 1 step (a killed run leaves run.json "running" and its checkpoints)
    stopped = out / "density=1010"
    assert cli.main(["run", "hydrostatic", "--out", str(stopped), "--set", "fluid.density=1010",
                     "--set", "run.max_steps=1", "--set", "output.vtu=false", "--no-progress"]) == 0
    meta = json.loads((stopped / "run.json").read_text())
    (stopped / "run.json").write_text(json.dumps({**meta, "status": "running"}))
    # point 1020 cannot make its folder: a file is in the way
    (out / "density=1020").write_text("in the way")
    rc = cli.main(["sweep", "hydrostatic", *grid, "--out", str(out), "--workers", "2", *common])
    assert rc == 1  # a point failed
    rec = json.loads((out / "sweep.json").read_text())
    by = {p["folder"]: p for p in rec["points"]}
    assert by["density=1000"]["status"] == "finished" and by["density=1010"]["status"] == "finished"
    assert by["density=1020"]["status"] == "failed" and "cannot create it" in by["density=1020"]["message"]
    resumed = json.loads((stopped / "run.json").read_text())
    assert resumed["steps"] == 3 and "resumed_from" in resumed  # continued from its step-1 checkpoint
    csv = (out / "sweep.csv").read_text().splitlines()
    assert len(csv) == 4 and csv[0].startswith("folder,status,fluid.density,wall_s,")
    assert "bottom_pressure_rel_error" in csv[0]  # the scene's summary, flattened
    # the same command again: the finished points are not run again, the failed one is tried again
    stamp = {k: (out / k / "run.json").stat().st_mtime_ns for k in ("density=1000", "density=1010")}
    assert cli.main(["sweep", "hydrostatic", *grid, "--out", str(out), *common]) == 1
    again = {p["folder"]: p for p in json.loads((out / "sweep.json").read_text())["points"]}
    assert again["density=1000"]["message"] == "finished before" and again["density=1020"]["status"] == "failed"
    assert stamp == {k: (out / k / "run.json").stat().st_mtime_ns for k in stamp}


def test_slurm_jobs_book_the_cpus_and_gpu_and_run_one_point_at_a_time():
    # the job script dask-jobqueue would submit (nothing is submitted): the CPUs and the GPU asked
    # for are booked, the run is given those CPUs, and the worker has one thread (one run a job)
    opts = sweep.slurm_options(["queue=gpu", "cores=8", "memory=32GB", "walltime=04:00:00", "gres=gpu:1"])
    assert opts["cores"] == 8 and opts["walltime"] == "04:00:00"
    cluster = sweep.slurm_cluster(opts)
    try:
        script = cluster.job_script()
    finally:
        cluster.close()
    for line in ("#SBATCH -p gpu", "#SBATCH --cpus-per-task=8", "#SBATCH -t 04:00:00", "#SBATCH --gres=gpu:1",
                 "export TMPS_THREADS=8"):
        assert line in script
    assert "--nthreads 1" in script
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        sweep.slurm_options(["queue"])


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_a_sweep_on_its_own_scheduler_survives_a_killed_worker_and_equals_the_runs_one_by_one(tmp_path):
    # A 2 x 2 grid of the resting tank three ways: on a LocalCluster of 2 workers; through a
    # `dask scheduler` and `dask worker` started as processes of their own on 127.0.0.1, whose
    # worker is SIGKILLed once a point has written a checkpoint (a second worker then joins); and
    # point by point with `tmps run`. A resumed run reproduces the uninterrupted one bit for bit
    # (tests/test_restart.py) and the thread count changes no bit (tests/test_agree.py), so the
    # three tables must be equal, number for number; the killed point must have resumed from its
    # checkpoint (not started again), and every other point must have run once, straight through.
    import os
    import subprocess
    import sys
    import time
    from pathlib import Path

    dask = str(Path(sys.executable).parent / "dask")
    sets = ["--set", "run.max_steps=200", "--set", "output.vtu=false", "--set", "checkpoint.interval=0.03"]
    grid = ["--grid", "fluid.density=1000,1010", "--grid", "fluid.viscosity=1e-6,2e-6"]
    env = dict(os.environ, TMPS_THREADS="1")

    def table(out):
        return {p["folder"]: (p["status"], p["summary"]) for p in json.loads((out / "sweep.json").read_text())["points"]}

    local = tmp_path / "local"
    assert cli.main(["sweep", "hydrostatic", *grid, "--out", str(local), "--workers", "2", "--no-progress", *sets]) == 0
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              **quiet)]

    def worker(name):
        procs.append(subprocess.Popen([dask, "worker", addr, "--nthreads", "1", "--no-dashboard", "--name", name],
                                      **quiet))
        return procs[-1]

    apart = tmp_path / "apart"
    try:
        first = worker("a")
        sw = subprocess.Popen([sys.executable, "-m", "tmps", "sweep", "hydrostatic", *grid, "--scheduler", addr,
                               "--out", str(apart), "--no-progress", *sets], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)
        victim, deadline = None, time.monotonic() + 180
        while victim is None and time.monotonic() < deadline and sw.poll() is None:
            victim = next((c.parent.parent for c in apart.glob("*/checkpoints/ckpt_*.npz")), None)
            time.sleep(0.05)
        assert victim is not None, "no point wrote a checkpoint"
        first.kill()
        first.wait()
        worker("b")
        text, _ = sw.communicate(timeout=600)
        assert sw.returncode == 0, text[-2000:]
    finally:
        for p in procs:
            p.kill()
            p.wait()
    meta = {f.name: json.loads((f / "run.json").read_text()) for f in apart.iterdir() if f.is_dir()}
    assert "resumed_from" in meta[victim.name] and meta[victim.name]["steps"] == 200
    assert all("resumed_from" not in m and m["steps"] == 200 for k, m in meta.items() if k != victim.name)
    one = tmp_path / "one"
    by_one = {}
    for pt in sweep.combinations(sweep.parse_grid([g for g in grid if g != "--grid"]), zipped=False):
        folder = one / sweep.folder_name(pt)
        assert cli.main(["run", "hydrostatic", "--out", str(folder), "--no-progress", *sets,
                         *[a for k, v in pt.items() for a in ("--set", f"{k}={v}")]]) == 0
        by_one[folder.name] = ("finished", json.loads((folder / "run.json").read_text())["summary"])
    assert len(by_one) == 4
    assert table(local) == by_one
    assert table(apart) == by_one
