"""The vehicle envelope: BARC's default, the scenario's `vehicle:` section, the FMU's declared input limits, and
every bound of the loop (controllers, estimators, metrics, report) taken from it."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from scenarios_data import OPEN, PI  # tests/ is on sys.path

from testbench import envelope
from testbench.errors import InputError
from testbench.loop import build_loop
from testbench.metrics import compute_metrics
from testbench.plant.build import builtin_fmus
from testbench.report.suite import run_vehicle
from testbench.run import run_scenario
from testbench.scenario import load_scenario
from testbench.trace import Trace
from testbench.vehicle import Vehicle

TOL = 1e-9


def test_the_default_is_barc_and_reproduces_its_per_step_bounds_exactly():
    v = Vehicle()
    np.testing.assert_array_equal(v.x_min, envelope.X_MIN)
    np.testing.assert_array_equal(v.x_max, envelope.X_MAX)
    np.testing.assert_array_equal(v.u_min, envelope.U_MIN)
    np.testing.assert_array_equal(v.u_max, envelope.U_MAX)
    assert v.du_max(1.0 / 30.0).tolist() == envelope.DU_MAX.tolist()  # the same doubles, not only close
    assert (v.steer_rate, v.accel_rate) == (1.5, 15.0)
    assert v.du_max(0.01).tolist() == pytest.approx([0.015, 0.15])
    assert Vehicle.from_mapping(v.to_dict()) == v  # what metrics.json records reads back


def _steer_demanding(controller: dict, vehicle: dict | None = None) -> dict:
    """A yaw-rate step that needs about 0.25 rad of steering at 1 m/s (kinematic: (lf + lr) omega / vx)."""
    sc = {"name": "narrow", "duration": 4.0, "seed": 3, "plant": {"initial": {"vx": 1.0}},
          "reference": {"type": "signals", "vx": 1.0, "omega": {"type": "step", "final": 1.0, "time": 0.5}},
          "estimator": {"type": "ts-mhe"} if controller["type"] == "ts-mpc" else {"type": "measured"},
          "controller": controller}
    return {**sc, "vehicle": vehicle} if vehicle is not None else sc


@pytest.mark.parametrize("controller", [{"type": "pi"}, {"type": "ts-mpc"}])
def test_a_narrower_steering_limit_and_rate_are_respected_by_the_controllers(barc_fmu, controller):
    wide = run_scenario(_steer_demanding(controller))
    assert np.max(np.abs(wide.trace["delta"])) > 0.12  # BARC's limit lets it steer more than the narrow one
    narrow = run_scenario(_steer_demanding(controller, {"steer": 0.08, "steer_rate": 0.6}))
    delta = narrow.trace["delta"]
    assert np.max(np.abs(delta)) <= 0.08 + TOL
    assert np.max(np.abs(np.diff(delta))) <= 0.6 / 30 + TOL
    assert np.max(np.abs(delta)) == pytest.approx(0.08)  # it uses what it may
    assert narrow.metrics["input_violations"] == 0 and narrow.metrics["rate_violations"] == 0
    assert narrow.meta["provenance"]["settings"]["vehicle"]["steer"] == 0.08


def test_input_and_rate_violations_count_against_the_vehicle(barc_fmu):
    barc = run_scenario(OPEN)  # open loop: delta = 0.1 sin(2 pi t), inside BARC's 0.249 rad
    assert barc.metrics["input_violations"] == 0 and barc.metrics["rate_violations"] == 0
    narrow = run_scenario({**OPEN, "vehicle": {"steer": 0.05, "steer_rate": 0.5}})
    delta = narrow.trace["delta"]
    np.testing.assert_array_equal(delta, barc.trace["delta"])  # the manoeuvre is applied as written
    assert narrow.metrics["input_violations"] == int(np.sum(np.abs(delta) > 0.05)) > 0
    assert narrow.metrics["rate_violations"] == int(np.sum(np.abs(np.diff(delta)) > 0.5 / 30)) > 0


def test_compute_metrics_uses_the_vehicle_at_the_step():
    t = np.arange(6) * 0.1
    cols = {c: np.full(6, np.nan) for c in ("vx", "vx_ref", "omega", "omega_ref", "vx_hat", "vy_hat", "omega_hat",
                                            "vx_meas", "omega_meas", "vy", "X", "Y", "psi", "ctrl_time_s",
                                            "est_time_s")}
    trace = Trace({"time": t, **cols, "delta": np.array([0, 0.1, 0.2, 0.2, 0.3, 0.3]), "a": np.zeros(6)})
    wide = compute_metrics(trace, step=0.1)  # BARC: |delta| <= 0.249, 1.5 rad/s * 0.1 s = 0.15 rad per step
    assert wide["input_violations"] == 2 and wide["rate_violations"] == 0
    narrow = compute_metrics(trace, step=0.1, vehicle=Vehicle(steer=0.15, steer_rate=0.5))
    assert narrow["input_violations"] == 4 and narrow["rate_violations"] == 3  # steps of 0.1 rad > 0.05


@pytest.mark.parametrize("section, key, line, text", [
    ("  speed: [3.0, 1.0]\n", "vehicle.speed", 4, "low end must be below the high end"),
    ("  steer: -0.1\n", "vehicle.steer", 4, "greater than 0"),
    ("  accel: [1.0, 4.0]\n", "vehicle.accel", 4, "must hold 0"),
    ("  width: 1.8\n  yaw_rate: fast\n", "vehicle.yaw_rate", 5, "not a number"),
    ("  stear: 0.1\n", "vehicle.stear", 4, "steer"),
])
def test_bad_vehicle_values_name_the_file_key_and_line(tmp_path, section, key, line, text):
    path = tmp_path / "bad.yaml"
    path.write_text("name: bad\nduration: 1.0\nvehicle:\n" + section)
    with pytest.raises(InputError) as err:
        load_scenario(path)
    assert (err.value.file, err.value.key, err.value.line) == (str(path), key, line) and text in err.value.message
    cli = subprocess.run([sys.executable, "-m", "testbench", "validate", str(path)], capture_output=True, text=True)
    assert cli.returncode == 2 and f"{path}:{line} [{key}]" in cli.stderr and "Traceback" not in cli.stderr


def _declaring_limits(folder: Path) -> Path:
    """BARC's FMU source with its steering input renamed `steer_cmd` and min/max declared on both inputs."""
    shutil.copytree(builtin_fmus()["BARC"], folder)
    md = folder / "modelDescription.xml"
    root = ET.fromstring(md.read_bytes())
    for var in root.find("ModelVariables"):
        real = var.find("Real")
        if var.get("name") == "delta":
            var.set("name", "steer_cmd")
            real.set("min", "-0.1"), real.set("max", "0.1")
        elif var.get("name") == "a":
            real.set("min", "-0.5"), real.set("max", "2.0")
    md.write_bytes(ET.tostring(root, xml_declaration=True, encoding="UTF-8"))
    return folder


def test_the_fmus_declared_input_limits_are_the_default_limits(tmp_path):
    fmu = _declaring_limits(tmp_path / "limited")
    plant = {"fmu": str(fmu), "mapping": {"delta": "steer_cmd"}, "initial": {"vx": 1.0}}
    sc = {**PI, "name": "declared", "duration": 2.0, "plant": plant,
          "reference": {"type": "signals", "vx": 2.0, "omega": 1.5}}
    _, blocks = build_loop(load_scenario(sc))
    assert blocks.vehicle == Vehicle(steer=0.1, accel=(-0.5, 2.0))
    result = run_scenario(sc)
    assert np.max(np.abs(result.trace["delta"])) == pytest.approx(0.1)  # the PI law saturates at the FMU's limit
    assert result.metrics["input_violations"] == 0
    assert result.meta["provenance"]["settings"]["vehicle"]["accel"] == [-0.5, 2.0]
    # the scenario's own bound wins over the FMU's; the other keys keep the FMU's
    _, given = build_loop(load_scenario({**sc, "vehicle": {"steer": 0.05}}))
    assert (given.vehicle.steer, given.vehicle.accel) == (0.05, (-0.5, 2.0))


def test_the_report_reads_the_vehicle_back_from_metrics_json(barc_fmu, tmp_path):
    run_scenario({**OPEN, "vehicle": {"steer": 0.05, "width": 1.8}}, out_dir=tmp_path)
    meta = json.loads(next(tmp_path.rglob("metrics.json")).read_text())
    assert run_vehicle(meta) == Vehicle(steer=0.05, width=1.8)
    assert run_vehicle({}) == Vehicle()  # a result that records none: BARC's


def _written(data: dict) -> Path:
    """A scenario mapping as a file in a fresh folder."""
    import tempfile

    path = Path(tempfile.mkdtemp()) / f"{data['name']}.yaml"
    path.write_text(json.dumps(data))
    return path


def test_a_ts_model_learned_at_another_step_is_refused_with_both_steps(shipped_model):
    sc = load_scenario({"name": "fast", "duration": 1.0, "step": 0.02, "controller": {"type": "ts-mpc"},
                        "reference": {"type": "signals", "vx": 1.0, "omega": 0.0}})
    with pytest.raises(InputError) as err:
        build_loop(sc)
    assert "discrete at 0.0333333 s (the step it was learned at)" in err.value.message and "step is 0.02 s" in err.value.message
    assert err.value.key == "step"
    cli = subprocess.run([sys.executable, "-m", "testbench", "validate", str(_written(sc.data))],
                         capture_output=True, text=True, check=False)
    assert cli.returncode == 2 and "[step]: the TS model barc_ts.json is discrete at 0.0333333 s" in cli.stderr


def test_path_following_references_keep_the_vehicles_yaw_rate_bound(barc_fmu):
    iso = {"name": "iso", "duration": 4.0, "noise": "none", "plant": {"initial": {"vx": 1.5}},
           "reference": {"type": "iso3888-2", "line": "centre"}, "controller": {"type": "pi"}}
    barc = run_scenario(iso)
    assert np.max(np.abs(barc.trace["omega_ref"])) > 0.6
    narrow = run_scenario({**iso, "vehicle": {"yaw_rate": 0.6}})
    assert np.max(np.abs(narrow.trace["omega_ref"])) == pytest.approx(0.6)


def test_the_reports_bound_lines_are_the_runs_vehicle(barc_fmu, tmp_path):
    import re

    from testbench.report.figures import read_trace, run_figures
    from testbench.report.suite import _views
    from testbench.results import RunRecord

    run_scenario({**OPEN, "name": "drawn", "vehicle": {"steer": 0.05, "steer_rate": 0.6, "speed": [0.5, 2.0]}},
                 out_dir=tmp_path)
    folder = tmp_path / "drawn"
    rec = RunRecord.from_json(json.loads((folder / "metrics.json").read_text()))
    figs = run_figures(read_trace(folder / "trace.csv"), _views(rec, folder))
    payloads = re.findall(r'<script type="application/json">(.*?)</script>', "".join(figs), re.S)
    bounds = [spec["bounds"] for spec in map(json.loads, payloads) if "bounds" in spec]
    assert {"max": 2.0, "min": 0.5} in bounds  # vx
    assert {"max": 0.05, "min": -0.05} in bounds  # delta
    assert {"+Δmax": pytest.approx(0.02), "−Δmax": pytest.approx(-0.02)} in bounds  # 0.6 rad/s at 1/30 s
