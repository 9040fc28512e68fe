"""The pure-Python BARC reference (`testbench.plant.barc`) against an adaptive ODE solver and against physics."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from testbench.envelope import STEP
from testbench.plant.barc import BarcParameters, BarcPlant, PlantError, derivatives, rk4_step, substeps

P = BarcParameters()


def _segments(rng: np.random.Generator, n: int) -> list[tuple[int, np.ndarray]]:
    """n random piecewise-constant inputs (steps held, [delta, a]) that keep the car near 1.5 m/s."""
    return [(int(rng.integers(5, 20)), np.array([rng.uniform(-0.2, 0.2), rng.uniform(0.6, 1.4)]))
            for _ in range(n)]


def test_rk4_matches_solve_ivp_over_ten_seconds() -> None:
    s = np.array([1.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    ref = s.copy()
    t = 0.0
    segments = _segments(np.random.default_rng(1), 30)
    assert sum(k for k, _ in segments) * STEP >= 10.0
    worst, vx_min = 0.0, np.inf
    for k, u in segments:
        for _ in range(k):
            s = rk4_step(s, u, STEP, P)
        sol = solve_ivp(lambda _t, x, u=u: derivatives(x, u, P), (t, t + k * STEP), ref, method="DOP853",
                        rtol=1e-10, atol=1e-12)
        ref, t = sol.y[:, -1], t + k * STEP
        worst, vx_min = max(worst, np.max(np.abs(s - ref))), min(vx_min, s[0])
    assert vx_min > 0.5  # the run stayed in the regime the test is about
    assert abs(s[5]) > 0.5  # and it turned
    assert worst < 1e-6


def test_straight_line_coast_decelerates_at_mu_g() -> None:
    """delta = 0, vy = omega = 0: no tyre force, dvx/dt = a - mu*g exactly (RK4 integrates it exactly)."""
    plant = BarcPlant(initial={"vx": 2.0, "X": 1.0})
    for k in range(30):
        plant.do_step(k * STEP, STEP, np.zeros(2))
    out, t = plant.outputs(), 30 * STEP
    assert out["vx"] == pytest.approx(2.0 - P.mu * P.g * t, abs=1e-12)
    assert out["X"] == pytest.approx(1.0 + 2.0 * t - 0.5 * P.mu * P.g * t * t, abs=1e-12)
    assert out["vy"] == out["omega"] == out["Y"] == out["psi"] == 0.0


def test_substep_rule_is_robust_to_round_off() -> None:
    assert substeps(STEP, 1e-3) == 34
    assert substeps(0.01, 1e-3) == 10  # 0.01 / 1e-3 = 10.000000000000002 in floating point
    assert substeps(1e-4, 1e-3) == 1


def test_plant_refuses_non_finite_inputs_and_a_reversing_start() -> None:
    plant = BarcPlant(initial={"vx": 0.1})
    with pytest.raises(PlantError, match="non-finite"):
        plant.do_step(0.0, STEP, np.array([np.nan, 0.0]))
    assert plant.outputs()["vx"] == 0.1  # the state was not advanced
    with pytest.raises(PlantError, match=r"vx=-0.1 m/s: the car drives forward only"):
        BarcPlant(initial={"vx": -0.1})


# ------------------------------------------------------------------------------------------ low speed, standstill


def _run(plant: BarcPlant, inputs: list[np.ndarray]) -> np.ndarray:
    rows = []
    for k, u in enumerate(inputs):
        plant.do_step(k * STEP, STEP, u)
        rows.append(plant.state.copy())
    return np.array(rows)


@pytest.mark.parametrize("a", [0.0, -1.0])
def test_coast_down_and_braking_stop_the_car_at_the_coulomb_solution(a: float) -> None:
    """Straight line: rolling resistance (and the brake) decelerate at mu*g - a until the car stops, then hold it:
    vx = max(v0 - (mu g - a) t, 0), X = v0^2 / (2 (mu g - a)) from the stop on; it never reverses."""
    v0, decel = 1.0, P.mu * P.g - a
    rows = _run(BarcPlant(initial={"vx": v0}), [np.array([0.0, a])] * 45)
    t = STEP * np.arange(1, 46)
    stop = v0 / decel
    assert np.min(np.abs(t - stop)) > 2e-3  # no sample inside the sub-step where the car stops
    np.testing.assert_allclose(rows[:, 0], np.maximum(v0 - decel * t, 0.0), rtol=0, atol=1e-12)
    moving = t < stop
    np.testing.assert_allclose(rows[moving, 3], v0 * t[moving] - 0.5 * decel * t[moving] ** 2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows[~moving, 3], v0**2 / (2 * decel), rtol=0, atol=1e-6)
    assert np.all(rows[~moving, 0] == 0.0) and np.all(np.diff(rows[~moving, 3]) == 0.0)  # at rest, exactly


def test_at_rest_the_car_moves_off_only_when_the_drive_exceeds_the_resistance() -> None:
    held = _run(BarcPlant(initial={"vx": 0.0}), [np.array([0.2, a]) for a in (-1.0, 0.0, 0.5, P.mu * P.g)] * 10)
    assert np.all(held == 0.0)  # braked, coasting or a drive below mu*g: nothing moves, steering or not
    rows = _run(BarcPlant(initial={"vx": 0.0}), [np.array([0.0, 1.5])] * 30)
    t = STEP * np.arange(1, 31)
    np.testing.assert_allclose(rows[:, 0], (1.5 - P.mu * P.g) * t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows[:, 3], 0.5 * (1.5 - P.mu * P.g) * t**2, rtol=0, atol=1e-12)


def test_launch_from_rest_while_steering_matches_solve_ivp() -> None:
    """From rest through vx_low into the dynamic range, steering held: RK4 against DOP853 on the same equations
    (the slip angles are continuous at vx_low, so an adaptive solver resolves the switch)."""
    u = np.array([0.2, 1.5])
    rows = _run(BarcPlant(initial={"vx": 0.0}), [u] * 60)
    ref = solve_ivp(lambda _t, x: derivatives(x, u, P), (0.0, 60 * STEP), np.zeros(6), method="DOP853",
                    rtol=1e-10, atol=1e-12, dense_output=True).sol(STEP * np.arange(1, 61)).T
    assert rows[0, 0] < P.vx_low < rows[-1, 0] and rows[-1, 5] > 0.1  # it crossed vx_low and turned
    np.testing.assert_allclose(rows, ref, rtol=0, atol=1e-6)


def test_below_vx_low_the_lateral_motion_is_the_kinematic_bicycles() -> None:
    """At a steady creep the tyres hold the no-slip state: omega = vx tan(delta) / (lf + lr), vy = lr omega."""
    plant = BarcPlant(initial={"vx": 0.03})
    rows = _run(plant, [np.array([0.2, P.mu * P.g])] * 10)
    omega = rows[-1, 0] * np.tan(0.2) / (P.lf + P.lr)
    assert rows[-1, 0] == pytest.approx(rows[-2, 0], abs=1e-6) and 0.02 < rows[-1, 0] < P.vx_low  # steady, low
    assert rows[-1, 2] == pytest.approx(omega, rel=1e-3) and rows[-1, 1] == pytest.approx(P.lr * omega, rel=1e-3)


def test_low_speed_slip_angles_are_continuous_and_the_dynamic_ones_above_vx_low() -> None:
    rng = np.random.default_rng(4)
    s = np.column_stack([rng.uniform(P.vx_low, 3.0, 200), rng.uniform(-0.1, 0.1, 200), rng.uniform(-2, 2, 200)])
    u = np.column_stack([rng.uniform(-0.249, 0.249, 200), rng.uniform(-1, 4, 200)])
    vx, vy, om, delta = s[:, 0], s[:, 1], s[:, 2], u[:, 0]
    # the paper's equations (docs/model.md), written out: identical to the last bit above vx_low
    fyf = P.d * np.sin(P.c * np.arctan(P.b * (delta - np.arctan((vy + P.lf * om) / vx))))
    fyr = P.d * np.sin(P.c * np.arctan(P.b * -np.arctan((vy - P.lr * om) / vx)))
    paper = np.column_stack([u[:, 1] - fyf * np.sin(delta) / P.m - P.mu * P.g + om * vy,
                             (fyf * np.cos(delta) + fyr) / P.m - om * vx,
                             (fyf * P.lf * np.cos(delta) - fyr * P.lr) / P.I])
    np.testing.assert_array_equal(derivatives(s, u, P), paper)
    at = s.copy()
    at[:, 0] = P.vx_low
    below = at.copy()
    below[:, 0] = np.nextafter(P.vx_low, 0.0)
    np.testing.assert_allclose(derivatives(below, u, P), derivatives(at, u, P), rtol=0, atol=1e-9)
