name: pi_closed_loop
description: >
  PI speed and yaw-rate control on measured vx and omega (paper noise): speed changes 1.0 -> 1.8 -> 1.2 m/s and a
  yaw-rate sine of 0.8 rad/s. A closed-loop baseline that needs no learned model.
tags: [closed-loop, pi]
group: pi_plant_swap
duration: 20.0
seed: 4
evaluate_from: 1.0
plant:
  initial: {vx: 1.0}
noise: paper
reference:
  type: signals
  vx:   # speed steps 1.0 -> 1.8 -> 1.2 m/s, each over 1 s
    type: sum
    of:
      - {type: step, initial: 1.0, final: 1.8, time: 5.0, rise_time: 1.0}
      - {type: step, initial: 0.0, final: -0.6, time: 12.0, rise_time: 1.0}
  omega: {type: sine, amplitude: 0.8, frequency: 0.15, start: 2.0}
estimator: {type: measured}
controller: {type: pi}
criteria:
  rmse_vx: {max: 0.12}
  rmse_omega: {max: 0.08}
  input_violations: {max: 0}
  rate_violations: {max: 0}
