name: open_loop_speed_ramp
description: Straight-line speed ramp from 0.5 m/s with a = 1.45 m/s^2 for 3 s, then a = mu*g holds the speed; no lateral motion.
tags: [open-loop, plant]
duration: 8.0
seed: 3
plant:
  initial: {vx: 0.5}
reference:
  type: signals
  delta: 0.0
  a: {type: steps, times: [3.0], values: [1.45, 0.981]}
controller: {type: open-loop}
criteria:
  max_vx: {min: 1.88, max: 1.93}   # 0.5 + (1.45 - mu*g) * 3 s = 1.907 m/s
  rate_violations: {max: 0}
  max_abs_vy: {max: 1.0e-9}
  max_abs_omega: {max: 1.0e-9}
  input_violations: {max: 0}
