"""Every kind of FMU a user brings, end to end through `testbench run`: FMI 2.0 and 3.0 co-simulation, model
exchange with RK4 and CVode, SSP parameters (.ssv, .ssm, .ssp) and a controller FMU; each against the others."""
from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from testbench.plant.build import plant_fmu

BASE = {
    "duration": 4.0, "seed": 3, "noise": "paper", "evaluate_from": 0.5,
    "plant": {"initial": {"vx": 1.2}},
    "reference": {"type": "signals", "vx": {"type": "step", "initial": 1.2, "final": 1.8, "time": 1.0},
                  "omega": {"type": "sine", "amplitude": 0.6, "frequency": 0.3}},
    "controller": {"type": "pi"},
    "criteria": {"rmse_vx": {"max": 0.3}},
}
WET = {"mu": 0.14, "m": 2.3, "d": 9.0}

SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="wet">
  <ssv:Parameters>
{rows}  </ssv:Parameters>
</ssv:ParameterSet>
"""
SSM = """<?xml version="1.0" encoding="UTF-8"?>
<ssm:ParameterMapping xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0">
  <ssm:MappingEntry source="rolling_resistance" target="mu"/>
  <ssm:MappingEntry source="mass_g" target="m"><ssc:LinearTransformation factor="0.001" offset="0"/></ssm:MappingEntry>
  <ssm:MappingEntry source="peak_force" target="d"><ssc:LinearTransformation factor="2" offset="-1"/></ssm:MappingEntry>
</ssm:ParameterMapping>
"""
SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="wet_car">
  <ssd:System name="wet_car">
    <ssd:ParameterBindings>
      <ssd:ParameterBinding>
        <ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="system">
            <ssv:Parameters><ssv:Parameter name="car.d"><ssv:Real value="9.0"/></ssv:Parameter></ssv:Parameters>
          </ssv:ParameterSet>
        </ssd:ParameterValues>
      </ssd:ParameterBinding>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="car" type="application/x-fmu-sharedlibrary" source="resources/BARC.fmu">
        <ssd:ParameterBindings><ssd:ParameterBinding source="resources/wet.ssv"/></ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
</ssd:SystemStructureDescription>
"""


def ssv(values: dict[str, float]) -> str:
    return SSV.format(rows="".join(f'    <ssv:Parameter name="{k}"><ssv:Real value="{v!r}"/></ssv:Parameter>\n'
                                   for k, v in values.items()))


def scenario(**plant) -> dict:
    return {**BASE, "plant": {**BASE["plant"], **plant}}


@pytest.fixture(scope="module")
def runs(tmp_path_factory, barc_fmu) -> dict[str, dict]:
    """One `testbench run` over a folder with one scenario per kind; name -> {status, trace}."""
    folder = tmp_path_factory.mktemp("kinds")
    (folder / "wet.ssv").write_text(ssv(WET))
    (folder / "renamed.ssv").write_text(ssv({"rolling_resistance": 0.14, "mass_g": 2300.0, "peak_force": 5.0}))
    (folder / "names.ssm").write_text(SSM)
    with zipfile.ZipFile(folder / "wet_car.ssp", "w") as zf:
        zf.writestr("SystemStructure.ssd", SSD)
        zf.write(barc_fmu, "resources/BARC.fmu")
        zf.writestr("resources/wet.ssv", ssv({"mu": 0.14, "m": 2.3}))
    cases = {
        "fmi2_cs": scenario(),
        "fmi3_cs": scenario(fmu="BARC_FMI3"),
        "me_rk4": scenario(interface="model-exchange", solver={"method": "rk4", "substeps": 34}),
        "fmi3_me_cvode": scenario(fmu="BARC_FMI3", interface="model-exchange",
                                  solver={"method": "cvode", "rtol": 1e-9}),
        "params_inline": scenario(parameters=WET),
        "params_ssv": scenario(parameters="wet.ssv"),
        "params_ssm": scenario(parameters="renamed.ssv", parameter_mapping="names.ssm"),
        "params_ssp": scenario(fmu="wet_car.ssp"),
        "controller_fmu": {**scenario(), "controller": {"type": "fmu", "fmu": "PI_Controller"}},
    }
    for name, data in cases.items():
        (folder / f"{name}.yaml").write_text(yaml.safe_dump(data))
    done = subprocess.run([sys.executable, "-m", "testbench", "run", str(folder), "--out", str(folder / "out")],
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout + done.stderr
    out = {}
    for name in cases:
        result = json.loads((folder / "out" / name / "metrics.json").read_text())
        trace = np.genfromtxt(folder / "out" / name / "trace.csv", delimiter=",", names=True)
        out[name] = {"status": result["status"], "trace": trace, "meta": result}
    return out


def _close(a, b, tol: float, columns=("vx", "vy", "omega", "X", "Y", "psi", "delta", "a")) -> None:
    for c in columns:
        np.testing.assert_allclose(a["trace"][c], b["trace"][c], rtol=0, atol=tol, err_msg=c)


def test_every_kind_passes(runs) -> None:
    assert {name: r["status"] for name, r in runs.items()} == {name: "passed" for name in runs}


def test_fmi3_co_simulation_equals_fmi2(runs) -> None:
    _close(runs["fmi3_cs"], runs["fmi2_cs"], 0.0)


def test_model_exchange_matches_co_simulation(runs) -> None:
    _close(runs["me_rk4"], runs["fmi2_cs"], 1e-9)
    _close(runs["fmi3_me_cvode"], runs["fmi2_cs"], 1e-5)


def test_ssp_parameters_equal_the_inline_ones(runs) -> None:
    assert np.max(np.abs(runs["params_inline"]["trace"]["vx"] - runs["fmi2_cs"]["trace"]["vx"])) > 1e-3
    for name in ("params_ssv", "params_ssm", "params_ssp"):
        _close(runs[name], runs["params_inline"], 1e-12)


def test_the_controller_fmu_equals_the_python_pi(runs) -> None:
    _close(runs["controller_fmu"], runs["fmi2_cs"], 0.0)


def test_bad_ssp_inputs_are_one_line_errors(tmp_path) -> None:
    (tmp_path / "int.ssv").write_text(SSV.format(rows='    <ssv:Parameter name="n"><ssv:Integer value="3"/>'
                                                      '</ssv:Parameter>\n'))
    (tmp_path / "two.ssp").write_bytes(b"")
    with zipfile.ZipFile(tmp_path / "two.ssp", "w") as zf:
        zf.writestr("SystemStructure.ssd", SSD.replace("</ssd:Elements>", '<ssd:Component name="other" '
                    'source="resources/other.fmu"/></ssd:Elements>'))
        zf.writestr("resources/wet.ssv", ssv({"mu": 0.14}))
    cases = {
        "missing": (scenario(parameters="nowhere.ssv"), "[plant.parameters]: ", "cannot read the parameter set"),
        "integer": (scenario(parameters="int.ssv"), "[plant.parameters]", "'n' is Integer"),
        "no_set": (scenario(parameter_mapping="names.ssm"), "[plant.parameter_mapping]", "must name one"),
        "two": (scenario(fmu="two.ssp"), "[plant.fmu]", "one FMU; this one has 2 component(s) (car, other)"),
        "solver_cs": (scenario(solver={"method": "cvode"}), "[plant.solver]", "set plant.interface: model-exchange"),
        "solver_key": (scenario(interface="model-exchange", solver={"method": "cvode", "rtl": 1e-6}),
                       "[plant.solver.rtl]", "unknown key 'rtl'; did you mean 'rtol'?"),
    }
    for name, (data, where, message) in cases.items():
        (tmp_path / f"{name}.yaml").write_text(yaml.safe_dump(data))
        done = subprocess.run([sys.executable, "-m", "testbench", "validate", str(tmp_path / f"{name}.yaml")],
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 2 and where in done.stderr and message in done.stderr, (name, done.stderr)
        assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1


def test_write_ssv_round_trips_through_fmpy(tmp_path) -> None:
    import fmpy
    from fmpy.ssp.ssd import read_ssv

    from testbench.plant.ssp import read_parameter_set, write_ssv

    md = fmpy.read_model_description(str(plant_fmu("BARC_FMI3")))
    n = write_ssv(md, tmp_path / "barc.ssv")
    parameters = {p.name: p for p in read_ssv(str(tmp_path / "barc.ssv")).parameters}  # schema-validated
    starts = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    assert n == len(parameters) == len(starts) == 17
    assert read_parameter_set(tmp_path / "barc.ssv") == starts
    assert parameters["m"].unit == "kg" and parameters["b"].unit is None
    units = {v.unit for v in md.modelVariables if v.causality == "parameter" and v.unit}
    assert Path(tmp_path / "barc.ssv").read_text().count("<ssc:Unit ") == len(units) == 9
