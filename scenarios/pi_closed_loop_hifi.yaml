name: pi_closed_loop_hifi
description: >
  The PI closed-loop case of pi_closed_loop.yaml against the higher-fidelity plant BARC_HiFi (steering servo and
  motor lag, load transfer, friction ellipse), through the plant mapping: same controller, other plant.
tags: [closed-loop, pi, plant-swap]
group: pi_plant_swap
duration: 20.0
seed: 4
evaluate_from: 1.0
plant:
  fmu: BARC_HiFi   # the bench's second plant; its mapping to the bench's names comes with it
  initial: {vx: 1.0}
noise: paper
reference:
  type: signals
  vx:
    type: sum
    of:
      - {type: step, initial: 1.0, final: 1.8, time: 5.0, rise_time: 1.0}
      - {type: step, initial: 0.0, final: -0.6, time: 12.0, rise_time: 1.0}
  omega: {type: sine, amplitude: 0.8, frequency: 0.15, start: 2.0}
estimator: {type: measured}
controller: {type: pi}
criteria:
  rmse_vx: {max: 0.12}
  rmse_omega: {max: 0.1}
  input_violations: {max: 0}
  rate_violations: {max: 0}
