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
             "reference": {"type": "signals", "delta": 0.0, "a": {"type": "steps", "times": [0.1],
                                                                  "values": [-1.0, float("nan")]}}}
    result = run_scenario(brake, out_dir=tmp_path)
    assert result.status == "error" and "non-finite input delta=0, a=nan" in result.error
    # the manoeuvre gives a = NaN from t = 0.1 s, the 4th step: the FMU refuses it, 4 rows are kept
    assert len(result.trace) == 4
    saved = json.loads((tmp_path / "brake" / "metrics.json").read_text())
    assert saved["status"] == "error" and saved["error"] == result.error
    assert len(Trace.from_csv(tmp_path / "brake" / "trace.csv")) == 4


def test_time_limit(barc_fmu):
    result = run_scenario({**PI, "duration": 600.0, "time_limit": 0.2})
    assert result.status == "error" and "time limit" in result.error and 0 < len(result.trace) < 18000


def test_launch_from_rest_through_the_master(barc_fmu):
    """TS-MHE + TS-MPC from rest: the brake holds the car while the reference is 0, the PI law launches it below
    the model's envelope, the MPC takes over and settles at 2 m/s; every bound is respected."""
    result = run_scenario({
        "name": "launch", "duration": 6.0, "seed": 2, "plant": {"initial": {"vx": 0.0}},
        "reference": {"type": "signals", "vx": {"type": "step", "final": 2.0, "time": 0.5}, "omega": 0.0},
        "estimator": {"type": "ts-mhe"}, "controller": {"type": "ts-mpc"}})
    tr, m = result.trace, result.metrics
    assert result.status == "passed", result.error
    held = tr.time < 0.5
    assert np.all(tr["vx"][held] == 0.0) and np.all(tr["X"][held] == 0.0)  # at rest, exactly
    low = tr["ctrl_low_speed"] == 1.0
    assert low[0] and not low[-1] and np.all(np.diff(low.astype(int)) <= 0)  # one hand-over, to the MPC
    assert np.all(tr["vx"][low] < 0.2) and m["ctrl_low_speed_steps"] == int(low.sum())
    assert m["est_low_speed_steps"] > 0 and np.all(tr["vx_hat"][tr["est_low_speed"] == 1.0] < 0.15)
    assert np.max(np.abs(tr["vx"][tr.time >= 3.0] - 2.0)) < 0.01
    assert m["input_violations"] == m["rate_violations"] == m["mpc_failures"] == m["mhe_failures"] == 0
    assert np.all(np.isfinite(tr["mpc_failed"][~low])) and np.all(np.isnan(tr["mpc_failed"][low]))


def test_braking_to_a_stop_ends_the_run_on_its_condition(barc_fmu, tmp_path):
    """TS-MHE + TS-MPC brake along a reference ramp to 0; the PI law and then the brake take over below 0.1 m/s;
    `stop_when` ends the run once the car has stood still for 1 s: recorded, not an error."""
    result = run_scenario({
        "name": "stop", "duration": 10.0, "seed": 3, "plant": {"initial": {"vx": 1.5}},
        "reference": {"type": "signals", "vx": {"type": "ramp", "from": 1.5, "to": 0.0, "start": 1.0, "end": 2.5},
                      "omega": 0.0},
        "estimator": {"type": "ts-mhe"}, "controller": {"type": "ts-mpc"},
        "stop_when": {"vx": {"below": 1e-3}, "time_after": 1.0, "hold": 1.0},
        "criteria": {"stop_time_s": {"max": 4.0}}}, out_dir=tmp_path)
    tr = result.trace
    assert result.status == "passed" and result.error is None
    stopped = json.loads((tmp_path / "stop" / "metrics.json").read_text())["stopped"]
    assert stopped == {"time": tr.time[-1], "condition": "vx < 0.001 from t = 1 s for 1 s"}
    assert 2.5 < stopped["time"] < 4.0 and len(tr) < 300 and result.metrics["stop_time_s"] == stopped["time"]
    rest = tr.time > tr.time[-1] - 1.0 + 1e-9  # the 30 rows after the first one below 1e-3 m/s
    assert np.all(tr["vx"][rest] == 0.0) and np.ptp(tr["X"][rest]) == 0.0 and np.all(tr["vx"] >= 0.0)
    assert np.all(tr["a"][rest][-5:] == -1.0)  # held by the brake
    assert result.metrics["mpc_failures"] == result.metrics["rate_violations"] == 0


def test_coast_down_through_the_master_stops_at_the_coulomb_solution(barc_fmu):
    """Open loop, a = 0 from 2 m/s: vx = 2 - mu g t; the run ends at the first row with vx < 0.05."""
    p = BarcParameters()
    result = run_scenario({"name": "coast", "duration": 5.0, "noise": "none", "plant": {"initial": {"vx": 2.0}},
                           "reference": {"type": "signals", "delta": 0.0, "a": 0.0},
                           "stop_when": {"vx": {"below": 0.05}, "time_after": 1.0}})
    expected = np.ceil((2.0 - 0.05) / (p.mu * p.g) * 30) / 30
    assert result.status == "passed" and result.metrics["stop_time_s"] == pytest.approx(expected, abs=1e-12)
    np.testing.assert_allclose(result.trace["vx"], 2.0 - p.mu * p.g * result.trace.time, rtol=0, atol=1e-12)


def test_windowed_and_per_mode_criteria_are_computed_on_their_rows(barc_fmu, tmp_path):
    result = run_scenario({
        "name": "windows", "duration": 8.0, "seed": 1, "evaluate_from": 0.5,
        "reference": {"type": "racing", "switch_time": 4.0, "cruise_speed": 1.0}, "controller": {"type": "pi"},
        "criteria": {"rmse_vx": [{"max": 0.2, "from": 2, "to": 3}, {"max": 0.2, "mode": "racing"}],
                     "rate_violations": {"max": 0, "mode": "cruise", "to": 6}}}, out_dir=tmp_path)
    tr, m = result.trace, result.metrics
    rows = (tr.time >= 2 - 1e-9) & (tr.time <= 3 + 1e-9)
    assert m["rmse_vx[2..3 s]"] == pytest.approx(np.sqrt(np.mean((tr["vx"] - tr["vx_ref"])[rows] ** 2)), rel=1e-12)
    assert m["rmse_vx[racing]"] == pytest.approx(m["rmse_vx_racing"], rel=1e-12)  # the planner's own per-mode value
    assert m["rate_violations[cruise, ..6 s]"] == 0
    saved = json.loads((tmp_path / "windows" / "metrics.json").read_text())
    assert [c["metric"] for c in saved["checks"]] == ["rmse_vx[2..3 s]", "rmse_vx[racing]",
                                                      "rate_violations[cruise, ..6 s]"]
    assert result.status == "passed"


USER_REFERENCE = '''
import numpy as np


class Constant:
    info = {}

    def __init__(self, declared):
        if declared:
            self.metric_names = ("laps_of_honour",)

    def reset(self, seed, x0, u0):
        pass

    def make_step(self, t, plant, n):
        return np.tile([1.0, 0.0], (n, 1))

    def metrics(self, trace, evaluate_from):
        return {"laps_of_honour": 3.0}


def declared(settings, context):
    return Constant(True)


def undeclared(settings, context):
    return Constant(False)
'''


USER_CONTROLLER = '''
import numpy as np


class Hold:
    """A third-party controller that adds a result file of its own."""

    info = {}
    preview = 1

    def reset(self, seed, x0, u0):
        pass

    def make_step(self, x_hat, ref):
        return np.array([0.0, 0.2])

    def files(self, trace):
        return {"hold.csv": f"rows\\n{len(trace)}\\n"}


def hold(settings, context):
    return Hold()
'''


def test_any_block_adds_result_files(barc_fmu, tmp_path, monkeypatch):
    """A controller's `files(trace)` are written beside the trace, as a reference source's are."""
    (tmp_path / "userctl.py").write_text(USER_CONTROLLER)
    monkeypatch.syspath_prepend(str(tmp_path))
    result = run_scenario({"name": "held", "duration": 1.0, "plant": {"initial": {"vx": 1.0}},
                           "reference": {"type": "signals", "vx": 1.0}, "controller": {"type": "userctl:hold"}},
                          tmp_path / "out")
    assert result.files == {"hold.csv": "rows\n30\n"}
    assert (tmp_path / "out" / "held" / "hold.csv").read_text() == "rows\n30\n"


USER_TRACK_REFERENCE = '''
import numpy as np

from testbench.reference.track import Track


class OnTrack:
    """A third-party source that only has a `track`: the run draws it (track.csv, track_half_width)."""

    info = {}

    def __init__(self):
        self.track = Track.load(Track.find("oval"))

    def reset(self, seed, x0, u0):
        pass

    def make_step(self, t, plant, n):
        return np.tile([1.0, 0.0], (n, 1))


def on_track(settings, context):
    return OnTrack()
'''


def test_a_source_with_a_track_gets_its_track_drawn(barc_fmu, tmp_path, monkeypatch):
    from testbench.reference.track import Track
    from testbench.reference.trackfile import track_csv

    (tmp_path / "usertrack.py").write_text(USER_TRACK_REFERENCE)
    monkeypatch.syspath_prepend(str(tmp_path))
    result = run_scenario({"name": "oval", "duration": 0.5, "plant": {"initial": {"vx": 1.0}},
                           "reference": {"type": "usertrack:on_track"}, "controller": {"type": "pi"}})
    oval = Track.load(Track.find("oval"))
    assert result.files["track.csv"] == track_csv(oval) and "X_line" not in result.files["track.csv"]
    assert result.metrics["track_half_width"] == oval.half_width


def test_criteria_on_metrics_a_block_reports(barc_fmu, tmp_path, monkeypatch):
    """A block's own metric: declared (`metric_names`) it is checked before the run like a built-in one;
    reported without a declaration it is accepted and checked after the run, where a name it does not report
    fails its check."""
    from testbench.errors import InputError
    from testbench.loop import validate

    (tmp_path / "userref.py").write_text(USER_REFERENCE)
    monkeypatch.syspath_prepend(str(tmp_path))
    base = {"duration": 1.0, "controller": {"type": "pi"}}
    ok = run_scenario({**base, "reference": {"type": "userref:declared"},
                       "criteria": {"laps_of_honour": {"min": 3}}})
    assert ok.status == "passed" and ok.metrics["laps_of_honour"] == 3.0
    with pytest.raises(InputError, match="unknown metric 'laps_of_honor'; did you mean 'laps_of_honour'"):
        validate({**base, "reference": {"type": "userref:declared"}, "criteria": {"laps_of_honor": {"min": 3}}})
    late = run_scenario({**base, "reference": {"type": "userref:undeclared"},
                         "criteria": {"laps_of_honour": {"min": 3}, "laps_of_honor": {"min": 3}}})
    assert [(c.metric, c.passed, c.value) for c in late.checks] == [("laps_of_honour", True, 3.0),
                                                                    ("laps_of_honor", False, None)]


USER_INPUTS = '''
import numpy as np

from testbench.blocks import PLANT_INPUTS


class Inputs:
    """A third-party source of the plant inputs: it declares them as its columns."""

    info = {}
    columns = PLANT_INPUTS

    def reset(self, seed, x0, u0):
        pass

    def make_step(self, t, plant, n):
        return np.tile([0.05, 0.3], (n, 1))


def inputs(settings, context):
    return Inputs()
'''


def test_an_open_loop_is_what_the_blocks_declare(barc_fmu, tmp_path, monkeypatch):
    """The open loop is declared by the blocks' columns (`PLANT_INPUTS`), not by their names: a third-party
    source of the plant inputs drives the `open-loop` controller (its rows applied as they are, no references
    recorded); references under `open-loop`, or plant inputs under a closed-loop controller, are input errors at
    `reference`."""
    from testbench.errors import InputError
    from testbench.loop import validate

    (tmp_path / "userinputs.py").write_text(USER_INPUTS)
    monkeypatch.syspath_prepend(str(tmp_path))
    base = {"name": "ol", "duration": 0.5, "plant": {"initial": {"vx": 1.0}}}
    result = run_scenario({**base, "reference": {"type": "userinputs:inputs"}, "controller": {"type": "open-loop"}})
    assert result.status == "passed"
    np.testing.assert_array_equal(result.trace["delta"], 0.05)
    np.testing.assert_array_equal(result.trace["a"], 0.3)
    assert np.isnan(result.trace["vx_ref"]).all()
    for reference, controller in (({"type": "path", "points": [[0.0, 0.0], [5.0, 0.0]], "speed": 1.0}, "open-loop"),
                                  ({"type": "userinputs:inputs"}, "pi")):
        with pytest.raises(InputError, match="reference channels must be") as err:
            validate({**base, "reference": reference, "controller": {"type": controller}})
        assert err.value.key == "reference"
