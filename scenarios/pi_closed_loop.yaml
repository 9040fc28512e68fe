name: pi_closed_loop
description: >
  PI speed and yaw-rate control on measured vx and omega (paper noise): speed steps 1.0 -> 1.8 -> 1.2 m/s and a
  yaw-rate sine of 0.8 rad/s. A closed-loop baseline that needs no learned model.
tags: [closed-loop, pi]
duration: 20.0
seed: 4
evaluate_from: 1.0
plant:
  initial: {vx: 1.0}
noise: paper
reference:
  type: signals
  vx: {type: steps, times: [5.0, 12.0], values: [1.0, 1.8, 1.2]}
  omega: {type: sine, amplitude: 0.8, frequency: 0.15, start: 2.0}
estimator: {type: measured}
controller: {type: pi}
criteria:
  rmse_vx: {max: 0.12}
  rmse_omega: {max: 0.08}
  input_violations: {max: 0}
  rate_violations: {max: 0}
