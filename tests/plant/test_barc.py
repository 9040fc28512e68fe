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


def test_plant_refuses_to_leave_the_safe_region() -> None:
    plant = BarcPlant(initial={"vx": 0.1})
    with pytest.raises(PlantError, match="vx="):
        plant.do_step(0.0, 0.1, np.array([0.0, -1.0]))
    assert plant.outputs()["vx"] == 0.1  # the state was not advanced
    with pytest.raises(PlantError, match="non-finite"):
        plant.do_step(0.0, STEP, np.array([np.nan, 0.0]))
