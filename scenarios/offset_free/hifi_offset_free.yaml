extends: hifi.yaml
name: mpc_hifi_offset_free
description: mpc_hifi.yaml with offset-free tracking (disturbances in the TS-MHE and the TS-MPC).
estimator: {disturbance: true}
controller: {offset_free: true}
criteria:
  steady_error_vx: {max: 0.005}   # issue target 0.01 m/s
  rmse_vx: {max: 0.01}            # issue target 0.02 m/s
