"""The BARC_HiFi FMU (fmus/barc_hifi): build and interface, against BARC in its degenerate case, against its
equations solved by an adaptive ODE solver, and the servo, motor, load-transfer and friction-ellipse effects."""
from __future__ import annotations

import ctypes
import re
import shutil
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
import yaml
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from plant_runs import random_inputs, run_outputs
from scipy.integrate import solve_ivp

from testbench.envelope import STEP
from testbench.errors import InputError, SimulationError
from testbench.plant.barc import BarcPlant
from testbench.plant.build import build_fmu, builtin_fmus, builtin_mapping, fmi_include
from testbench.plant.check import check_fmu
from testbench.plant.fmuplant import FMUPlant
from testbench.plant.hifi import HifiParameters, derivatives, normal_loads
from testbench.run import run_scenario

SOURCES = builtin_fmus()["BARC_HiFi"]
MAPPING = builtin_mapping("BARC_HiFi")
IDEAL = {"tau_steer": 0.0, "tau_motor": 0.0, "h_cg": 0.0, "combined_slip": 0.0, "steer_rate_max": 1e9}
"""BARC_HiFi reduced to BARC: no actuator lags, no load transfer, no friction ellipse."""
P = HifiParameters()


@pytest.fixture(scope="module")
def hifi(tmp_path_factory) -> Path:
    return build_fmu(SOURCES, out=tmp_path_factory.mktemp("hifi") / "BARC_HiFi.fmu")


def _plant(fmu: Path, parameters: dict | None = None, initial: dict | None = None) -> FMUPlant:
    return FMUPlant(fmu, mapping=MAPPING, parameters=parameters, initial=initial)


def _raw(fmu: Path, names: list[str], u: list[float], steps: int, h: float,
         parameters: dict | None = None) -> np.ndarray:
    """Any FMU variables (by FMU name) at t = 0, h, .., steps*h under a constant command, through fmpy directly."""
    md = fmpy.read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = fmpy.extract(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="BARC_HiFi", instanceName="raw")
    try:
        slave.instantiate()
        if parameters:
            slave.setReal([vr[k] for k in parameters], list(parameters.values()))
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        out = [slave.getReal([vr[n] for n in names])]
        slave.setReal([vr["steering_cmd"], vr["accel_cmd"]], u)
        for k in range(steps):
            slave.doStep(k * h, h)
            out.append(slave.getReal([vr[n] for n in names]))
        slave.terminate()
        slave.freeInstance()
    finally:
        shutil.rmtree(unzipped, ignore_errors=True)
    return np.array(out)


# ------------------------------------------------------------------------------------------ build and interface


def test_builds_validates_and_exports_every_fmi2_function(hifi, tmp_path) -> None:
    assert validate_fmu(str(hifi)) == []
    with zipfile.ZipFile(hifi) as zf:
        names = set(zf.namelist())
        zf.extractall(tmp_path)
    assert {"sources/barc_hifi.c", "sources/fmi2Functions.h", "modelDescription.xml"} <= names
    functions = re.findall(r"FMI2_Export\s+fmi2\w+TYPE\s+(fmi2\w+);", (fmi_include() / "fmi2Functions.h").read_text())
    lib = ctypes.CDLL(str(tmp_path / "binaries" / fmpy.platform / f"BARC_HiFi{fmpy.sharedLibraryExtension}"))
    assert len(functions) == 44 and [f for f in functions if not hasattr(lib, f)] == []


def test_check_fmu_needs_the_mapping(hifi) -> None:
    assert check_fmu(hifi, mapping=MAPPING).problems == []
    missing = check_fmu(hifi).problems
    assert [re.search(r"bench signal '(\w+)'", p).group(1) for p in missing] == ["delta", "a", "vx", "vy", "omega"]
    assert all("is missing" in p for p in missing)


def test_guid_mismatch_is_refused(hifi, tmp_path) -> None:
    bad = tmp_path / "bad_guid.fmu"
    with zipfile.ZipFile(hifi) as zin, zipfile.ZipFile(bad, "w") as zout:
        for name in zin.namelist():
            data = zin.read(name)
            if name == "modelDescription.xml":
                data = re.sub(rb'guid="\{[^}]+\}"', b'guid="{00000000-0000-0000-0000-000000000000}"', data, count=1)
            zout.writestr(name, data)
    with pytest.raises(InputError, match="GUID mismatch"):
        _plant(bad)


@pytest.mark.parametrize("by", ["builtin name", "path with mapping"])
def test_mapping_makes_a_scenario_run_on_the_hifi_plant(hifi, tmp_path, by) -> None:
    scenario = tmp_path / "hifi_pi.yaml"
    plant = {"fmu": "BARC_HiFi"} if by == "builtin name" else {"fmu": str(hifi), "mapping": MAPPING}
    scenario.write_text(yaml.safe_dump({
        "duration": 6.0, "noise": "none", "evaluate_from": 2.0,
        "plant": {**plant, "initial": {"vx": 1.0}, "parameters": {"tau_steer": 0.08}},
        "reference": {"type": "signals", "vx": 1.4, "omega": 0.5},
        "estimator": {"type": "measured"}, "controller": {"type": "pi"}}))
    result = run_scenario(scenario)
    assert result.status == "passed", result.error
    trace = result.trace
    late = np.asarray(trace["time"]) >= 4.0
    assert np.max(np.abs(np.asarray(trace["vx"])[late] - 1.4)) < 0.05
    assert np.max(np.abs(np.asarray(trace["omega"])[late] - 0.5)) < 0.05
    assert np.all(np.isfinite(np.asarray(trace["X"])))


# ------------------------------------------------------------------------------------------ against references


def test_reduces_to_barc_without_lags_load_transfer_and_ellipse(hifi, barc_fmu) -> None:
    inputs = random_inputs(barc_fmu, seed=7, seconds=12.0)
    ref = run_outputs(BarcPlant(), inputs)
    with _plant(hifi, IDEAL) as plant:
        fmu = run_outputs(plant, inputs)
    assert np.ptp(ref[:, 0]) > 1.5 and np.max(np.abs(ref[:, 2])) > 1.0  # it accelerated, braked and turned
    np.testing.assert_allclose(fmu, ref, rtol=0, atol=1e-8)


def test_converges_to_barc_as_the_lags_vanish(hifi, barc_fmu) -> None:
    """A tiny lag is resolved (not stiff, not skipped): the distance to BARC falls in proportion to tau."""
    inputs = random_inputs(barc_fmu, seed=11, seconds=8.0)
    ref = run_outputs(BarcPlant(), inputs)
    errors = []
    for tau in (1e-5, 1e-6):
        with _plant(hifi, {**IDEAL, "tau_steer": tau, "tau_motor": tau}) as plant:
            errors.append(np.max(np.abs(run_outputs(plant, inputs) - ref)))
    assert errors[1] < 1e-4
    assert 7.0 < errors[0] / errors[1] < 13.0


def test_straight_driving_matches_barc_with_load_transfer_and_ellipse_on(hifi) -> None:
    """delta = 0: no lateral force, so load transfer and the ellipse change nothing; only the lags matter."""
    inputs = [np.array([0.0, a]) for a in (3.0, 4.0, -1.0, 0.5, 2.0) for _ in range(20)]
    with _plant(hifi, {"tau_steer": 0.0, "tau_motor": 0.0}, {"vx": 0.8}) as plant:
        fmu = run_outputs(plant, inputs)
    np.testing.assert_allclose(fmu, run_outputs(BarcPlant(initial={"vx": 0.8}), inputs), rtol=0, atol=1e-12)


def test_matches_its_equations_solved_by_dop853(hifi, barc_fmu) -> None:
    """Every effect on (defaults, plus a rate-limited steering): the FMU against hifi.derivatives as one
    8-state ODE (actuators as states) solved by an adaptive solver."""
    inputs = random_inputs(barc_fmu, seed=3, seconds=10.0)
    with _plant(hifi) as plant:
        fmu = run_outputs(plant, inputs)
    ends = [k for k in range(len(inputs)) if k + 1 == len(inputs) or inputs[k + 1] is not inputs[k]]
    x, start, worst = np.array([1.0, 0, 0, 0, 0, 0, 0, 0]), 0, 0.0
    for end in ends:  # one solve per constant-input segment
        u = inputs[end]
        x = solve_ivp(lambda _t, s, u=u: derivatives(s, u, P), (start * STEP, (end + 1) * STEP), x,
                      method="DOP853", rtol=1e-10, atol=1e-12).y[:, -1]
        worst, start = max(worst, np.max(np.abs(fmu[end] - x[:6]))), end + 1
    steps = np.abs(np.diff([u[0] for u in inputs]))
    assert len(ends) > 10 and np.max(steps) > P.steer_rate_max * P.tau_steer  # some steps hit the rate limit
    assert worst < 1e-6


# ------------------------------------------------------------------------------------------ the added effects


@pytest.mark.parametrize("tau", [0.05, 0.12])
def test_servo_is_a_first_order_lag_with_its_time_constant(hifi, tau) -> None:
    """A small steering step (not rate-limited): 1 - delta/delta_c decays as exp(-t/tau); fit tau from it."""
    h, cmd = 0.005, 0.02
    delta = _raw(hifi, ["steering_actual"], [cmd, 1.0], 40, h, {"tau_steer": tau})[:, 0]
    t = h * np.arange(len(delta))
    slope = np.polyfit(t[1:], np.log(1.0 - delta[1:] / cmd), 1)[0]
    assert -1.0 / slope == pytest.approx(tau, rel=1e-9)
    assert delta[0] == 0.0 and 0.62 < np.interp(tau, t, delta) / cmd < 0.64  # 1 - 1/e at t = tau


def test_servo_lag_delays_the_yaw_response(hifi) -> None:
    h, u = 0.005, [0.1, 1.0]
    fast = _raw(hifi, ["yaw_rate"], u, 40, h, {"tau_steer": 0.0, "steer_rate_max": 1e9})[:, 0]
    slow = _raw(hifi, ["yaw_rate"], u, 40, h, {"tau_steer": 0.05})[:, 0]
    assert np.all(slow[1:] < fast[1:]) and slow[-1] > 0.5 * fast[-1]


def test_servo_rate_limit_ramps_then_approaches_exponentially(hifi) -> None:
    """A 0.24 rad step: slope steer_rate_max until 0.24 - delta = rate*tau (t1 = 0.03 s), then first order."""
    h, cmd, rate, tau = 0.005, 0.24, P.steer_rate_max, P.tau_steer
    delta = _raw(hifi, ["steering_actual"], [cmd, 1.0], 30, h)[:, 0]
    t = h * np.arange(len(delta))
    t1 = (cmd - rate * tau) / rate
    ramp = t <= t1 + 1e-12
    np.testing.assert_allclose(delta[ramp], rate * t[ramp], rtol=0, atol=1e-12)
    np.testing.assert_allclose(delta[~ramp], cmd - rate * tau * np.exp(-(t[~ramp] - t1) / tau), rtol=0, atol=1e-12)
    assert np.all(np.diff(delta) <= rate * h + 1e-12)


def test_motor_lag_gives_the_closed_form_speed(hifi) -> None:
    """Straight line, accel_actual = a_c (1 - exp(-t/tau)): vx = vx0 + a_c (t - tau (1 - exp(-t/tau))) - mu g t."""
    h, a_c, tau = STEP, 2.0, P.tau_motor
    rows = _raw(hifi, ["accel_actual", "v_long"], [0.0, a_c], 45, h)
    t = h * np.arange(len(rows))
    np.testing.assert_allclose(rows[:, 0], a_c * (1 - np.exp(-t / tau)), rtol=0, atol=1e-12)
    vx = 1.0 + a_c * (t - tau * (1 - np.exp(-t / tau))) - P.rolling_resistance * P.gravity * t
    np.testing.assert_allclose(rows[:, 1], vx, rtol=0, atol=1e-12)


def test_normal_loads_follow_the_longitudinal_acceleration(hifi) -> None:
    rows = _raw(hifi, ["load_front", "load_rear", "accel_actual"], [0.0, 3.0], 30, STEP)
    m, g = P.mass, P.gravity
    np.testing.assert_allclose(rows[:, 0] + rows[:, 1], m * g, rtol=1e-14)
    # pitch balance: the loads' moment about the CoG balances the longitudinal force times h_cg
    np.testing.assert_allclose(rows[:, 1] * P.l_front - rows[:, 0] * P.l_rear,
                               m * (rows[:, 2] - P.rolling_resistance * g) * P.h_cg, rtol=0, atol=1e-12)
    fzf, fzr = normal_loads(rows[:, 2], P)
    np.testing.assert_allclose(rows[:, :2], np.stack([fzf, fzr], axis=1), rtol=1e-14)
    assert rows[0, 0] > m * g / 2 > rows[-1, 0]  # rolling resistance loads the front, accelerating unloads it


def test_load_transfer_changes_the_yaw_response_with_the_sign_of_the_acceleration(hifi) -> None:
    """Braking moves load to the front axle (more front grip, less rear grip): the car turns in more;
    accelerating moves it to the rear: the car turns in less (4WD, so the ellipse is off to isolate it)."""
    yaw = {}
    for a in (-1.0, 2.0):
        for h_cg in (0.0, 0.05):
            with _plant(hifi, {"tau_steer": 0.0, "tau_motor": 0.0, "combined_slip": 0.0, "h_cg": h_cg},
                        {"vx": 2.0}) as plant:
                yaw[a, h_cg] = run_outputs(plant, [np.array([0.15, a])] * 15)[:, 2]
    assert np.all(yaw[-1.0, 0.05] > yaw[-1.0, 0.0] + 3e-3)
    assert np.all(yaw[2.0, 0.05] < yaw[2.0, 0.0] - 3e-3)


def test_friction_ellipse_reduces_the_lateral_force_only_under_drive_force(hifi) -> None:
    """Cornering at the steering limit while accelerating: less lateral force left, so less yaw; coasting
    (no drive force on the tyres) the ellipse changes nothing."""
    yaw = {}
    for slip in (0.0, 1.0):
        for a in (2.0, 0.0):
            with _plant(hifi, {"combined_slip": slip, "tau_motor": 0.0}, {"vx": 2.0}) as plant:
                yaw[a, slip] = run_outputs(plant, [np.array([0.249, a])] * 25)[:, 2]
    assert np.all(yaw[2.0, 1.0][5:] < yaw[2.0, 0.0][5:] - 0.01)
    np.testing.assert_array_equal(yaw[0.0, 1.0], yaw[0.0, 0.0])


# ------------------------------------------------------------------------------------------ errors, state


def test_braking_to_a_stop_holds_the_car_without_load_transfer(hifi) -> None:
    """Braking from 0.3 m/s (motor lag on): the car stops and stays at v_long = 0; held at rest by the brake it
    does not decelerate, so the loads are the static ones."""
    rows = _raw(hifi, ["v_long", "pos_x", "load_front", "load_rear", "accel_actual"], [0.0, -1.0], 30, STEP,
                {"v_long_0": 0.3})
    stopped = rows[:, 0] == 0.0
    assert stopped[-10:].all() and np.all(rows[:, 0] >= 0.0) and np.all(np.diff(rows[:, 1]) >= 0.0)
    assert np.all(rows[stopped, 1] == rows[-1, 1])
    static = P.mass * P.gravity * np.array([P.l_rear, P.l_front]) / (P.l_front + P.l_rear)
    np.testing.assert_allclose(rows[-1, 2:4], static, rtol=1e-14)
    assert rows[-1, 4] < -0.99 and rows[1, 2] > static[0]  # the brake holds it; braking loaded the front


def test_reduces_to_barc_through_stops_and_launches(hifi) -> None:
    inputs = ([np.array([0.2, 1.5])] * 40 + [np.array([-0.15, -1.0])] * 40 + [np.array([0.1, 0.5])] * 20
              + [np.array([0.249, -1.0])] * 40)
    with _plant(hifi, IDEAL, {"vx": 0.0}) as plant:
        fmu = run_outputs(plant, inputs)
    ref = run_outputs(BarcPlant(initial={"vx": 0.0}), inputs)
    assert np.sum(ref[:, 0] == 0.0) > 30
    np.testing.assert_allclose(fmu, ref, rtol=0, atol=1e-8)


def test_launch_from_rest_matches_its_equations_solved_by_dop853(hifi) -> None:
    u = np.array([0.15, 2.0])
    with _plant(hifi, initial={"vx": 0.0}) as plant:
        fmu = run_outputs(plant, [u] * 45)
    ref = solve_ivp(lambda _t, s: derivatives(s, u, P), (0.0, 45 * STEP), np.zeros(8), method="DOP853",
                    rtol=1e-10, atol=1e-12, dense_output=True).sol(STEP * np.arange(1, 46)).T
    assert fmu[0, 0] < P.v_long_low < fmu[-1, 0]
    np.testing.assert_allclose(fmu, ref[:, :6], rtol=0, atol=1e-6)


def test_wheel_lift_and_bad_values_are_errors_not_nan(hifi) -> None:
    lift = r"wheel lift at t=[\d.]+: normal loads front -[\d.]+ N"
    with _plant(hifi, {"h_cg": 0.5}) as plant, pytest.raises(SimulationError, match=lift):
        for k in range(30):
            plant.do_step(k * STEP, STEP, np.array([0.0, 4.0]))
    with _plant(hifi) as plant, pytest.raises(SimulationError, match="non-finite input steering_cmd=nan"):
        plant.do_step(0.0, STEP, np.array([np.nan, 0.0]))
    for parameters, message in (({"drive_split": 1.5}, "drive_split=1.5 must be in"),
                                ({"combined_slip": 0.5}, "combined_slip=0.5 must be 0"),
                                ({"tau_motor": -0.1}, "tau_motor=-0.1 must be >= 0"),
                                ({"steer_rate_max": 0.0}, "steer_rate_max=0 must be > 0")):
        with pytest.raises(InputError, match=message):
            _plant(hifi, parameters)


def test_state_save_restore_and_reset_include_the_actuators(hifi) -> None:
    warmup, rest = [np.array([0.2, 3.0])] * 10, [np.array([-0.1, -0.5])] * 10
    with _plant(hifi, initial={"vx": 1.2, "psi": 0.3}) as plant:
        first = run_outputs(plant, warmup)
        state = plant.get_state()  # mid-transient: the servo and motor are still moving
        after = run_outputs(plant, rest)
        plant.set_state(state)
        np.testing.assert_array_equal(run_outputs(plant, rest), after)
        plant.reset()
        np.testing.assert_array_equal(run_outputs(plant, warmup), first)
