extends: paper_racing.yaml
name: paper_racing_ltv
description: >
  The paper's experiment with the physics comparator: the same QP on the linearized reference equations
  (LTV-MPC) instead of the learned TS model; TS-MHE estimates vy.
tags: [paper, racing, ltv-mpc, ts-mhe]
controller: {type: ltv-mpc}
