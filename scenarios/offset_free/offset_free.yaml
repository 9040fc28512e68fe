extends: mismatch.yaml
name: mpc_offset_free
description: >
  The mismatch sweep of mpc_mismatch.yaml with offset-free tracking: the TS-MHE estimates a constant disturbance
  on the vx and omega transitions, the TS-MPC one on its prediction, so the targets hold on the plant.
estimator: {disturbance: true}
controller: {offset_free: true}
criteria:
  steady_error_vx: {max: 0.005}   # issue target 0.01 m/s
  rmse_vx: {max: 0.01}            # issue target 0.02 m/s
