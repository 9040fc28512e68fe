"""The MPC's stage weights: the paper's tuning for BARC, normalised by another vehicle's envelope and rate limits.

Kept apart from the MPC so identification (the vertex constraint's LMI design) takes the same defaults without
importing the controller.
"""
from __future__ import annotations

from typing import cast

from testbench.vehicle import Vehicle

PAPER_Q = (0.26, 6.5e-7, 0.39)
"""The paper's state weights on [vx, vy, omega] for BARC (0.65 * diag(0.4, 1e-6, 0.6))."""
PAPER_R = (0.245, 0.105)
"""The paper's weights on the input changes [d delta, d a] for BARC at 1/30 s (0.35 * diag(0.7, 0.3))."""


def stage_weights(q: tuple[float, ...] | None, r: tuple[float, ...] | None, vehicle: Vehicle, step: float
                  ) -> tuple[tuple[float, float, float], tuple[float, float]]:
    """The diagonal weights (Q, R) for this vehicle at this step: `q` and `r` where given, else the paper's
    normalised by the vehicle's envelope (`Vehicle.state_weights`) and rate limits (`Vehicle.input_change_weights`):
    exactly the paper's for BARC at 1/30 s."""
    q = q if q is not None else vehicle.state_weights(PAPER_Q)
    r = r if r is not None else vehicle.input_change_weights(PAPER_R, step)
    return cast("tuple[float, float, float]", tuple(q)), cast("tuple[float, float]", tuple(r))
