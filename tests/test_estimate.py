"""`testbench estimate`: an estimator over a recording without a plant, written as a run folder."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from testbench.recording import ODOM, write_recording
from testbench.trace import Trace

SETTINGS = {"data": {"time": ["t_s", "t_ns"], "scale": {"omega": 0.0174533},
                     "signals": {"delta": "cmd.steer", "a": "cmd.accel", "vx": "odom.v_long", "vy": None,
                                 "omega": "imu.yaw_rate"}}}


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "testbench", *args], cwd=cwd, capture_output=True, text=True,
                          check=False, timeout=600)


@pytest.mark.parametrize("estimator", ["ekf", "ts-mhe"])
def test_estimate_over_a_log_writes_a_run_folder(tmp_path, barc_fmu, estimator):
    write_recording(tmp_path / "run1", duration=8.0, seed=3, fmu="BARC")  # drives, no stop within 8 s
    (tmp_path / "read.yaml").write_text(json.dumps(SETTINGS))
    done = cli("estimate", "run1", "--estimator", estimator, "--settings", "read.yaml", "--out", "out", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    run = tmp_path / "out" / "1_run1"
    trace = Trace.from_csv(run / "trace.csv")
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["status"] == "passed" and metrics["provenance"]["settings"]["estimator"]["type"] == estimator
    assert (tmp_path / "out" / "index.html").is_file() and (run / "trace.units.json").is_file()
    truth = np.loadtxt(tmp_path / "run1" / "truth.csv", delimiter=",", skiprows=1)
    t_truth = (truth[:, 0] - truth[0, 0]) + truth[:, 1] * 1e-9
    # trace times are from the recording's first whole second: the truth on the same clock
    true_vx = np.interp(trace.time, t_truth, truth[:, 2])
    moving = true_vx > 0.5
    # the estimate is nearer the car's true speed than the odometry it was given
    assert np.sqrt(np.mean((trace["vx_hat"] - true_vx)[moving] ** 2)) < ODOM.noise
    judged = metrics["metrics"]["judged_steps"]
    assert 0 < judged <= len(trace) and metrics["metrics"]["steps"] == judged
    inside = (trace["vx"] >= 0.1) & (trace["vx"] <= 2.7)
    assert judged <= inside.sum()
    assert cli("export", str(run), "--format", "csv", cwd=tmp_path).returncode == 0
