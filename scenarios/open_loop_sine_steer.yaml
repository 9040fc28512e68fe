name: open_loop_sine_steer
description: Open-loop sinusoidal steering (0.15 rad, 0.5 Hz) at about 1.5 m/s; the car must stay in the envelope.
tags: [open-loop, plant]
duration: 12.0
seed: 2
plant:
  initial: {vx: 1.5}
reference:
  type: signals
  delta: {type: sine, amplitude: 0.15, frequency: 0.5, start: 1.0}
  a: 1.0
controller: {type: open-loop}
criteria:
  input_violations: {max: 0}
  rate_violations: {max: 0}
  max_abs_omega: {min: 0.5, max: 1.96}
  max_abs_vy: {max: 0.12}
  max_vx: {max: 2.7}
