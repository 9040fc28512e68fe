# Shared set-up of the offset-free comparison: the references of mpc_tracking.yaml (speed 0.5 -> 1.5 -> 2.5 -> 1.0
# m/s, yaw-rate steps and sines) tracked by TS-MHE + TS-MPC on a plant that is not the model's.
extends: ../mpc_tracking.yaml
abstract: true
group: offset_free
tags: [ts-mpc, ts-mhe, tracking, mismatch]
criteria:
  rmse_vx: null
  rmse_omega: null
  ctrl_time_ms_median: null
