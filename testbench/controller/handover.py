"""The low-speed handover: below its model's envelope a controller gives the loop to the PI law.

The TS-MPC's learned model and the LTV-MPC's linearized physics hold for vx in [0.1, 2.7] m/s (the TS model's
data range; the physics model is singular at rest). A launch from rest or a stop leaves that range, and an MPC
that keeps vx >= 0.1 as a soft bound would fight a stop. A controller says where its model starts with a
`min_speed` attribute [m/s]; the runner then wraps it in `LowSpeedHandover`:

- while the estimated speed or the reference speed (row 0) is below `min_speed`, the PI law (`PIController`
  with its default gains: kinematic steering feed-forward, rolling-resistance feed-forward, bounds and rates
  respected) drives: the car launches from rest or slows down; with a reference speed <= 0 the brake holds the
  car instead (a ramps at the rate bound to its lower bound, or to what the rate bound releases in
  `BRAKE_RELEASE_S`; the steering keeps the PI law; the PI law restarts
  from the held input when the reference rises again);
- once both are at or above `min_speed + HYSTERESIS`, the wrapped controller drives again, restarted (`reset`)
  from the estimate and the input applied last, so both hand-overs are bumpless within the rate bounds;
- `info`: the wrapped controller's keys on the steps it drives, and `ctrl_low_speed` (1 on the steps the PI law
  drove, else 0), counted by the metric `ctrl_low_speed_steps`.

A NaN estimate is not "low": the wrapped controller gets it and handles it (the MPC's fallback).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from testbench.columns import InfoColumn
from testbench.controller.pi import PIController, PISettings
from testbench.vehicle import BARC, Vehicle

BRAKE_RELEASE_S = -BARC.accel[0] / BARC.accel_rate
"""Longest release of the holding brake at the acceleration rate limit [s] (BARC's: its whole braking range)."""
HYSTERESIS = 0.05
"""Speed above `min_speed` [m/s] at which the wrapped controller takes the loop back (no chattering under noise)."""


class LowSpeedHandover:
    """A controller with a `min_speed`, handing over to the PI law below it (see the module docstring)."""

    HANDOVER = {"ctrl_low_speed": InfoColumn("handover", "the PI law drove the step (below the model's envelope)",
                                             metric="ctrl_low_speed_steps", label="PI law drives", color="#1a7f37")}

    @property
    def info_columns(self) -> dict[str, InfoColumn]:
        """The wrapped controller's info columns and the hand-over flag."""
        return {**(getattr(self.inner, "info_columns", None) or {}), **self.HANDOVER}

    def __init__(self, inner: Any, step: float, vehicle: Vehicle | None = None):
        self.inner = inner
        self.min_speed = float(inner.min_speed)
        self.preview = int(inner.preview)
        vehicle = vehicle or Vehicle()
        self.fallback = PIController(PISettings(), step=step, vehicle=vehicle)
        # the holding brake: the lower acceleration bound, but no deeper than the rate limit releases in
        # BRAKE_RELEASE_S (BARC's whole range, -1 m/s^2 at 15 m/s^3): a car's -8 m/s^2 would hold the launch back
        floor = max(float(vehicle.u_min[1]), -BRAKE_RELEASE_S * vehicle.accel_rate)
        self._brake_floor, self._brake_rate = floor, float(vehicle.du_max(step)[1])
        self.info: dict[str, float] = {}

    def __getattr__(self, name: str) -> Any:
        """Everything else is the wrapped block's (its settings, model, metrics, ...)."""
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None:
        self._seed = seed
        self._u = np.asarray(u0, dtype=float).copy()
        self._low: bool | None = None
        self.inner.reset(seed, x0, u0)
        self.fallback.reset(seed, x0, u0)
        self.info = {}

    def make_step(self, x_hat: np.ndarray, ref: np.ndarray) -> np.ndarray:
        limit = self.min_speed + (HYSTERESIS if self._low else 0.0)
        low = bool(x_hat[0] < limit or ref[0, 0] < limit)
        if self._low is not None and low != self._low:  # hand over, from the input applied last
            (self.fallback if low else self.inner).reset(self._seed, np.asarray(x_hat, dtype=float), self._u)
        self._low = low
        u = np.asarray((self.fallback if low else self.inner).make_step(x_hat, ref), dtype=float)
        if low and ref[0, 0] <= 0.0:  # stop requested: hold the car with the brake
            u[1] = max(self._brake_floor, self._u[1] - self._brake_rate)
            self.fallback.reset(self._seed, np.asarray(x_hat, dtype=float), u)
        self.info = {"ctrl_low_speed": 1.0} if low else {**self.inner.info, "ctrl_low_speed": 0.0}
        self._u = u
        return u
