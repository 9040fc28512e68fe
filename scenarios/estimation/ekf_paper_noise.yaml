extends: base.yaml
name: estimation_ekf_paper_noise
description: vy estimated by ekf on the learned TS model, measurement noise at the paper's levels.
estimator: {type: ekf}
criteria:
  rmse_vy_hat: {max: 0.002}    # issue target: 0.01
  max_abs_vy_hat_error: {max: 0.005}
  estimate_outside_envelope: {max: 0}
  kf_failures: {max: 0}
