"""The low-speed handover: the PI law below a controller's `min_speed`, the controller above it (+ hysteresis)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from testbench import run_scenario
from testbench.controller.handover import HYSTERESIS, LowSpeedHandover
from testbench.controller.pi import PIController, PISettings
from testbench.envelope import DU_MAX, STEP, U_MIN

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


class _Recorder:
    """A controller that outputs a fixed input and records its resets."""

    min_speed = 0.1
    preview = 4

    def __init__(self):
        self.info = {"mine": 7.0}
        self.resets: list[tuple[np.ndarray, np.ndarray]] = []

    def reset(self, seed, x0, u0):
        self.resets.append((np.array(x0, float), np.array(u0, float)))

    def make_step(self, x_hat, ref):
        return np.array([0.01, 0.3])


def _ref(vx: float) -> np.ndarray:
    return np.tile([vx, 0.2], (4, 1))


def test_below_min_speed_the_pi_law_drives_with_hysteresis_and_bumpless_restarts():
    inner = _Recorder()
    guard = LowSpeedHandover(inner, STEP)
    guard.reset(3, np.array([0.0, 0.0, 0.0]), np.zeros(2))
    assert guard.preview == 4 and len(inner.resets) == 1
    pi = PIController(PISettings(), step=STEP)
    pi.reset(3, np.zeros(3), np.zeros(2))
    x = np.array([0.05, 0.0, 0.0])
    np.testing.assert_array_equal(guard.make_step(x, _ref(1.0)), pi.make_step(x, _ref(1.0)))  # the PI law
    assert guard.info == {"ctrl_low_speed": 1.0}
    guard.make_step(np.array([0.1 + 0.5 * HYSTERESIS, 0, 0]), _ref(1.0))  # above min_speed, inside the band
    assert guard.info["ctrl_low_speed"] == 1.0 and len(inner.resets) == 1
    applied = guard.make_step(np.array([0.1 + 0.5 * HYSTERESIS, 0, 0]), _ref(1.0))
    u = guard.make_step(np.array([0.1 + HYSTERESIS, 0.0, 0.02]), _ref(1.0))  # out of the band: back to it
    np.testing.assert_array_equal(u, [0.01, 0.3])
    assert guard.info == {"mine": 7.0, "ctrl_low_speed": 0.0}
    np.testing.assert_array_equal(inner.resets[-1][1], applied)  # restarted from the input applied last
    guard.make_step(np.array([0.12, 0, 0]), _ref(1.0))  # still above min_speed: stays
    assert guard.info["ctrl_low_speed"] == 0.0
    guard.make_step(np.array([0.5, 0, 0]), _ref(0.05))  # a reference below min_speed hands over as well
    assert guard.info["ctrl_low_speed"] == 1.0
    nan = guard.make_step(np.array([np.nan, 0, 0]), _ref(1.0))  # NaN is not low: the controller handles it
    assert guard.info["ctrl_low_speed"] == 0.0 and np.all(np.isfinite(nan))


def test_a_zero_reference_holds_the_car_with_the_brake_at_the_rate_bound():
    guard = LowSpeedHandover(_Recorder(), STEP)
    guard.reset(0, np.zeros(3), np.array([0.0, 0.981]))
    a = [guard.make_step(np.zeros(3), _ref(0.0))[1] for _ in range(6)]
    np.testing.assert_allclose(a, np.maximum(0.981 - DU_MAX[1] * np.arange(1, 7), U_MIN[1]))
    launch = guard.make_step(np.zeros(3), _ref(1.0))  # the reference rises: the PI law from the held brake
    assert launch[1] == U_MIN[1] + DU_MAX[1]


@pytest.mark.parametrize("estimator", ["ts-mhe", "measured"])
def test_the_shipped_straight_launch_drives_straight_with_either_estimator(estimator):
    """launch_from_rest (omega_ref 0): the TS-MPC takes the loop at 0.17 m/s with the 2 m/s reference out of its
    horizon's reach. It used to steer there, to buy speed through the model's lateral coupling, and ended far to
    the side (docs/model.md, Terminal set out of reach)."""
    doc = yaml.safe_load((SCENARIOS / "launch_from_rest.yaml").read_text())
    doc["estimator"] = {"type": estimator}
    if estimator == "measured":
        del doc["criteria"]["mhe_failures"]
    result = run_scenario(doc)
    m = result.metrics
    assert result.status == "passed", [c for c in result.checks if not c.passed]
    assert m["ctrl_low_speed_steps"] > 0  # the PI law launched it, then the MPC took over
    assert m["max_abs_omega"] < 0.03 and m["max_abs_lateral_offset_m"] < 0.1 and m["final_heading_error_rad"] < 0.01
    assert abs(m["max_vx"] - 2.0) < 0.05 and m["vx_settling_time_s"] < 1.5
