"""Estimator blocks: `measured`, `ts-mhe`, `ekf`, `ukf` (registered by importing their modules)."""
from testbench.estimator import kalman, measured, mhe  # noqa: F401
