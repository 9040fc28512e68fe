# Shared manoeuvre of the estimation scenarios: PI control on the measurements through speed changes and
# yaw-rate sines and steps that excite the lateral velocity (|vy| up to about 0.1 m/s, inside the envelope).
abstract: true
description: Estimation of the unmeasured vy
tags: [estimation]
group: estimation
duration: 40.0
seed: 6
evaluate_from: 1.0
plant:
  initial: {vx: 1.0}
noise: paper
reference:
  type: signals
  vx:
    type: sum
    of:
      - {type: step, initial: 1.0, final: 2.0, time: 5.0, rise_time: 3.0}
      - {type: step, initial: 0.0, final: -0.8, time: 25.0, rise_time: 2.0}
  omega:
    type: sum
    of:
      - {type: sine, amplitude: 0.7, frequency: 0.25, start: 2.0}
      - {type: step, initial: 0.0, final: 0.3, time: 30.0, rise_time: 0.5}
controller: {type: pi}
criteria:
  input_violations: {max: 0}
  rate_violations: {max: 0}
  max_abs_vy: {max: 0.12}   # the manoeuvre stays inside the envelope the model was learned on
