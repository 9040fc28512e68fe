"""The `pi` controller: PI speed control on `a` and PI yaw-rate control on `delta`, with feed-forward.

A simple, robust baseline so closed-loop scenarios exist without a learned model. Feed-forward: `a` cancels the
rolling resistance mu*g; `delta` is the kinematic steering for the reference yaw rate, (lf + lr) * omega_ref / vx.
The output respects the input and rate bounds (the integrators stop while the output saturates).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from testbench.blocks import BlockContext, settings_from
from testbench.envelope import STEP
from testbench.vehicle import Vehicle


@dataclass
class PISettings:
    kp_speed: float = 2.0
    """Proportional gain of the speed loop [(m/s^2) / (m/s)]."""
    ki_speed: float = 1.0
    """Integral gain of the speed loop [(m/s^2) / m]."""
    kp_yaw: float = 0.05
    """Proportional gain of the yaw-rate loop [rad / (rad/s)]."""
    ki_yaw: float = 0.5
    """Integral gain of the yaw-rate loop [rad / rad]."""
    friction_ff: float = 0.981
    """Feed-forward acceleration [m/s^2] (mu*g of the BARC car)."""
    wheelbase: float | None = None
    """lf + lr [m], for the kinematic steering feed-forward; None: BARC's 0.25 m in proportion to the vehicle's
    length (`Vehicle.size_ratio`)."""


@dataclass
class PIController:
    settings: PISettings
    step: float = STEP
    preview: int = 1
    info: dict[str, float] = field(default_factory=dict)
    vehicle: Vehicle = field(default_factory=Vehicle)
    """The input bounds and rates (per second; per step at `step`) the output keeps."""

    def __post_init__(self) -> None:
        self._u_min, self._u_max, self._du_max = self.vehicle.u_min, self.vehicle.u_max, self.vehicle.du_max(self.step)
        given = self.settings.wheelbase
        self._wheelbase = given if given is not None else 0.25 * self.vehicle.size_ratio

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None:
        self._integral = np.zeros(2)
        self._u = np.asarray(u0, dtype=float).copy()

    def make_step(self, x_hat: np.ndarray, ref: np.ndarray) -> np.ndarray:
        s = self.settings
        vx = max(float(x_hat[0]), 0.1)
        err = np.array([ref[0, 1] - x_hat[2], ref[0, 0] - x_hat[0]])  # [yaw-rate error, speed error]
        ff = np.array([self._wheelbase * ref[0, 1] / vx, s.friction_ff])
        kp, ki = np.array([s.kp_yaw, s.kp_speed]), np.array([s.ki_yaw, s.ki_speed])
        raw = ff + kp * err + ki * (self._integral + err * self.step)
        lo = np.maximum(self._u_min, self._u - self._du_max)
        hi = np.minimum(self._u_max, self._u + self._du_max)
        u = np.clip(raw, lo, hi)
        self._integral += np.where(u == raw, err * self.step, 0.0)  # conditional integration (anti-windup)
        self._u = u
        return u.copy()


def pi_controller(settings: Mapping[str, Any], context: BlockContext) -> PIController:
    return PIController(settings_from(PISettings, settings, "controller"), step=context.step,
                        vehicle=context.vehicle)
