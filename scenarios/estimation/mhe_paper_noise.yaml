extends: base.yaml
name: estimation_mhe_paper_noise
description: vy estimated by ts-mhe on the learned TS model, measurement noise at the paper's levels.
estimator: {type: ts-mhe}
criteria:
  rmse_vy_hat: {max: 0.002}    # issue target: 0.01
  max_abs_vy_hat_error: {max: 0.005}
  estimate_outside_envelope: {max: 0}
  mhe_failures: {max: 0}
