"""Closed loop without the MPC: the real BARC FMU driven by the racing planner and the `pi` controller through
the runner. The car must stay on the track and complete laps; the lap count is checked against an independent
count of the start-line crossings of the true pose."""
from __future__ import annotations

import numpy as np
import pytest

from testbench.envelope import STEP
from testbench.reference.laps import track_metrics
from testbench.reference.track import Track
from testbench.run import run_scenario


def run(track: str, duration: float = 40.0, switch_time: float = 20.0, **reference):
    scenario = {"duration": duration, "seed": 3, "plant": {"initial": {"vx": 0.5}},
                "reference": {"type": "racing", "track": track, "cruise_speed": 1.0, "switch_time": switch_time,
                              **reference},
                "controller": {"type": "pi"}}
    result = run_scenario(scenario)
    assert result.status == "passed" and result.error is None, result.error
    return result


def start_line_crossings(trace, half_width: float) -> np.ndarray:
    """Times at which the true position crosses the start line (X = 0, |Y| < half width) driving along +X."""
    x, y, t = trace["X"], trace["Y"], trace["time"]
    k = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0) & (np.abs(y[1:]) < half_width))
    return t[k] + (0 - x[k]) / (x[k + 1] - x[k]) * STEP


@pytest.fixture(scope="module")
def l_shape_run(barc_fmu):
    return run("l_shape")


def test_pi_stays_on_the_l_shape_and_completes_laps(l_shape_run):
    track, trace = Track.load("l_shape"), l_shape_run.trace
    m = track_metrics(trace, track)
    assert m["track_violations"] == 0 and m["max_abs_ey"] < 0.12
    laps = m["lap_times_s"]
    assert len(laps) == 3
    # independent lap count: the true pose crossing the start line
    crossings = start_line_crossings(trace, track.half_width)
    assert np.cumsum(laps) == pytest.approx(crossings, abs=1e-3)
    assert trace["lap"][-1] == len(laps)  # the planner's own count
    # lap 1 at the 1 m/s cruise (from 0.5 m/s); lap 3 all in racing mode, near the profile's 7.91 s
    assert laps[0] == pytest.approx(track.length / 1.0, abs=0.5)
    assert track.length / 2.7 < laps[2] < 8.2
    assert np.all(trace["mode"] == (trace.time >= 20.0))
    assert l_shape_run.metrics["input_violations"] == 0 and l_shape_run.metrics["rate_violations"] == 0
    assert m["rmse_vx_racing"] < 0.15 and m["rmse_omega_racing"] < 0.3


def test_pi_on_the_oval_with_pose_noise(barc_fmu):
    track = Track.load("oval")
    result = run("oval", duration=30.0, switch_time=12.0, pose_noise=[0.02, 0.01])
    m = track_metrics(result.trace, track)
    assert m["track_violations"] == 0 and m["max_abs_ey"] < 0.15
    assert len(m["lap_times_s"]) >= 4
    assert np.cumsum(m["lap_times_s"]) == pytest.approx(start_line_crossings(result.trace, track.half_width), abs=1e-3)
    assert m["best_lap_s"] < 5.6


def test_ts_mhe_and_ts_mpc_race_a_real_circuit_inside_its_own_widths(barc_fmu, tmp_path):
    """The shipped Norisring scenario (1/10 scale) through the CLI: two laps, checked against the file's widths
    by an independent reading of the CSV (the border points along the file's own normals)."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    from scipy.spatial import cKDTree

    from testbench.report.figures import read_trace

    scenario = Path(__file__).parents[2] / "scenarios" / "circuits" / "norisring.yaml"
    done = subprocess.run([sys.executable, "-m", "testbench", "run", str(scenario), "--out", str(tmp_path / "r")],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    folder = tmp_path / "r" / "circuit_norisring"
    m = json.loads((folder / "metrics.json").read_text())["metrics"]
    assert m["laps_completed"] == 2 and m["track_violations"] == 0 and m["min_border_distance"] > 0.05
    assert len(m["sector_times_s"]) == 6 and sum(m["sector_times_s"]) == pytest.approx(sum(m["lap_times_s"]))
    # independent: the car's distance to the file's borders (scaled, placed like the track) stays positive
    from testbench.reference.circuit import centreline_track

    csv = Path(__file__).parents[2] / "scenarios" / "circuits" / "Norisring.csv"
    track = centreline_track(csv, scale=0.1)
    rows = np.loadtxt(csv, delimiter=",", comments="#")
    cx, cy = track.placement.to_track(rows[:, 0], rows[:, 1])
    p = np.column_stack([cx, cy])
    tangent = np.roll(p, -1, axis=0) - np.roll(p, 1, axis=0)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]]) / np.linalg.norm(tangent, axis=1)[:, None]
    trace = read_trace(folder / "trace.csv")
    car = np.column_stack([trace["X"], trace["Y"]])
    _, nearest = cKDTree(p).query(car)  # the file point the car is beside
    off = np.einsum("ij,ij->i", car - p[nearest], normal[nearest])
    assert np.all(off < 0.1 * rows[nearest, 3]) and np.all(-off < 0.1 * rows[nearest, 2])
    page = (tmp_path / "r" / "index.html").read_text()
    assert "sector 3 [s]" in page and "width left" in page  # the lap table and the local widths' bounds
    assert {"s", "width_left", "width_right"} <= set(read_trace(folder / "track.csv"))
