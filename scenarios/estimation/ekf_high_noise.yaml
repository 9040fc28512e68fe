extends: base.yaml
name: estimation_ekf_high_noise
description: vy estimated by ekf with the measurement noise variances x100 (std 1e-2 m/s and 2e-3 rad/s).
noise: {preset: paper, scale: 100}
estimator: {type: ekf}
criteria:
  rmse_vy_hat: {max: 0.003}
  max_abs_vy_hat_error: {max: 0.01}
  estimate_outside_envelope: {max: 0}
