"""The low-speed estimate: kinematic below an estimator's `min_speed`, the estimator above it (+ hysteresis)."""
from __future__ import annotations

import numpy as np

from testbench.estimator.kinematic import HYSTERESIS, REAR_AXLE, LowSpeedEstimate


class _Recorder:
    min_speed = 0.1

    def __init__(self):
        self.info = {"mine": 1.0}
        self.resets: list[np.ndarray] = []

    def reset(self, seed, x0, u0):
        self.resets.append(np.array(x0, float))

    def make_step(self, y, u_prev):
        return np.array([y[0], 0.05, y[1]])


def test_kinematic_estimate_below_min_speed_and_a_restart_above_it():
    inner = _Recorder()
    est = LowSpeedEstimate(inner)
    est.reset(0, np.zeros(3), np.zeros(2))
    np.testing.assert_array_equal(est.make_step(np.array([0.04, 0.1]), np.zeros(2)), [0.04, REAR_AXLE * 0.1, 0.1])
    assert est.info == {"est_low_speed": 1.0} and REAR_AXLE == 0.125
    est.make_step(np.array([0.1 + 0.5 * HYSTERESIS, 0.2]), np.zeros(2))  # inside the band: still kinematic
    assert est.info["est_low_speed"] == 1.0 and len(inner.resets) == 1
    x = est.make_step(np.array([0.1 + HYSTERESIS, 0.2]), np.zeros(2))
    np.testing.assert_array_equal(x, [0.1 + HYSTERESIS, 0.05, 0.2])
    np.testing.assert_array_equal(inner.resets[-1], [0.1 + HYSTERESIS, REAR_AXLE * 0.2, 0.2])  # restarted from it
    assert est.info == {"mine": 1.0, "est_low_speed": 0.0}
    est.make_step(np.array([0.11, 0.2]), np.zeros(2))  # above min_speed: the estimator keeps running
    assert est.info["est_low_speed"] == 0.0 and len(inner.resets) == 2
    est.make_step(np.array([np.nan, 0.2]), np.zeros(2))  # NaN is not low: the estimator rejects it
    assert est.info["est_low_speed"] == 0.0
