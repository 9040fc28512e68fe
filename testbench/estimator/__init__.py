"""Estimator blocks: `measured`, `ts-mhe` (`mhe`), `ekf` and `ukf` (`kalman`)."""
