"""float32 and float64 both work: the dam break `ci` preset in a float32 process."""

import json
import subprocess
import sys

import pytest

from tmps.app import runner, scene

from helpers import CI_FRONT_BOUND, CI_FRONT_SPREAD


@pytest.mark.slow
def test_f32_run_agrees_with_f64(tmp_path):
    cmd = [sys.executable, "-m", "tmps.cli", "run", "dam_break", "--preset", "ci", "--precision", "f32",
           "--out", str(tmp_path / "f32"), "--no-progress", "--set", "output.vtu=false"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    f32 = json.loads((tmp_path / "f32" / "run.json").read_text())
    assert f32["precision"] == "f32" and f32["status"] == "finished"
    sc = scene.load("dam_break")
    f64 = runner.run(sc, sc.config("ci", [{"output": {"vtu": False}}]), tmp_path / "f64", progress=False)
    e32 = f32["summary"]["front_rms_error_martin_moyce"]
    e64 = f64["summary"]["front_rms_error_martin_moyce"]
    # float32 meets the same accuracy bound as float64 ...
    assert e32 < CI_FRONT_BOUND
    # ... and the two agree: particle paths diverge (round-off in a chaotic free-surface flow), so
    # the two front statistics are two draws from the spread of one run's error; they must lie
    # within its width (measured 0.3 points: 11.9 % vs 12.2 %)
    assert abs(e32 - e64) < CI_FRONT_SPREAD
    assert f32["summary"]["max_outside"] == 0
