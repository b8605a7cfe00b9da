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
