"""The BARC FMU through `FMUPlant` against the Python reference, an adaptive ODE solver and the equations."""
from __future__ import annotations

import math

import numpy as np
import pytest
from plant_runs import random_inputs, run_outputs
from scipy.integrate import solve_ivp

from testbench.envelope import STEP
from testbench.errors import InputError, SimulationError
from testbench.plant.barc import STATE, BarcParameters, BarcPlant, derivatives
from testbench.plant.fmuplant import FMUPlant

P = BarcParameters()


@pytest.fixture
def plant(barc_fmu):
    with FMUPlant(barc_fmu) as p:
        yield p


def test_matches_python_reference_under_random_inputs(barc_fmu, plant) -> None:
    inputs = random_inputs(barc_fmu, seed=7, seconds=12.0)
    fmu, ref = run_outputs(plant, inputs), run_outputs(BarcPlant(), inputs)
    assert np.ptp(fmu[:, 0]) > 1.0 and np.max(np.abs(fmu[:, 2])) > 0.5  # it accelerated, braked and turned
    np.testing.assert_allclose(fmu, ref, rtol=0, atol=1e-8)


def test_matches_solve_ivp(barc_fmu, plant) -> None:
    inputs = random_inputs(barc_fmu, seed=3, seconds=10.0)
    fmu = run_outputs(plant, inputs)
    ends = [k for k in range(len(inputs)) if k + 1 == len(inputs) or inputs[k + 1] is not inputs[k]]
    x, start, worst = np.array([1.0, 0, 0, 0, 0, 0]), 0, 0.0
    for end in ends:  # one solve per constant-input segment
        u = inputs[end]
        x = solve_ivp(lambda _t, s, u=u: derivatives(s, u, P), (start * STEP, (end + 1) * STEP), x, method="DOP853",
                      rtol=1e-10, atol=1e-12).y[:, -1]
        worst, start = max(worst, np.max(np.abs(fmu[end] - x))), end + 1
    assert len(ends) > 10 and worst < 1e-6


def test_friction_changes_vx_by_minus_dmu_g_t(barc_fmu) -> None:
    """Straight line (delta = 0, vy0 = omega0 = 0): vx(t) = vx0 + (a - mu g) t, so dvx = -dmu g t."""
    t = 60 * STEP
    inputs = [np.array([0.0, 1.5])] * 60
    with FMUPlant(barc_fmu, parameters={"mu": 0.2}, initial={"vx": 2.0}) as p:
        vx = run_outputs(p, inputs)[-1, 0]
    assert vx == pytest.approx(2.0 + (1.5 - 0.2 * P.g) * t, abs=1e-12)
    assert vx - (2.0 + (1.5 - P.mu * P.g) * t) == pytest.approx(-(0.2 - P.mu) * P.g * t, abs=1e-12)


def test_initial_pose_shifts_and_rotates_the_path(barc_fmu) -> None:
    inputs = random_inputs(barc_fmu, seed=5, seconds=3.0)
    with FMUPlant(barc_fmu) as p:
        base = run_outputs(p, inputs)
    with FMUPlant(barc_fmu, initial={"vx": 1.0, "X": 1.0, "Y": -2.0, "psi": math.pi / 2}) as p:
        moved = run_outputs(p, inputs)
    np.testing.assert_allclose(moved[:, :3], base[:, :3], atol=1e-12)  # the body-frame motion is the same
    np.testing.assert_allclose(moved[:, 3], 1.0 - base[:, 4], atol=1e-9)  # X' = X0 - Y (rotated by 90 deg)
    np.testing.assert_allclose(moved[:, 4], -2.0 + base[:, 3], atol=1e-9)  # Y' = Y0 + X
    np.testing.assert_allclose(moved[:, 5], base[:, 5] + math.pi / 2, atol=1e-12)


def test_mass_parameter_matches_python_reference(barc_fmu) -> None:
    inputs = random_inputs(barc_fmu, seed=11, seconds=4.0)
    with FMUPlant(barc_fmu, parameters={"m": 3.0, "d": 11.76}) as p:
        heavy = run_outputs(p, inputs)
    ref = run_outputs(BarcPlant(params=P.with_values({"m": 3.0, "d": 11.76})), inputs)
    np.testing.assert_allclose(heavy, ref, atol=1e-10)
    assert np.max(np.abs(heavy - run_outputs(BarcPlant(), inputs))) > 1e-3  # the parameters were applied


def test_two_instances_do_not_interfere(barc_fmu) -> None:
    a_in, b_in = random_inputs(barc_fmu, seed=1, seconds=2.0), random_inputs(barc_fmu, seed=2, seconds=2.0)
    n = min(len(a_in), len(b_in))
    with FMUPlant(barc_fmu) as a, FMUPlant(barc_fmu, initial={"vx": 2.0}) as b:
        rows_a, rows_b = [], []
        for k in range(n):  # interleaved
            a.do_step(k * STEP, STEP, a_in[k])
            b.do_step(k * STEP, STEP, b_in[k])
            rows_a.append([a.outputs()[s] for s in STATE])
            rows_b.append([b.outputs()[s] for s in STATE])
    np.testing.assert_allclose(rows_a, run_outputs(BarcPlant(), a_in[:n]), atol=1e-12)
    np.testing.assert_allclose(rows_b, run_outputs(BarcPlant(initial={"vx": 2.0}), b_in[:n]), atol=1e-12)


def test_reset_returns_to_the_initial_state(barc_fmu) -> None:
    inputs = random_inputs(barc_fmu, seed=4, seconds=2.0)
    with FMUPlant(barc_fmu, initial={"vx": 1.5, "Y": 0.5}) as p:
        first = run_outputs(p, inputs)
        p.reset()
        assert p.outputs() == {"vx": 1.5, "vy": 0.0, "omega": 0.0, "X": 0.0, "Y": 0.5, "psi": 0.0}
        np.testing.assert_array_equal(run_outputs(p, inputs), first)
        p.reset({"vx": 2.0})
        assert p.outputs()["vx"] == 2.0 and p.outputs()["Y"] == 0.0  # a new initial replaces the old one


def test_state_round_trip_reproduces_the_trajectory(barc_fmu, plant) -> None:
    inputs = random_inputs(barc_fmu, seed=9, seconds=3.0)
    run_outputs(plant, inputs[:30])
    saved, at_save = plant.get_state(), plant.outputs()
    later = run_outputs(plant, inputs[30:])
    plant.set_state(saved)
    assert plant.outputs() == at_save
    np.testing.assert_array_equal(run_outputs(plant, inputs[30:]), later)


@pytest.mark.parametrize("h", [STEP, 0.01, 0.1])
def test_communication_steps(barc_fmu, h: float) -> None:
    """Any step size: the FMU equals the reference at that step, and all step sizes reach the same state."""
    n = round(3.0 / h)
    inputs = [np.array([0.15, 1.2])] * n
    with FMUPlant(barc_fmu) as p:
        fmu = run_outputs(p, inputs, h)
    np.testing.assert_allclose(fmu, run_outputs(BarcPlant(), inputs, h), atol=1e-10)
    x = solve_ivp(lambda _t, s: derivatives(s, inputs[0], P), (0.0, 3.0), [1.0, 0, 0, 0, 0, 0], method="DOP853",
                  rtol=1e-10, atol=1e-12).y[:, -1]
    np.testing.assert_allclose(fmu[-1], x, atol=1e-6)


def test_braking_stops_the_car_and_holds_it_without_reversing(barc_fmu) -> None:
    """a = -1 from 0.3 m/s: vx = 0.3 - (1 + mu g) t until it stops at 0.151 s, then exactly 0 (and the FMU
    state can still be saved, restored and reset)."""
    with FMUPlant(barc_fmu, initial={"vx": 0.3}) as p:
        p.do_step(0.0, STEP, np.array([0.0, -1.0]))
        saved = p.get_state()
        rows = run_outputs(p, [np.array([0.0, -1.0])] * 29)
        t = STEP * np.arange(2, 31)
        np.testing.assert_allclose(rows[:, 0], np.maximum(0.3 - (1.0 + P.mu * P.g) * t, 0.0), rtol=0, atol=1e-12)
        assert np.all(rows[5:, 0] == 0.0) and np.all(rows[5:, 3] == rows[5, 3])
        p.set_state(saved)
        assert p.outputs()["vx"] == pytest.approx(0.3 - (1.0 + P.mu * P.g) * STEP, abs=1e-12)
        p.reset()
        assert p.outputs()["vx"] == 0.3


def test_matches_python_reference_through_stops_and_launches(barc_fmu) -> None:
    """Stop-and-go with steering from rest (launch, brake to a stop, creep below vx_low, launch again, a
    braked stop at full lock): the FMU against the numpy reference of the same low-speed treatment."""
    inputs = ([np.array([0.2, 1.5])] * 40 + [np.array([-0.15, -1.0])] * 40 + [np.array([0.1, 0.5])] * 20
              + [np.array([0.0, 2.0])] * 30 + [np.array([0.249, -1.0])] * 40)
    with FMUPlant(barc_fmu, initial={"vx": 0.0}) as p:
        fmu = run_outputs(p, inputs)
    assert np.sum(fmu[:, 0] == 0.0) > 50 and np.max(fmu[:, 0]) > 1.0  # it stood still and drove
    np.testing.assert_allclose(fmu, run_outputs(BarcPlant(initial={"vx": 0.0}), inputs), rtol=0, atol=1e-12)


def test_launch_from_rest_matches_solve_ivp(barc_fmu) -> None:
    u = np.array([0.15, 2.0])
    with FMUPlant(barc_fmu, initial={"vx": 0.0}) as p:
        fmu = run_outputs(p, [u] * 45)
    ref = solve_ivp(lambda _t, s: derivatives(s, u, P), (0.0, 45 * STEP), np.zeros(6), method="DOP853",
                    rtol=1e-10, atol=1e-12, dense_output=True).sol(STEP * np.arange(1, 46)).T
    assert fmu[0, 0] < P.vx_low < fmu[-1, 0]
    np.testing.assert_allclose(fmu, ref, rtol=0, atol=1e-6)


def test_non_finite_input_is_a_simulation_error(barc_fmu, plant) -> None:
    with FMUPlant(barc_fmu) as other, pytest.raises(SimulationError, match="delta=inf"):
        other.do_step(0.0, STEP, np.array([np.inf, -1.0]))  # another instance's failure ...
    with pytest.raises(SimulationError, match="non-finite input delta=nan") as err:
        plant.do_step(0.0, STEP, np.array([np.nan, 0.0]))
    assert "inf" not in str(err.value)  # ... is not reported here
    plant.do_step(0.0, STEP, np.array([0.0, 1.0]))  # the instance and the process are fine
    assert plant.outputs()["vx"] == pytest.approx(1.0 + (1.0 - P.mu * P.g) * STEP, abs=1e-12)
    plant.close()
    with pytest.raises(SimulationError, match="closed"):
        plant.do_step(STEP, STEP, np.array([0.0, 1.0]))


def test_bad_initial_state_and_names_are_input_errors(barc_fmu) -> None:
    with pytest.raises(InputError, match="vx=-0.01 m/s at t=0.0000: the car drives forward only") as err:
        FMUPlant(barc_fmu, initial={"vx": -0.01})
    assert err.value.file == str(barc_fmu)
    with pytest.raises(InputError, match="no variable 'nope'"):
        FMUPlant(barc_fmu, parameters={"nope": 1.0})
    with pytest.raises(InputError, match="FMU variable .vx. is a Real continuous output; a parameter must be a scalar Real parameter or input"):
        FMUPlant(barc_fmu, parameters={"vx": 1.0})
    with pytest.raises(InputError, match="unknown initial state"):
        FMUPlant(barc_fmu, initial={"speed": 1.0})
    with pytest.raises(InputError, match="no variable 'Xpos'"):
        FMUPlant(barc_fmu, mapping={"X": "Xpos"})  # a mapped pose must exist
    with pytest.raises(InputError, match="not a number"):
        FMUPlant(barc_fmu, parameters={"mu": "wet"})
