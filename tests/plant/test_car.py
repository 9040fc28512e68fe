"""The passenger-car FMU (fmus/car, model identifier Car): build, interface and declared limits, against an
independent pure-Python statement of its equations solved by an adaptive ODE solver, and against the closed-form
coast-down under rolling resistance and drag."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from testbench.context import RunContext
from testbench.loop import scenario_vehicle
from testbench.plant.build import build_fmu, builtin_fmus, builtin_mapping
from testbench.plant.check import check_fmu
from testbench.plant.fmuplant import FMUPlant
from testbench.scenario.load import load_scenario

H = 0.05
CAR = {"m": 1500.0, "Iz": 2500.0, "lf": 1.2, "lr": 1.5, "Bf": 10.0, "Br": 12.0, "C": 1.9, "mu": 1.0,
       "crr": 0.012, "cda": 0.7, "rho": 1.2, "g": 9.81}
"""The README's parameters, written here again: the reference does not read them from the FMU."""


@pytest.fixture(scope="module")
def car(tmp_path_factory) -> Path:
    return build_fmu(builtin_fmus()["Car"], out=tmp_path_factory.mktemp("car") / "Car.fmu")


def _plant(fmu: Path, parameters: dict | None = None, initial: dict | None = None) -> FMUPlant:
    return FMUPlant(fmu, mapping=builtin_mapping("Car"), parameters=parameters, initial=initial)


def _reference(s: np.ndarray, u: np.ndarray, p: dict) -> np.ndarray:
    """The single-track model with per-axle Pacejka lateral forces (peak mu times the static axle load),
    rolling resistance and drag, at speeds above the low-speed threshold."""
    vx, vy, r, _, _, psi = s
    delta, a = u
    L = p["lf"] + p["lr"]
    fz_f, fz_r = p["m"] * p["g"] * p["lr"] / L, p["m"] * p["g"] * p["lf"] / L
    alpha_f = delta - math.atan2(vy + p["lf"] * r, vx)
    alpha_r = -math.atan2(vy - p["lr"] * r, vx)
    ff = p["mu"] * fz_f * math.sin(p["C"] * math.atan(p["Bf"] * alpha_f))
    fr = p["mu"] * fz_r * math.sin(p["C"] * math.atan(p["Br"] * alpha_r))
    drag = 0.5 * p["rho"] * p["cda"] * vx * vx / p["m"]
    return np.array([a - ff * math.sin(delta) / p["m"] - p["crr"] * p["g"] - drag + r * vy,
                     (ff * math.cos(delta) + fr) / p["m"] - r * vx,
                     (p["lf"] * ff * math.cos(delta) - p["lr"] * fr) / p["Iz"],
                     vx * math.cos(psi) - vy * math.sin(psi), vx * math.sin(psi) + vy * math.cos(psi), r])


def test_the_fmu_is_valid_has_its_own_names_and_declares_its_input_limits(car, tmp_path):
    assert validate_fmu(str(car)) == []
    checked = check_fmu(car, mapping=builtin_mapping("Car"))
    assert checked.problems == [] and checked.warnings == []
    mapping = builtin_mapping("Car")
    assert mapping["vx"] == "u_long" and mapping["delta"] == "steer_angle" and set(mapping.values()).isdisjoint(
        {"vx", "vy", "omega", "delta", "a", "m", "I"})
    path = tmp_path / "car.yaml"
    path.write_text("name: car\nduration: 1\nstep: 0.05\nplant: {fmu: Car, initial: {vx: 15.0}}\n")
    vehicle = scenario_vehicle(load_scenario(path), RunContext(kept_plants=0))
    assert vehicle.steer == 0.5 and vehicle.accel == (-8.0, 3.0)


def test_the_fmu_matches_its_equations_solved_by_an_adaptive_solver(car):
    """Random piecewise-constant steering and acceleration at 10-28 m/s for 20 s: the FMU's fixed-step RK4
    against DOP853 on the reference equations."""
    rng = np.random.default_rng(4)
    ref = np.array([18.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    t, worst, turned = 0.0, 0.0, 0.0
    with _plant(car, initial={"vx": 18.0}) as plant:
        while t < 20.0:
            vx = ref[0]
            a = rng.uniform(0.5, 3.0) if vx < 12 else rng.uniform(-6.0, -1.0) if vx > 26 else rng.uniform(-3.0, 2.0)
            u = np.array([rng.uniform(-0.04, 0.04), a])
            k = int(rng.integers(4, 30))
            for j in range(k):
                plant.do_step(t + j * H, H, u)
            sol = solve_ivp(lambda _t, x, u=u: _reference(x, u, CAR), (t, t + k * H), ref, method="DOP853",
                            rtol=1e-10, atol=1e-10)
            ref, t = sol.y[:, -1], t + k * H
            out = plant.outputs()
            got = np.array([out[s] for s in ("vx", "vy", "omega", "X", "Y", "psi")])
            worst = max(worst, float(np.max(np.abs(got[:3] - ref[:3]))))
            turned = max(turned, abs(ref[2]))
    assert turned > 0.1  # the run turned: the tyre forces were exercised
    assert worst < 1e-6


def test_the_coast_down_is_the_closed_form_of_rolling_resistance_and_drag(car):
    """Straight, no demand: du/dt = -k1 - k2 u^2, so u(t) = sqrt(k1/k2) tan(atan(u0 sqrt(k2/k1)) - sqrt(k1 k2) t)."""
    k1, k2 = CAR["crr"] * CAR["g"], 0.5 * CAR["rho"] * CAR["cda"] / CAR["m"]
    u0, steps = 30.0, 200
    with _plant(car, initial={"vx": u0}) as plant:
        for k in range(steps):
            plant.do_step(k * H, H, np.zeros(2))
        vx = plant.outputs()["vx"]
    t = steps * H
    expected = math.sqrt(k1 / k2) * math.tan(math.atan(u0 * math.sqrt(k2 / k1)) - math.sqrt(k1 * k2) * t)
    assert vx == pytest.approx(expected, abs=1e-9)
    assert u0 - vx > 3.0  # drag and rolling resistance took a car's share of the speed in 10 s


def test_parameters_set_through_the_fmus_names_change_the_car(car):
    """A heavier car on a lower-friction road turns less under the same steering."""
    def yaw(parameters: dict | None) -> float:
        with _plant(car, parameters=parameters, initial={"vx": 20.0}) as plant:
            for k in range(40):
                plant.do_step(k * H, H, np.array([0.05, 0.0]))
            return plant.outputs()["omega"]
    assert yaw({"mass": 2000.0, "tyre_mu": 0.5}) < yaw(None)
