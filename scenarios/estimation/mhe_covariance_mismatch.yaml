extends: base.yaml
name: estimation_mhe_covariance_mismatch
description: >
  vy estimated by ts-mhe weighted by the noise covariances, with a disturbance state, when the plant differs from
  the learned model (mu and m +20 %): vx and omega estimated better than they are measured.
plant:
  parameters: {mu: 0.12, m: 2.376}
estimator: {type: ts-mhe, weights: covariance, disturbance: true}
criteria:
  rmse_vy_hat: {max: 0.01}
  vx_hat_over_meas: {max: 0.6}    # rmse of vx_hat / rmse of vx_meas (the paper's weights: 2.5)
  omega_hat_over_meas: {max: 1.0}
  estimate_outside_envelope: {max: 0}
