"""Runs that survive: checkpoint and restart, SIGKILL mid-write, SIGINT, a NaN with a usable checkpoint."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from tmps.app import runner, scene
from tmps.errors import StabilityError
from tmps.io import checkpoint as ckpt
from tmps.io.output import read_series
from tmps.simulation import Simulation


def _final_state(run_dir):
    state = ckpt.load(ckpt.latest(run_dir))
    order = np.argsort(state["id"])
    return state["meta"], state["id"][order], state["x"][order]


@pytest.mark.slow
def test_restart_matches_uninterrupted_run(tmp_path):
    sc = scene.load("dam_break")
    n, m = 40, 20
    quiet = {"output": {"vtu": False}}
    straight = sc.config("ci", [quiet, {"run": {"max_steps": n + m}}])
    runner.run(sc, straight, tmp_path / "a", progress=False)
    first = sc.config("ci", [quiet, {"run": {"max_steps": n}}])
    runner.run(sc, first, tmp_path / "b", progress=False)
    runner.run(sc, straight, tmp_path / "b", progress=False, resume=True)
    ma, ida, xa = _final_state(tmp_path / "a")
    mb, idb, xb = _final_state(tmp_path / "b")
    assert ma["step"] == mb["step"] == n + m
    assert ma["t"] == pytest.approx(mb["t"], rel=1e-12)
    np.testing.assert_array_equal(ida, idb)  # same particles, same ids
    # on the CPU every sum is added in a fixed order (stable cell sort, fixed-block CG dot products)
    # and the checkpoint holds the whole state (pressure warm start, dt, order): the restarted run
    # repeats the uninterrupted one bit for bit
    np.testing.assert_array_equal(xa, xb)
    # the series continues without a duplicate row at the restart
    t = read_series(tmp_path / "b" / "series.csv")["t"]
    assert np.all(np.diff(t) > 0)
    np.testing.assert_allclose(t, read_series(tmp_path / "a" / "series.csv")["t"], rtol=1e-9)


@pytest.mark.slow
def test_output_times_do_not_change_the_trajectory(tmp_path):
    # rows and frames are written at the first step at or past their times, never by shortening a
    # step to land on one: sampling four times as often must leave the run's state bit for bit
    # the same (with steps clipped to the sample times, the two runs took different steps)
    sc = scene.load("dam_break")
    base = {"output": {"vtu": False}, "run": {"max_steps": 60}}
    runner.run(sc, sc.config("ci", [base]), tmp_path / "a", progress=False)
    often = {"output": {"interval": 0.005, "series_interval": 0.000625}}
    runner.run(sc, sc.config("ci", [base, often]), tmp_path / "b", progress=False)
    ma, ida, xa = _final_state(tmp_path / "a")
    mb, idb, xb = _final_state(tmp_path / "b")
    assert ma["step"] == mb["step"] == 60 and ma["t"] == mb["t"]
    np.testing.assert_array_equal(ida, idb)
    np.testing.assert_array_equal(xa, xb)
    ta, tb = (read_series(tmp_path / k / "series.csv")["t"] for k in "ab")
    assert len(tb) > 2 * len(ta)  # the second run did sample more often


def _slot_of(times, interval, dt_max):
    """The output time k interval each written time belongs to, after checking it lies within
    one step after it (-1 where it does not)."""
    times = np.asarray(times)
    k = np.floor(times / interval + 1e-9).astype(int)
    late = times - k * interval
    return np.where((late >= -1e-9) & (late < dt_max), k, -1)


def _cli(*args, env=None):
    return [sys.executable, "-m", "tmps.cli", *args]


@pytest.mark.slow
def test_sigkill_during_a_frame_write_resumes_without_gap_or_duplicate(tmp_path):
    out = tmp_path / "run"
    common = ["--no-progress", "--set", "output.interval=0.02", "--set", "checkpoint.interval=0.01"]
    env = dict(os.environ, TMPS_FAULT_KILL_AT="000003.vtu")
    r = subprocess.run(_cli("run", "dam_break", "--out", str(out), "--t-end", "0.1", *common),
                       env=env, capture_output=True, text=True)
    assert r.returncode == -signal.SIGKILL, r.stderr[-1500:]
    # killed between writing frame 3's temporary file and renaming it: frame 3 is absent, not half there
    assert not (out / "particles" / "000003.vtu").exists()
    assert (out / "particles" / "000002.vtu").exists()
    r = subprocess.run(_cli("run", "--resume", str(out), *common[:1]), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-1500:]
    frames = sorted(p.name for p in (out / "particles").glob("*.vtu"))
    assert frames == [f"{k:06d}.vtu" for k in range(6)]  # t = 0, 0.02, ..., 0.1: no gap
    pvd = (out / "particles.pvd").read_text()
    times = [float(s.split('"')[1]) for s in pvd.split("timestep=")[1:]]
    # each written at the first step at or past its time (a step of at most numerics.dt_max =
    # 1 ms; t_end is landed on): one frame per 0.02 s, none duplicated
    np.testing.assert_array_equal(_slot_of(times, 0.02, 1e-3), np.arange(6))
    assert times[-1] == pytest.approx(0.1, abs=1e-12)
    t = read_series(out / "series.csv")["t"]
    np.testing.assert_array_equal(_slot_of(t, 0.0025, 1e-3), np.arange(len(t)))  # every row once
    assert len(t) == 41  # t = 0 and one row per 2.5 ms to 0.1 s: none missing
    assert json.loads((out / "run.json").read_text())["status"] == "finished"
    assert not list(out.rglob("*.tmp"))  # the orphaned temporary file of the killed write is gone


@pytest.mark.slow
def test_a_full_disk_during_a_frame_write_stops_the_run_and_it_resumes(tmp_path, monkeypatch, capsys):
    # the disk fills as frame 3 is written (TMPS_FAULT_FULL_AT fails that write with ENOSPC after
    # its temporary file, as a full disk would): the run stops with one line and exit code 2,
    # is marked failed, keeps its checkpoints, and --resume then finishes it with every frame once
    from tmps import cli

    out = tmp_path / "run"
    common = ["--no-progress", "--set", "output.interval=0.02", "--set", "checkpoint.interval=0.01"]
    monkeypatch.setenv("TMPS_FAULT_FULL_AT", "000003.vtu")
    assert cli.main(["run", "dam_break", "--preset", "ci", "--out", str(out), "--t-end", "0.1", *common]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("tmps: error: writing ") and "000003.vtu" in err[-1]
    assert "No space left on device" in err[-1] and f"tmps run --resume {out}" in err[-1]
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "failed" and "No space left" in meta["error"]
    kept = ckpt.load(ckpt.latest(out))["meta"]
    assert 0.05 <= kept["t"] < 0.06 + 1e-3  # the checkpoint at 0.05 s (every 0.01 s), before frame 3 at 0.06 s
    assert not list(out.rglob("*.tmp")) and not (out / "particles" / "000003.vtu").exists()
    monkeypatch.delenv("TMPS_FAULT_FULL_AT")
    assert cli.main(["run", "--resume", str(out), "--no-progress"]) == 0
    frames = sorted(p.name for p in (out / "particles").glob("*.vtu"))
    assert frames == [f"{k:06d}.vtu" for k in range(6)]  # t = 0, 0.02, ..., 0.1: no gap
    pvd = (out / "particles.pvd").read_text()
    times = [float(s.split('"')[1]) for s in pvd.split("timestep=")[1:]]
    np.testing.assert_array_equal(_slot_of(times, 0.02, 1e-3), np.arange(6))  # none duplicated
    assert json.loads((out / "run.json").read_text())["status"] == "finished"


def test_sigint_writes_a_checkpoint_and_exits_130(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen(_cli("run", "dam_break", "--out", str(out), "--no-progress",
                                 "--set", "checkpoint.interval=10"), stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while time.time() < deadline and not (out / "series.csv").exists():
        time.sleep(0.2)
    time.sleep(2.0)  # let it take some steps past the t = 0 checkpoint
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err[-1500:]
    assert "checkpoint written" in err and "--resume" in err
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "interrupted"
    assert ckpt.load(ckpt.latest(out))["meta"]["step"] > 0


@pytest.mark.slow
def test_nan_stops_and_leaves_a_usable_checkpoint(tmp_path, monkeypatch):
    sc = scene.load("dam_break")
    cfg = sc.config("ci", [{"output": {"vtu": False}, "checkpoint": {"interval": 0.01}}])
    real = Simulation.advance

    def poisoned(self):
        if self.step == 30:
            v = self.particles.dyn.v.to_numpy()
            k = int(np.argmax(self.particles.info.kind.to_numpy()[: self.particles.n] == 0))
            v[k] = np.nan
            self.particles.dyn.v.from_numpy(v)
        return real(self)

    monkeypatch.setattr(Simulation, "advance", poisoned)
    with pytest.raises(StabilityError, match="non-finite state at step 31"):
        runner.run(sc, cfg, tmp_path, progress=False)
    meta = json.loads((tmp_path / "run.json").read_text())
    assert meta["status"] == "failed" and "non-finite" in meta["error"]
    good = ckpt.load(ckpt.latest(tmp_path))
    assert 0 < good["meta"]["step"] <= 30 and np.isfinite(good["v"]).all()  # the last good state
    monkeypatch.setattr(Simulation, "advance", real)
    resumed = sc.config("ci", [{"output": {"vtu": False}, "run": {"max_steps": good["meta"]["step"] + 10}}])
    info = runner.run(sc, resumed, tmp_path, progress=False, resume=True)
    assert info["status"] == "finished" and info["steps"] == good["meta"]["step"] + 10


@pytest.mark.slow
def test_a_second_run_into_a_folder_holding_one_is_refused_and_the_first_kept(tmp_path):
    # a run folder is a user's hours of work: the same command again must not write over it
    out = tmp_path / "run"
    common = ["--preset", "ci", "--set", "run.max_steps=3", "--set", "output.vtu=false", "--no-progress"]
    assert subprocess.run(_cli("run", "hydrostatic", "--out", str(out), *common), capture_output=True).returncode == 0
    before = {p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
    r = subprocess.run(_cli("run", "hydrostatic", "--out", str(out), *common), capture_output=True, text=True)
    assert r.returncode == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "holds a finished run of hydrostatic" in err[0] and "--overwrite" in err[0]
    after = {p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
    assert after == before  # byte-identical, file for file
    # --overwrite replaces it: the old run's files are gone (a stray one stands for them)
    (out / "checkpoints" / "ckpt_999999.npz").write_bytes(b"old")
    r = subprocess.run(_cli("run", "hydrostatic", "--out", str(out), "--overwrite", *common), capture_output=True)
    assert r.returncode == 0 and not (out / "checkpoints" / "ckpt_999999.npz").exists()


@pytest.mark.slow
def test_a_truncated_newest_checkpoint_falls_back_to_the_one_before_with_the_same_result(tmp_path, capsys):
    # a checkpoint every 5 ms; the newest (the run's last, at step n) cut to half its bytes:
    # --resume names it, continues from the one before, and (the restart is bit for bit on the
    # CPU) ends on the uninterrupted run's state exactly
    sc = scene.load("dam_break")
    n, m = 40, 20
    quiet = {"output": {"vtu": False}, "checkpoint": {"interval": 0.005, "keep": 3}}
    straight = sc.config("ci", [quiet, {"run": {"max_steps": n + m}}])
    runner.run(sc, straight, tmp_path / "a", progress=False)
    runner.run(sc, sc.config("ci", [quiet, {"run": {"max_steps": n}}]), tmp_path / "b", progress=False)
    files = sorted(ckpt.folder(tmp_path / "b").glob("ckpt_*.npz"))
    assert len(files) >= 2
    newest = files[-1]
    newest.write_bytes(newest.read_bytes()[: newest.stat().st_size // 2])
    info = runner.run(sc, straight, tmp_path / "b", progress=False, resume=True)
    assert info["resumed_from"] == str(files[-2])
    assert f"checkpoint {newest.name} is unusable" in capsys.readouterr().err
    ma, ida, xa = _final_state(tmp_path / "a")
    mb, idb, xb = _final_state(tmp_path / "b")
    assert ma["step"] == mb["step"] == n + m
    np.testing.assert_array_equal(ida, idb)
    np.testing.assert_array_equal(xa, xb)


@pytest.mark.slow
def test_checkpoints_that_do_not_load_or_match_their_digest_are_refused(tmp_path):
    # an altered array (same size, same zip structure) fails the SHA-256; with every checkpoint bad
    # the resume stops with one line naming each and why, exit 2, no traceback
    out = tmp_path / "run"
    r = subprocess.run(_cli("run", "hydrostatic", "--out", str(out), "--no-progress", "--set", "run.max_steps=3",
                            "--set", "output.vtu=false", "--set", "checkpoint.keep=3"), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-800:]
    files = sorted(ckpt.folder(out).glob("ckpt_*.npz"))
    assert len(files) == 2  # t = 0 and the last step
    with np.load(files[0]) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["x"] = arrays["x"] + 1e-9
    with open(files[0], "wb") as fh:
        np.savez(fh, **arrays)
    with pytest.raises(Exception, match="SHA-256"):
        ckpt.load(files[0])
    files[1].write_bytes(b"not a zip")
    r = subprocess.run(_cli("run", "--resume", str(out), "--no-progress"), capture_output=True, text=True)
    assert r.returncode == 2
    errors = [line for line in r.stderr.splitlines() if line.startswith("tmps: error:")]
    assert "Traceback (most recent call last)" not in r.stderr and len(errors) == 1, r.stderr[-1500:]
    assert "no valid checkpoint" in errors[0] and files[0].name in errors[0] and files[1].name in errors[0]
    assert "not a zip archive" in errors[0]  # the overwritten one, said plainly


@pytest.mark.slow
def test_a_checkpoint_of_another_configuration_is_refused_naming_the_difference(tmp_path):
    sc = scene.load("hydrostatic")
    base = {"output": {"vtu": False}, "run": {"max_steps": 3}}
    runner.run(sc, sc.config("ci", [base]), tmp_path, progress=False)
    other = sc.config("ci", [base, {"fluid": {"viscosity": 2e-6}, "run": {"max_steps": 5}}])
    with pytest.raises(Exception, match=r"fluid\.viscosity = 1e-06.*2e-06"):
        runner.run(sc, other, tmp_path, progress=False, resume=True)
    with pytest.raises(Exception, match="checkpoint of scene 'hydrostatic', not 'dam_break'"):
        runner.run(scene.load("dam_break"), scene.load("dam_break").config("ci", [base]), tmp_path,
                   progress=False, resume=True)


@pytest.mark.slow
def test_a_live_lock_refuses_a_second_writer_and_a_stale_one_is_taken_over(tmp_path):
    # run.lock names a live process (a sleeping child): --resume and --overwrite fail at once with
    # its pid, the folder untouched; once that process is gone the lock is stale and taken over
    import socket

    out = tmp_path / "run"
    common = ["--no-progress", "--set", "run.max_steps=2", "--set", "output.vtu=false"]
    assert subprocess.run(_cli("run", "hydrostatic", "--out", str(out), *common), capture_output=True).returncode == 0
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / "run.lock").write_text(json.dumps({"pid": sleeper.pid, "host": socket.gethostname(),
                                                  "started": "earlier"}))
        before = {p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
        for args in (("run", "--resume", str(out)), ("run", "hydrostatic", "--out", str(out), "--overwrite")):
            r = subprocess.run(_cli(*args, *common), capture_output=True, text=True)
            assert r.returncode == 2 and f"tmps pid {sleeper.pid}" in r.stderr and "Traceback" not in r.stderr
        assert {p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()} == before
    finally:
        sleeper.kill()
        sleeper.wait()
    r = subprocess.run(_cli("run", "--resume", str(out), "--no-progress", "--t-end", "1.0", "--set",
                            "run.max_steps=4"), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-800:]
    assert f"taking over the lock of pid {sleeper.pid}" in r.stderr
    assert not (out / "run.lock").exists()  # released at the end


def test_a_checkpoint_of_another_tmps_version_resumes_with_one_warning(capsys):
    # the same scene and configuration written by another tmps version may still be the user's
    # hours of work: it resumes, with one warning line naming both versions (no error)
    from pathlib import Path
    from tmps import __version__

    sc = scene.load("hydrostatic")
    cfg = sc.config("ci")
    meta = {"scene": "hydrostatic", "config": cfg.to_dict(), "tmps_version": "0.0.1"}
    runner.check_resumable(meta, "hydrostatic", cfg, Path("ckpt_000010.npz"))
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"tmps: warning: ckpt_000010.npz was written by tmps 0.0.1, this is {__version__}"]
    runner.check_resumable({**meta, "tmps_version": __version__}, "hydrostatic", cfg, Path("ckpt_000010.npz"))
    assert capsys.readouterr().err == ""  # its own version: nothing said
