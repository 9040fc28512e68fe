"""Runs on the real BARC FMU: the timing contract, determinism, result files, errors that keep partial results."""
from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from testbench.errors import InputError
from testbench.plant.barc import BarcParameters, rk4_step
from testbench.runner import load_suite, prepare_out_dir, run_scenario, run_suite
from testbench.trace import COLUMNS, Trace

PI = {
    "name": "pi_short", "duration": 3.0, "seed": 7, "plant": {"initial": {"vx": 1.0}},
    "reference": {"type": "signals", "vx": 1.3, "omega": {"type": "sine", "amplitude": 0.5, "frequency": 0.3}},
    "controller": {"type": "pi"}, "criteria": {"rmse_vx": {"max": 0.5}, "rate_violations": {"max": 0}},
}
OPEN = {
    "name": "open", "duration": 2.0, "noise": "none", "plant": {"initial": {"vx": 1.2, "psi": 0.3}},
    "reference": {"type": "signals", "delta": {"type": "sine", "amplitude": 0.1, "frequency": 1.0}, "a": 1.0},
}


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


def test_suite_files(barc_fmu, tmp_path):
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "a.yaml").write_text(json.dumps(PI))
    (tmp_path / "s" / "b.yaml").write_text(json.dumps({**PI, "name": "fails", "criteria": {"rmse_vx": {"max": 1e-9}}}))
    (tmp_path / "s" / "base.yaml").write_text(json.dumps({**PI, "name": "base", "abstract": True}))
    scenarios = load_suite([tmp_path / "s"])
    assert [s.name for s in scenarios] == ["pi_short", "fails"]  # abstract files are skipped
    out = prepare_out_dir(tmp_path / "out", overwrite=False)
    results = run_suite(scenarios, out)
    assert [r.status for r in results] == ["passed", "failed"]
    summary = json.loads((out / "summary.json").read_text())
    assert [s["scenario"] for s in summary] == ["pi_short", "fails"]
    assert summary[1]["checks"][0] == {"metric": "rmse_vx", "op": "<=", "limit": 1e-9,
                                       "value": results[1].metrics["rmse_vx"], "passed": False}
    suite = ET.parse(out / "junit.xml").getroot()
    assert suite.get("tests") == "2" and suite.get("failures") == "1"
    assert suite.find("testcase[@name='fails']/failure") is not None
    assert (out / "index.html").stat().st_size > 1000
    with pytest.raises(InputError, match="already holds results"):
        prepare_out_dir(out, overwrite=False)
    assert prepare_out_dir(out, overwrite=True) == out and not (out / "summary.json").exists()


def test_default_out_dir_is_new_and_latest_points_to_it(tmp_path):
    first = prepare_out_dir(None, False, reports=tmp_path)
    second = prepare_out_dir(None, False, reports=tmp_path)
    assert first != second and first.is_dir() and second.is_dir()
    assert (tmp_path / "latest").resolve() == second.resolve()


def test_duplicate_names_are_refused(barc_fmu, tmp_path):
    for n in ("a", "b"):
        (tmp_path / f"{n}.yaml").write_text(json.dumps(PI))
    with pytest.raises(InputError, match="also used by"):
        load_suite([tmp_path])


class _Echo:
    """A block whose info keys change over the run (one appears at step 2) and that fails at step `fail_at`."""

    preview = 1

    def __init__(self, kind: str, fail_at: int | None = None):
        self.kind, self.fail_at, self.k = kind, fail_at, 0
        self.info: dict[str, float] = {}

    def reset(self, seed, x0, u0):
        self.k = 0

    def make_step(self, *args):
        k, self.k = self.k, self.k + 1
        if k == self.fail_at:
            raise RuntimeError("block failed")
        self.info = {f"{self.kind}_k": float(k), **({f"{self.kind}_late": 10.0 * k} if k >= 2 else {})}
        if self.kind == "est":
            return np.array([args[0][0], np.nan, args[0][1]])
        if self.kind == "ref":
            return np.array([[1.0 + 0.1 * k, 0.0]])
        return np.array([0.01 * k, 0.5])


def test_master_collects_rows_and_info_columns_and_keeps_them_on_failure():
    """The master's trace: one row per step, info columns in the order first seen (NaN before a key appears),
    and on a failure the rows recorded before it, with the step and time in the message."""
    from testbench.plant.barc import BarcPlant
    from testbench.simulator import Loop, RunAborted, simulate

    def loop(fail_at=None):
        return Loop(plant=BarcPlant(initial={"vx": 1.0}), reference=_Echo("ref"), estimator=_Echo("est"),
                    controller=_Echo("ctrl", fail_at), noise_std={"vx": 0.0, "omega": 0.0})

    trace = simulate(loop(), 5, 1 / 30, np.random.default_rng(0))
    assert len(trace) == 5 and trace.columns == [*COLUMNS, "est_k", "ctrl_k", "ref_k", "est_late", "ctrl_late",
                                                 "ref_late"]
    np.testing.assert_array_equal(trace["ctrl_k"], np.arange(5.0))
    np.testing.assert_array_equal(trace["ref_late"], [np.nan, np.nan, 20.0, 30.0, 40.0])
    np.testing.assert_array_equal(trace["delta"], 0.01 * np.arange(5))
    np.testing.assert_array_equal(trace["vx_ref"], 1.0 + 0.1 * np.arange(5))
    assert np.array_equal(trace["vx_hat"], trace["vx_meas"]) and np.all(np.isnan(trace["vy_hat"]))
    assert np.all(trace["ctrl_time_s"] > 0) and np.all(trace["est_time_s"] > 0)
    with pytest.raises(RunAborted, match=r"RuntimeError: block failed \(step 3, t=0.100 s\)") as exc:
        simulate(loop(fail_at=3), 5, 1 / 30, np.random.default_rng(0))
    partial = exc.value.trace
    assert len(partial) == 3 and partial.columns == trace.columns
    np.testing.assert_array_equal(partial["vx"], trace["vx"][:3])
