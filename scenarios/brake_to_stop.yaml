name: brake_to_stop
description: >
  Braking from 2 m/s to a stop along a reference ramp of -1.5 m/s^2 (TS-MHE + TS-MPC, paper noise). Below the
  model's envelope the PI law and then the brake take over; the run ends once the car has stood still for 1 s
  (stop_when), an outcome recorded in metrics.json, not an error.
tags: [manoeuvre, braking, low-speed, ts-mpc, ts-mhe]
duration: 10.0
seed: 6
plant:
  initial: {vx: 2.0}
noise: paper
reference:
  type: signals
  vx: {type: ramp, from: 2.0, to: 0.0, start: 1.0, end: 2.3333333333}
  omega: 0.0
estimator: {type: ts-mhe}
controller: {type: ts-mpc}
stop_when: {vx: {below: 0.001}, time_after: 2.0, hold: 1.0}
criteria:
  stop_time_s: {max: 3.8}             # measured 3.47 s: stopped at 2.47 s (the ramp ends at 2.33 s), held 1 s
  distance_m: {max: 3.45}             # measured 3.34 m: 2 m at 2 m/s, then 1.33 m along the ramp
  min_vx: {min: 0.0}                  # it never reverses
  rmse_vx: {max: 0.05, to: 2.5}       # tracking the ramp down
  # it stops straight (omega_ref 0): measured 8e-4 rad/s, 3e-4 m and 1e-5 rad
  max_abs_omega: {max: 0.01}
  max_abs_lateral_offset_m: {max: 0.01}
  final_lateral_offset_m: {max: 0.01}
  final_heading_error_rad: {max: 0.005}
  rate_violations: {max: 0}
  mpc_failures: {max: 0}
