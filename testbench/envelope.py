"""The operating envelope and actuator limits of the BARC car (docs/model.md), and the bench's signal names.

BARC's own definition: `testbench.vehicle.Vehicle` builds its default from these bounds; every block, metric and
plot takes its bounds from the run's `Vehicle`, never from here.
"""
from __future__ import annotations

import numpy as np

STEP = 1.0 / 30.0
"""Sampling and communication step of the paper's loop [s] (the learned model is discrete at this step)."""

STATE_NAMES = ("vx", "vy", "omega")
INPUT_NAMES = ("delta", "a")
POSE_NAMES = ("X", "Y", "psi")

# State envelope X_d (TS-MHE region, TS-MPC soft bounds, scheduling-variable range of the TS model).
X_MIN = np.array([0.1, -0.12, -1.96])
X_MAX = np.array([2.7, 0.12, 1.96])

# Input bounds and per-step rate bounds (at the 1/30 s step).
U_MIN = np.array([-0.249, -1.0])
U_MAX = np.array([0.249, 4.0])
DU_MAX = np.array([0.05, 0.5])

# Measurement noise of the paper: variances of vx and omega.
PAPER_NOISE_VARIANCE = {"vx": 1e-6, "omega": 4e-8}

BOUND_TOL = 1e-6
"""Slack allowed before an input or a rate counts as a violation (solver round-off)."""
