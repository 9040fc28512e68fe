name: paper_racing
description: >
  The paper's experiment: the BARC FMU on the L-shaped track for 120 s, the racing planner at 30 Hz (cruise at
  1 m/s, racing profile after 85 s), TS-MHE estimating vy from the noisy vx and omega, TS-MPC with the paper's
  tuning (Hp = 6, Q, R) on the learned TS model.
tags: [paper, racing, ts-mpc, ts-mhe]
group: paper_racing
duration: 120.0
seed: 2020
plant:
  initial: {vx: 0.5}
noise: paper
reference: {type: racing, track: l_shape, cruise_speed: 1.0, switch_time: 85.0}
estimator: {type: ts-mhe}
controller: {type: ts-mpc}
criteria:
  track_violations: {max: 0}
  input_violations: {max: 0}
  rate_violations: {max: 0}
  best_lap_s: {max: 8.0}
  rmse_vx_racing: {max: 0.05}
  rmse_omega_racing: {max: 0.1}
  rmse_vy_hat: {max: 0.01}
  mpc_failures: {max: 0}
  mhe_failures: {max: 0}
