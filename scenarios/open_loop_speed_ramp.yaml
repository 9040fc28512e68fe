name: open_loop_speed_ramp
description: Straight-line speed ramp from 0.5 m/s with a = 1.5 m/s^2 for 3 s, then coasting; no lateral motion.
tags: [open-loop, plant]
duration: 8.0
seed: 3
plant:
  initial: {vx: 0.5}
reference:
  type: signals
  delta: 0.0
  a: {type: steps, times: [3.0], values: [1.5, 0.981]}
controller: {type: open-loop}
criteria:
  max_vx: {min: 2.0, max: 2.2}
  max_abs_vy: {max: 1.0e-9}
  max_abs_omega: {max: 1.0e-9}
  input_violations: {max: 0}
