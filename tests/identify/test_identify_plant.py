"""`testbench identify --plant SCENARIO`: a scenario's plant (the hi-fi FMU under its own names, other
parameters) learned inside the scenario's envelope at its step; `model: FILE` takes the recorded envelope and
refuses a step or an envelope the model does not cover."""
from __future__ import annotations

import json
from dataclasses import replace
import subprocess
import sys

import numpy as np
import pytest

from testbench.errors import InputError
from testbench.identify import IdentifySettings, generate_dataset
from testbench.identify.plant import scenario_plant
from testbench.vehicle import Vehicle

PLANT = """name: heavy_hifi
duration: 2
step: 0.05
plant:
  fmu: BARC_HiFi
  parameters: {{mass: 3.0}}
vehicle:
  speed: [0.5, 2.5]
  yaw_rate: 1.5
"""
SETTINGS = "seed: 3\ntrajectories: 12\nsteps: 120\nhorizon: 20\nvertex_contraction: null\nanfis: {epochs: 4}\n"
USE = """name: use
duration: 1
step: {step}
model: model.json
{vehicle}
plant:
  fmu: BARC_HiFi
  initial: {{vx: 1.0}}
reference: {{type: signals, vx: 1.0, omega: 0.0}}
controller: {{type: ts-mpc}}
estimator: {{type: ts-mhe}}
"""


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    """The model and report `testbench identify --plant` writes for the heavy hi-fi scenario."""
    tmp = tmp_path_factory.mktemp("plant")
    (tmp / "plant.yaml").write_text(PLANT.format())
    (tmp / "small.yaml").write_text(SETTINGS)
    proc = subprocess.run([sys.executable, "-m", "testbench", "identify", "--plant", str(tmp / "plant.yaml"),
                           "--settings", str(tmp / "small.yaml"), "--out", str(tmp / "model.json"),
                           "--report", str(tmp / "report")], capture_output=True, text=True, timeout=300)
    assert proc.returncode in (0, 1), proc.stderr  # 1: the tiny budget's model may fail the consistency check
    return tmp, json.loads((tmp / "model.json").read_text()), json.loads((tmp / "report/identification.json").read_text())


def test_the_model_records_the_envelope_the_step_and_the_plant(learned):
    tmp, model, report = learned
    prov = model["provenance"]
    assert prov["vehicle"] == Vehicle(speed=(0.5, 2.5), yaw_rate=1.5).to_dict()
    assert prov["step"] == model["step"] == 0.05
    plant = prov["plant"]
    assert plant["file"] == "BARC_HiFi" and plant["parameters"] == {"mass": 3.0} and plant["mapping"]["vx"] == "v_long"
    assert len(plant["sha256"]) == 64
    coverage = report["envelope_coverage"]
    assert coverage["omega"]["high"] == 1.5 and coverage["vx"]["low"] == 0.5
    assert 0 < coverage["delta"]["covered_pct"] <= 100
    assert "Envelope coverage" in (tmp / "report/identification.html").read_text()


def test_a_retrain_on_the_plant_scores_both_models_on_independent_runs_of_that_plant(learned, tmp_path):
    """Onto the model `identify --plant` wrote: the independent data are the scenario plant's, in its envelope."""
    from testbench.identify.retrain import independent_dataset
    from testbench.identify.scoring import one_step_errors
    from testbench.model.tsmodel import TSModel

    tmp, _, _ = learned
    (tmp_path / "old.json").write_bytes((tmp / "model.json").read_bytes())
    proc = subprocess.run([sys.executable, "-m", "testbench", "identify", "--plant", str(tmp / "plant.yaml"),
                           "--settings", str(tmp / "small.yaml"), "--out", str(tmp_path / "old.json"),
                           "--report", str(tmp_path / "report")], capture_output=True, text=True, timeout=300)
    assert proc.returncode in (0, 1), proc.stderr
    record = json.loads((tmp_path / "report/identification.json").read_text())["retrain"]
    assert record["decided_on"] == "independent" and record["independent"]["runs"] == 3
    settings, plant, _ = scenario_plant(IdentifySettings.load(tmp / "small.yaml"), tmp / "plant.yaml")
    old = TSModel.load(tmp / "model.json")
    expected = one_step_errors(old.predict, independent_dataset(settings, plant))
    assert record["figures"]["independent"]["old"]["one_step_pct"] == pytest.approx(expected, rel=1e-9)


def test_the_excitation_scales_to_the_envelope(tmp_path):
    """At 0.05 s the rates per step are the envelope's per second times 0.05; the steering stays inside the
    envelope's steer limit and reaches most of it; the speed targets span the speed range."""
    (tmp_path / "plant.yaml").write_text(PLANT.format())
    settings, plant, _ = scenario_plant(IdentifySettings(trajectories=4, steps=200, split=(0.5, 0.25, 0.25)),
                                        tmp_path / "plant.yaml")
    data = generate_dataset(settings, plant)
    vehicle = Vehicle.from_mapping(settings.vehicle)
    assert data.step == 0.05 and data.inputs.shape == (4, 200, 2)
    du = np.abs(np.diff(data.inputs, axis=1)).max(axis=(0, 1))
    np.testing.assert_array_less(du, vehicle.du_max(0.05) + 1e-12)
    assert du[0] > 0.5 * vehicle.du_max(0.05)[0]
    assert np.abs(data.inputs[..., 0]).max() <= vehicle.steer + 1e-12
    assert np.all(data.inputs[..., 1] >= vehicle.accel[0] - 1e-12) and np.all(data.inputs[..., 1] <= vehicle.accel[1])
    assert data.states[..., 0].max() > 1.5  # the speed targets reach up the range (BARC's excitation: 0.3-2.7)


def test_the_settings_vehicle_is_validated_with_its_line(tmp_path):
    path = tmp_path / "identify.yaml"
    path.write_text("seed: 1\nvehicle:\n  speed: [5, 2]\n")
    with pytest.raises(InputError, match="vehicle.speed") as err:
        IdentifySettings.load(path)
    assert err.value.line == 3


def _validate(tmp, name: str, step: float, vehicle: str = "") -> subprocess.CompletedProcess:
    (tmp / f"{name}.yaml").write_text(USE.format(step=step, vehicle=vehicle))
    return subprocess.run([sys.executable, "-m", "testbench", "run", str(tmp / f"{name}.yaml"), "--out",
                           str(tmp / f"out_{name}")], capture_output=True, text=True, timeout=300)


def test_a_scenario_takes_the_models_envelope(learned):
    tmp, _, _ = learned
    proc = _validate(tmp, "same", 0.05)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((tmp / "out_same/use/metrics.json").read_text())
    assert metrics["provenance"]["settings"]["vehicle"] == Vehicle(speed=(0.5, 2.5), yaw_rate=1.5).to_dict()


def test_another_step_or_a_wider_envelope_is_refused(learned):
    tmp, _, _ = learned
    step = _validate(tmp, "step", 0.04)
    assert step.returncode == 2 and "0.05 s" in step.stderr and "0.04 s" in step.stderr
    wider = _validate(tmp, "wider", 0.05, "vehicle: {speed: [0.2, 2.5]}")
    assert wider.returncode == 2 and "[vehicle]" in wider.stderr
    assert "(0.5, 2.5)" in wider.stderr and "(0.2, 2.5)" in wider.stderr
    inside = _validate(tmp, "inside", 0.05, "vehicle: {speed: [1.0, 2.0]}")
    assert inside.returncode == 0, inside.stderr


CAR = """name: car
duration: 2
step: 0.05
plant: {fmu: Car, initial: {vx: 15.0}}
vehicle: {speed: [8.0, 28.0], lateral_speed: 1.0, yaw_rate: 0.6, steer_rate: 0.4, accel_rate: 10.0,
          width: 1.8, length: 4.6}
"""


def test_the_vertex_constraint_and_terminal_designs_run_in_the_cars_envelope(tmp_path):
    """The passenger car at 8-28 m/s: its steady states lie outside BARC's envelope, so the vertex constraint and
    the terminal designs must sample the model's own envelope to exist at all."""
    from testbench.identify import identify_model

    (tmp_path / "car.yaml").write_text(CAR)
    small = IdentifySettings(seed=2, trajectories=12, steps=200)
    settings, plant, info = scenario_plant(replace(small, anfis=replace(small.anfis, epochs=6)), tmp_path / "car.yaml")
    model, report = identify_model(settings, plant, info)
    assert "note" not in report["vertices"] and report["vertices"]["vertex_contraction"] <= 0.999 + 1e-5
    assert report["terminal"] == {"blend": ["sampled", "vertices"], "taylor": ["sampled"]}
    assert model.provenance["vehicle"]["speed"] == [8.0, 28.0] and info["mapping"]["vx"] == "u_long"
    assert report["one_step_pct"]["ts"]["omega"] < 0.2 * report["one_step_pct"]["arx"]["omega"]
