"""The low-speed estimate: below its model's envelope an estimator gives way to the kinematic estimate.

The TS-MHE, EKF and UKF predict with the learned TS model (or the physics model), valid for vx in [0.1, 2.7]
m/s; the MHE and the filters also keep their estimates inside X_d, so at a standstill they would report
0.1 m/s. An estimator says where its model starts with a `min_speed` attribute [m/s]; the runner then wraps it
in `LowSpeedEstimate`:

- while the measured vx is below `min_speed`, the estimate is the kinematic one, [vx_meas, lr omega_meas,
  omega_meas]: at low speed the rear axle does not slip sideways, so vy = lr omega (docs/model.md, low speed);
- once the measured vx is at or above `min_speed + HYSTERESIS`, the wrapped estimator runs again, restarted
  (`reset`) from the kinematic estimate and the last input;
- `info`: the wrapped estimator's keys on the steps it runs, and `est_low_speed` (1 on the kinematic steps, else
  0), counted by the metric `est_low_speed_steps` (those steps are left out of `estimate_outside_envelope`).

A NaN measurement is not "low": the wrapped estimator gets it and rejects it.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from testbench.columns import InfoColumn
from testbench.plant.barc import BarcParameters

HYSTERESIS = 0.05
"""Speed above `min_speed` [m/s] at which the wrapped estimator runs again (no chattering under noise)."""
REAR_AXLE = BarcParameters().lr
"""Centre of gravity to rear axle [m] of the car the estimators' models are of (vy = lr omega at low speed)."""


class LowSpeedEstimate:
    """An estimator with a `min_speed`, giving the kinematic estimate below it (see the module docstring)."""

    HANDOVER = {"est_low_speed": InfoColumn("handover", "the step's estimate is the kinematic one (below the "
                                                        "estimator's envelope)",
                                            metric="est_low_speed_steps", label="kinematic estimate",
                                            color="#bc4c00")}

    @property
    def info_columns(self) -> dict[str, InfoColumn]:
        """The wrapped estimator's info columns and the hand-over flag."""
        return {**(getattr(self.inner, "info_columns", None) or {}), **self.HANDOVER}

    def __init__(self, inner: Any):
        self.inner = inner
        self.min_speed = float(inner.min_speed)
        self.info: dict[str, float] = {}

    def __getattr__(self, name: str) -> Any:
        """Everything else is the wrapped block's (its settings, model, metrics, ...)."""
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None:
        self._seed = seed
        self._low: bool | None = None
        self.inner.reset(seed, x0, u0)
        self.info = {}

    def make_step(self, y: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        vx, omega = float(y[0]), float(y[1])
        low = vx < self.min_speed + (HYSTERESIS if self._low else 0.0)
        kinematic = np.array([vx, REAR_AXLE * omega, omega])
        if self._low and not low:  # back in the model's range: restart from the kinematic estimate
            self.inner.reset(self._seed, kinematic, np.asarray(u_prev, dtype=float))
        self._low = low
        if low:
            self.info = {"est_low_speed": 1.0}
            return kinematic
        x_hat = np.asarray(self.inner.make_step(y, u_prev), dtype=float)
        self.info = {**self.inner.info, "est_low_speed": 0.0}
        return x_hat
