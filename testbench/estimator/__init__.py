"""Estimator blocks: `measured`, `ts-mhe`, `ekf`, `ukf` (registered by importing their modules)."""
from testbench.estimator import measured  # noqa: F401
