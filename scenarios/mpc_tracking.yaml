name: mpc_tracking
description: >
  TS-MPC (with TS-MHE) tracking velocity references across the paper's range: speed 0.5 -> 1.5 -> 2.5 -> 1.0
  m/s, yaw-rate steps (0.3, 1.9 rad/s) and sines (1.0, 0.6 rad/s), within what the steering can do at each speed;
  paper noise.
tags: [ts-mpc, ts-mhe, tracking]
group: mpc_tracking
duration: 50.0
seed: 7
evaluate_from: 1.0
plant:
  initial: {vx: 0.5}
noise: paper
reference:
  type: signals
  vx:
    type: sum
    of:
      - 0.5
      - {type: step, final: 1.0, time: 5.0, rise_time: 3.0}
      - {type: step, final: 1.0, time: 20.0, rise_time: 4.0}
      - {type: step, final: -1.5, time: 36.0, rise_time: 4.0}
  omega:
    type: sum
    of:
      - {type: step, final: 0.3, time: 2.0, rise_time: 0.5}
      - {type: step, final: -0.3, time: 4.5, rise_time: 0.5}
      - {type: sine, amplitude: 1.0, frequency: 0.2, start: 10.0}
      - {type: sine, amplitude: -1.0, frequency: 0.2, start: 15.0}
      - {type: step, final: 1.9, time: 26.0, rise_time: 1.0}
      - {type: step, final: -1.9, time: 33.0, rise_time: 1.0}
      - {type: sine, amplitude: 0.6, frequency: 0.3, start: 42.0}
estimator: {type: ts-mhe}
controller: {type: ts-mpc}
criteria:
  rmse_vx: {max: 0.005}
  rmse_omega: {max: 0.005}
  input_violations: {max: 0}
  rate_violations: {max: 0}
  mpc_failures: {max: 0}
  ctrl_time_ms_median: {max: 1.0}
