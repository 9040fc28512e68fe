extends: paper_racing.yaml
name: paper_racing_mhe_covariance
description: >
  The paper's experiment with the TS-MHE weighted by the noise covariances (the process noise from the model's
  identification, the paper's measurement noise) and a disturbance state, instead of the paper's weights:
  estimates of vx and omega better than their measurements.
tags: [paper, racing, ts-mpc, ts-mhe, estimation]
estimator: {type: ts-mhe, weights: covariance, disturbance: true}
criteria:
  vx_hat_over_meas: {max: 0.7}      # rmse of vx_hat / rmse of vx_meas
  omega_hat_over_meas: {max: 1.0}   # no worse than the measurement (the paper's weights: 4.8 times worse)
