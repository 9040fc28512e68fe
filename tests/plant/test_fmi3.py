"""BARC_FMI3: the BARC model (the same barc.c) behind the FMI 3.0 front end, against the FMI 2.0 FMU, the Python
reference and fmpy; FMI 3.0 plants through FMUPlant (state save/restore, errors, fault messages)."""
from __future__ import annotations

import ctypes
import re
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu
from plant_runs import random_inputs, run_outputs

from testbench.envelope import STEP
from testbench.errors import InputError, SimulationError
from testbench.plant.barc import STATE, BarcParameters, BarcPlant
from testbench.plant.build import build_fmu, builtin_fmus, fmi_include
from testbench.plant.check import check_fmu
from testbench.plant.fmuplant import FMUPlant


@pytest.fixture(scope="module")
def barc3(tmp_path_factory) -> Path:
    return build_fmu(builtin_fmus()["BARC_FMI3"], tmp_path_factory.mktemp("fmi3") / "BARC_FMI3.fmu")


def test_builds_from_the_same_model_source_and_validates(barc3) -> None:
    assert (builtin_fmus()["BARC_FMI3"] / "sources" / "barc.c").read_bytes() == \
        (builtin_fmus()["BARC"] / "sources" / "barc.c").read_bytes()
    assert validate_fmu(str(barc3)) == []
    check = check_fmu(barc3)
    assert check.problems == [] and check.warnings == [] and check.interface == "co-simulation"
    with zipfile.ZipFile(barc3) as zf:
        names = set(zf.namelist())
    assert {f"binaries/{fmpy.platform_tuple}/BARC_FMI3{fmpy.sharedLibraryExtension}", "sources/barc.c",
            "sources/fmi3_slave.c", "sources/buildDescription.xml", "sources/fmi3Functions.h"} <= names


def test_declares_the_variables_of_the_fmi2_description(barc_fmu, barc3) -> None:
    """One model: the FMI 3.0 description has BARC's variables (and FMI 3.0's independent time)."""
    def table(fmu):
        md = fmpy.read_model_description(str(fmu))
        return {v.name: (v.valueReference, v.causality, v.variability, v.start, v.unit, v.description)
                for v in md.modelVariables if v.causality != "independent"}
    assert table(barc3) == table(barc_fmu)


def test_exports_every_fmi3_function_and_rebuilds_warning_free(barc3, tmp_path) -> None:
    header = (fmi_include() / "fmi3Functions.h").read_text()
    names = re.findall(r"FMI3_Export\s+fmi3\w+TYPE\s+(fmi3\w+);", header)
    assert len(names) == 75
    unzipped = Path(fmpy.extract(str(barc3), tmp_path / "fmu"))
    lib = ctypes.CDLL(str(unzipped / "binaries" / fmpy.platform_tuple / f"BARC_FMI3{fmpy.sharedLibraryExtension}"))
    assert all(hasattr(lib, n) for n in names) and not hasattr(lib, "MODEL")
    md = fmpy.read_model_description(str(barc3))
    files = [unzipped / "sources" / f for bc in md.buildConfigurations for fs in bc.sourceFileSets for f in fs.sourceFiles]
    assert [f.name for f in files] == ["barc.c", "slave.c", "fmi3_slave.c"]
    run = subprocess.run(["cc", "-shared", "-fPIC", "-O2", "-Wall", "-Wextra", "-Werror", "-I",
                          str(unzipped / "sources"), *map(str, files), "-o", str(tmp_path / "rebuilt.so"), "-lm"],
                         check=False, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


def test_matches_the_reference_and_the_fmi2_fmu_exactly(barc_fmu, barc3) -> None:
    inputs = random_inputs(barc_fmu, seed=17, seconds=8.0)
    with FMUPlant(barc3) as p3, FMUPlant(barc_fmu) as p2:
        fmi3, fmi2 = run_outputs(p3, inputs), run_outputs(p2, inputs)
    np.testing.assert_array_equal(fmi3, fmi2)  # the same model code: bit for bit
    np.testing.assert_allclose(fmi3, run_outputs(BarcPlant(), inputs), rtol=0, atol=1e-8)


def test_parameters_and_initial_state(barc3) -> None:
    inputs = [np.array([0.1, 1.2])] * 60
    with FMUPlant(barc3, parameters={"m": 3.0, "d": 11.76}, initial={"vx": 1.4, "psi": 0.3}) as p:
        out = run_outputs(p, inputs)
    ref = BarcPlant(params=BarcParameters().with_values({"m": 3.0, "d": 11.76}), initial={"vx": 1.4, "psi": 0.3})
    np.testing.assert_allclose(out, run_outputs(ref, inputs), atol=1e-10)


def test_fmpy_runs_it_in_both_interfaces(barc3) -> None:
    u = np.array([(0.0, 0.12, 1.3)], dtype=[("time", float), ("delta", float), ("a", float)])
    ref = BarcPlant(initial={"vx": 1.5})
    for k in range(60):
        ref.do_step(k * STEP, STEP, np.array([0.12, 1.3]))
    for kind, tol in (("CoSimulation", 1e-10), ("ModelExchange", 1e-4)):
        result = fmpy.simulate_fmu(str(barc3), fmi_type=kind, stop_time=60 * STEP, output_interval=STEP, input=u,
                                   start_values={"vx0": 1.5}, output=list(STATE))
        np.testing.assert_allclose([result[s][-1] for s in STATE], ref.state, atol=tol)


def test_state_round_trip_reproduces_the_trajectory(barc_fmu, barc3) -> None:
    inputs = random_inputs(barc_fmu, seed=5, seconds=4.0)
    with FMUPlant(barc3) as p:
        run_outputs(p, inputs[:40])
        state = p.get_state()
        assert isinstance(state, bytes)
        first = run_outputs(p, inputs[40:])
        p.set_state(state)
        np.testing.assert_array_equal(run_outputs(p, inputs[40:]), first)


def test_a_failing_step_is_a_simulation_error_with_the_fmus_message(barc3) -> None:
    with FMUPlant(barc3, initial={"vx": 0.3}) as p:
        for k in range(30):  # braking to a stop is no failure: the car stops and is held
            p.do_step(k * STEP, STEP, np.array([0.0, -1.0]))
        assert p.outputs()["vx"] == 0.0
        with pytest.raises(SimulationError, match=r"fmi3DoStep failed with status Error.*non-finite input"):
            p.do_step(1.0, STEP, np.array([0.0, np.nan]))
        p.reset()  # the instance recovers
        p.do_step(0.0, STEP, np.array([0.0, 1.0]))
        assert p.outputs()["vx"] > 0.3


def test_bad_values_and_tokens_are_input_errors(barc3, tmp_path) -> None:
    with pytest.raises(InputError, match=r"m=.*must be > 0"):
        FMUPlant(barc3, parameters={"m": -1.0})
    with pytest.raises(InputError, match="no variable 'grip'"):
        FMUPlant(barc3, parameters={"grip": 1.0})
    wrong = tmp_path / "token.fmu"
    with zipfile.ZipFile(barc3) as zin, zipfile.ZipFile(wrong, "w") as zout:
        for name in zin.namelist():
            data = zin.read(name)
            if name == "modelDescription.xml":
                root = ET.fromstring(data)
                root.set("instantiationToken", "{00000000-0000-0000-0000-000000000000}")
                data = ET.tostring(root)
            zout.writestr(name, data)
    with pytest.raises(InputError, match="instantiationToken mismatch") as err:
        FMUPlant(wrong)
    assert err.value.file == str(wrong)


BROKEN = {"type": "steps", "times": [1.0], "values": [-1.0, float("nan")]}
"""A manoeuvre that brakes to a stop, then gives the plant a NaN input (the FMU refuses it at t = 1 s)."""


def test_a_failing_fmi3_plant_ends_its_run_as_error_with_the_partial_trace() -> None:
    from testbench.run import run_scenario

    result = run_scenario({"name": "stop", "duration": 3.0, "noise": "none",
                           "plant": {"fmu": "BARC_FMI3", "initial": {"vx": 0.3}},
                           "reference": {"type": "signals", "delta": 0.0, "a": BROKEN}})
    assert result.status == "error" and "fmi3DoStep failed" in result.error and "non-finite input" in result.error
    assert len(result.trace["time"]) == 31 and result.trace["vx"][-1] == 0.0  # stopped, then the NaN input


def test_in_worker_processes_a_failing_fmi3_run_ends_alone(tmp_path) -> None:
    """Fault isolation as for FMI 2.0: the failing run is an error with the FMU's message, the other passes."""
    import json
    import sys

    import yaml

    base = {"duration": 2.0, "noise": "none", "plant": {"fmu": "BARC_FMI3"}}
    (tmp_path / "stop.yaml").write_text(yaml.safe_dump({**base, "plant": {"fmu": "BARC_FMI3", "initial": {"vx": 0.3}},
                                                        "reference": {"type": "signals", "delta": 0.0, "a": BROKEN}}))
    (tmp_path / "drive.yaml").write_text(yaml.safe_dump({**base, "reference": {"type": "signals", "vx": 1.2,
                                                                               "omega": 0.2},
                                                         "controller": {"type": "pi"}}))
    done = subprocess.run([sys.executable, "-m", "testbench", "run", str(tmp_path), "--out", str(tmp_path / "out"),
                           "--jobs", "2"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 1, done.stdout + done.stderr
    stop = json.loads((tmp_path / "out" / "stop" / "metrics.json").read_text())
    drive = json.loads((tmp_path / "out" / "drive" / "metrics.json").read_text())
    assert stop["status"] == "error" and "fmi3DoStep failed" in stop["error"] and "non-finite input" in stop["error"]
    assert drive["status"] == "passed"
