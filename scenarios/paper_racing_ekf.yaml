extends: paper_racing.yaml
name: paper_racing_ekf
description: The paper's experiment with the EKF (on the TS model's Jacobian) in place of the TS-MHE.
tags: [paper, racing, ts-mpc, ekf]
estimator: {type: ekf}
criteria:
  mhe_failures: null   # no MHE here: drop the inherited criterion
  kf_failures: {max: 0}
