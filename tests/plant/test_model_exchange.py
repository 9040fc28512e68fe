"""Model exchange: the master integrates BARC's model-exchange interface (FMI 2.0 and 3.0) with RK4 or CVode and
matches the co-simulation FMU; events of a third-party FMU (OpenModelica's ramp) are found at their times."""
from __future__ import annotations

import ctypes
import math

import fmpy
import numpy as np
import pytest
from plant_runs import random_inputs, run_outputs

from fmus import third_party_fmu
from testbench.envelope import STEP
from testbench.errors import InputError, SimulationError
from testbench.plant.build import plant_fmu
from testbench.plant.fmi import FMUInstance
from testbench.plant.fmuplant import FMUPlant
from testbench.plant.solver import ModelExchange, SolverSettings

EXACT = SolverSettings(substeps=34)  # BARC's own sub-steps at h = 1/30 s (max_internal_step 1e-3)


@pytest.fixture(scope="module")
def inputs(barc_fmu):
    return random_inputs(barc_fmu, seed=23, seconds=6.0)


@pytest.fixture(scope="module")
def co_simulation(barc_fmu, inputs):
    with FMUPlant(barc_fmu) as p:
        return run_outputs(p, inputs)


@pytest.mark.parametrize("fmu", ["BARC", "BARC_FMI3"])
@pytest.mark.parametrize("solver, tol", [(EXACT, 1e-12), (SolverSettings(), 2e-5),
                                         (SolverSettings(method="cvode", rtol=1e-10), 1e-6)],
                         ids=["rk4-34", "rk4-default", "cvode"])
def test_matches_the_co_simulation_fmu(fmu, solver, tol, inputs, co_simulation) -> None:
    with FMUPlant(plant_fmu(fmu), interface="model-exchange", solver=solver) as p:
        assert p.interface == "model-exchange"
        out = run_outputs(p, inputs)
    np.testing.assert_allclose(out, co_simulation, rtol=0, atol=tol)
    assert np.ptp(out[:, 0]) > 0.5 and np.max(np.abs(out[:, 2])) > 0.3  # a run that went somewhere


def test_coarser_settings_are_less_accurate_and_the_tolerance_is_honoured(inputs, co_simulation) -> None:
    """The settings are used: 2 RK4 sub-steps and CVode at rtol 1e-4 are measurably worse than the defaults."""
    errors = {}
    for name, solver in {"rk4-2": SolverSettings(substeps=2), "rk4-10": SolverSettings(),
                         "cvode-4": SolverSettings(method="cvode", rtol=1e-4),
                         "cvode-8": SolverSettings(method="cvode", rtol=1e-8)}.items():
        with FMUPlant(plant_fmu("BARC"), interface="model-exchange", solver=solver) as p:
            errors[name] = np.max(np.abs(run_outputs(p, inputs) - co_simulation))
    assert errors["rk4-2"] > 10 * errors["rk4-10"] and errors["cvode-4"] > 10 * errors["cvode-8"], errors


def test_state_round_trip_and_reset(inputs) -> None:
    with FMUPlant(plant_fmu("BARC"), interface="model-exchange", solver=SolverSettings(method="cvode")) as p:
        run_outputs(p, inputs[:30])
        state = p.get_state()
        first = run_outputs(p, inputs[30:60])
        p.set_state(state)
        np.testing.assert_allclose(run_outputs(p, inputs[30:60]), first, atol=1e-9)
        p.reset()
        assert p.outputs()["vx"] == 1.0


def test_braking_to_a_stop_holds_and_a_bad_input_fails_with_the_fmus_message() -> None:
    for method in ("rk4", "cvode"):
        with FMUPlant(plant_fmu("BARC"), interface="model-exchange", solver=SolverSettings(method=method),
                      initial={"vx": 0.3}) as p:
            rows = run_outputs(p, [np.array([0.0, -1.0])] * 30)
            # the host's step through the stop may end a hair below 0 (RK4: -5e-5 m/s); it returns to rest
            assert np.all(rows[:, 0] >= -1e-4) and abs(rows[-1, 0]) < 1e-9
            assert np.ptp(rows[10:, 3]) < 1e-5  # held: no drift backwards
            with pytest.raises(SimulationError, match="non-finite input delta=0, a=nan"):
                p.do_step(1.0, STEP, np.array([0.0, np.nan]))


def test_solver_settings_and_interfaces_are_checked() -> None:
    with pytest.raises(ValueError, match="method must be one of rk4, cvode"):
        SolverSettings(method="euler")
    with pytest.raises(ValueError, match="substeps must be at least 1"):
        SolverSettings(substeps=0)
    with pytest.raises(InputError, match="solver settings apply to model exchange only"):
        FMUPlant(plant_fmu("BARC"), solver=SolverSettings())
    with pytest.raises(InputError, match="no model-exchange interface"):
        FMUPlant(plant_fmu("BARC_HiFi"), interface="model-exchange")


def _ramp(method: str, start: float) -> tuple[list[float], list[float]]:
    """OpenModelica's Modelica.Blocks.Sources.Ramp (no states, two event indicators) from t = start over 1 s."""
    path = third_party_fmu("ramp.fmu")
    md = fmpy.read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with FMUInstance(path, md, "model-exchange", "ramp") as fmu:
        next_event = fmu.initialize((ctypes.c_uint * 1)(vr["ramp.startTime"]), (ctypes.c_double * 1)(start), 1)
        me = ModelExchange(fmu, SolverSettings(method=method, substeps=3), next_event)
        events, handle = [], me._event
        me._event = lambda t: (events.append(t), handle(t))
        out, value = (ctypes.c_uint * 1)(vr["out"]), (ctypes.c_double * 1)()
        values = []
        for k in range(8):
            me.advance(k * 0.3, 0.3)
            fmu.get_reals(out, value, 1)
            values.append(value[0])
    return values, events


@pytest.mark.parametrize("method", ["rk4", "cvode"])
def test_state_events_of_a_third_party_fmu_are_located(method) -> None:
    values, events = _ramp(method, 0.45)
    np.testing.assert_allclose(events, [0.45, 1.45], atol=1e-9)  # the ramp's start and end, inside sub-steps
    expected = [min(max(0.3 * (k + 1) - 0.45, 0.0), 1.0) for k in range(8)]
    np.testing.assert_allclose(values, expected, atol=1e-9)  # after its end the ramp holds: the event switched it
    assert math.isclose(values[-1], 1.0)


@pytest.mark.parametrize("fmu", ["BARC", "BARC_FMI3"])
def test_the_derivative_variables_are_the_equations(fmu) -> None:
    """der(vx) ... der(psi) of the model description read the model's derivatives (value references n_vars + i
    in the C model): they equal the reference equations at the FMU's state and inputs."""
    from testbench.plant.barc import STATE, BarcParameters, derivatives

    path = plant_fmu(fmu)
    md = fmpy.read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with FMUPlant(path, initial={"vx": 1.3, "vy": 0.05, "omega": 0.4, "psi": 0.2}) as plant:
        u = np.array([0.12, 0.8])
        plant.do_step(0.0, STEP, u)  # the inputs are set and the state has moved
        fmu_ = plant._fmu
        names = [f"der({s})" for s in STATE]
        out = (ctypes.c_double * 6)()
        fmu_.get_reals((ctypes.c_uint * 6)(*(vr[n] for n in names)), out, 6)
        state = np.array([plant.outputs()[s] for s in STATE])
    np.testing.assert_allclose(list(out), derivatives(state, u, BarcParameters()), rtol=1e-14, atol=1e-14)
