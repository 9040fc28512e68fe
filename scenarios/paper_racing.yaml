name: paper_racing
description: >
  The paper's experiment: the BARC FMU on the L-shaped track for 120 s, the racing planner at 30 Hz (cruise at
  1 m/s, racing at the car's limits after 85 s on the centre line), TS-MHE estimating vy from the noisy vx and
  omega, TS-MPC with the paper's tuning (Hp = 6, Q, R) on the learned TS model in the paper's quasi-LPV form
  (blended matrices), with the lateral error bound from the planner.
tags: [paper, racing, ts-mpc, ts-mhe]
group: paper_racing
duration: 120.0
seed: 2020
plant:
  initial: {vx: 0.5}
noise: paper
reference:
  type: racing
  track: l_shape
  cruise_speed: 1.0
  switch_time: 85.0
  smoothing_time: 0.2
  # racing at the limits: 0.98 of the 2.7 m/s envelope, 0.95 of its 1.96 rad/s yaw rate, 0.9 of the
  # acceleration and braking the input bounds allow
  profile: {speed_margin: 0.98, yaw_margin: 0.95, accel_factor: 0.9}
estimator: {type: ts-mhe}
controller: {type: ts-mpc}
criteria:
  track_violations: {max: 0}
  input_violations: {max: 0}
  rate_violations: {max: 0}
  best_lap_s: {max: 7.33}       # within 3 % of the centre line's bound 19.23 m / 2.7 m/s = 7.12 s
  max_vx: {max: 2.7}
  rmse_vx_racing: {max: 0.015}
  rmse_omega_racing: {max: 0.1}
  rmse_vy_hat: {max: 0.003}     # 6.5e-4 with the shipped model, 2.3e-3 with the hybrid one (identify_hybrid.yaml)
  mpc_failures: {max: 0}
  mhe_failures: {max: 0}
