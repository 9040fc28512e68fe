extends: base.yaml
name: estimation_mhe_mismatch
description: >
  vy estimated by ts-mhe when the plant differs from the learned model: rolling resistance mu and mass m +20 %.
plant:
  parameters: {mu: 0.12, m: 2.376}
estimator: {type: ts-mhe}
criteria:
  rmse_vy_hat: {max: 0.01}
  max_abs_vy_hat_error: {max: 0.02}
  estimate_outside_envelope: {max: 0}
