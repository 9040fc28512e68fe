"""One run on the real BARC FMU: the timing contract, determinism, errors that keep partial results."""
from __future__ import annotations

import json

import numpy as np
import pytest
from scenarios_data import OPEN, PI  # tests/ is on sys.path

from testbench.plant.barc import BarcParameters, rk4_step
from testbench.run import run_scenario
from testbench.trace import COLUMNS, Trace


def test_trace_columns_and_timing_contract(barc_fmu):
    result = run_scenario(OPEN)
    tr = result.trace
    assert result.status == "passed" and tr.columns[: len(COLUMNS)] == list(COLUMNS) and len(tr) == 60
    assert tr.time == pytest.approx(np.arange(60) / 30)
    # row k holds the state at t_k and the input held over [t_k, t_k + h): replay with the Python reference
    s = np.array([tr[k][0] for k in ("vx", "vy", "omega", "X", "Y", "psi")])
    assert s == pytest.approx([1.2, 0, 0, 0, 0, 0.3])
    p = BarcParameters()
    for k in range(59):
        s = rk4_step(s, np.array([tr["delta"][k], tr["a"][k]]), 1 / 30, p)
        got = np.array([tr[c][k + 1] for c in ("vx", "vy", "omega", "X", "Y", "psi")])
        np.testing.assert_allclose(got, s, atol=1e-10)
    assert tr["delta"] == pytest.approx(0.1 * np.sin(2 * np.pi * tr.time))
    assert np.all(np.isnan(tr["vx_ref"])) and np.all(np.isnan(tr["omega_ref"]))  # open loop: no references
    assert np.array_equal(tr["vx_meas"], tr["vx"])  # noise: none
    assert np.all(np.isnan(tr["vy_hat"])) and np.array_equal(tr["vx_hat"], tr["vx_meas"])


def test_noise_is_seeded_and_has_the_paper_level(barc_fmu):
    a, b = run_scenario(PI), run_scenario(PI)
    c = run_scenario({**PI, "seed": 8})
    for col in ("vx", "vx_meas", "delta", "a"):
        np.testing.assert_array_equal(a.trace[col], b.trace[col])
    assert not np.array_equal(a.trace["vx_meas"], c.trace["vx_meas"])
    long = run_scenario({**PI, "duration": 20.0})
    noise = long.trace["vx_meas"] - long.trace["vx"]
    assert np.std(noise) == pytest.approx(1e-3, rel=0.1) and abs(np.mean(noise)) < 2e-4
    assert np.std(long.trace["omega_meas"] - long.trace["omega"]) == pytest.approx(2e-4, rel=0.1)


def test_closed_loop_pi_tracks_and_respects_bounds(barc_fmu):
    result = run_scenario({**PI, "duration": 10.0, "evaluate_from": 2.0})
    assert result.status == "passed", result.checks
    assert result.metrics["rmse_vx"] < 0.05 and result.metrics["rmse_omega"] < 0.05
    assert result.metrics["input_violations"] == 0 and result.metrics["rate_violations"] == 0


def test_plant_error_ends_the_run_with_a_partial_trace(barc_fmu, tmp_path):
    brake = {**OPEN, "name": "brake", "plant": {"initial": {"vx": 0.3}}, "duration": 3.0,
             "reference": {"type": "signals", "delta": 0.0, "a": -1.0}}
    result = run_scenario(brake, out_dir=tmp_path)
    assert result.status == "error" and "vx" in result.error
    # a = -1 - mu*g: vx reaches vx_min = 0.05 after (0.3 - 0.05) / 1.981 s = 0.126 s, in the 4th step
    assert len(result.trace) == 4
    saved = json.loads((tmp_path / "brake" / "metrics.json").read_text())
    assert saved["status"] == "error" and saved["error"] == result.error
    assert len(Trace.from_csv(tmp_path / "brake" / "trace.csv")) == 4


def test_time_limit(barc_fmu):
    result = run_scenario({**PI, "duration": 600.0, "time_limit": 0.2})
    assert result.status == "error" and "time limit" in result.error and 0 < len(result.trace) < 18000
