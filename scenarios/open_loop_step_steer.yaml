name: open_loop_step_steer
description: >
  Open-loop step steer at 1 m/s: delta steps from 0 to 0.1 rad at t = 1 s (within the 0.05 rad/step rate bound),
  acceleration holds the speed against rolling resistance. Checks the plant's yaw-rate response.
tags: [open-loop, plant]
duration: 8.0
seed: 1
plant:
  initial: {vx: 1.0}
reference:
  type: signals
  delta: {type: step, initial: 0.0, final: 0.1, time: 1.0, rise_time: 0.1}
  a: 0.981   # balances the rolling resistance mu*g
controller: {type: open-loop}
criteria:
  input_violations: {max: 0}
  rate_violations: {max: 0}
  max_abs_omega: {min: 0.36, max: 0.44}   # neutral steer: v * delta / (lf + lr) = 0.4 rad/s
  max_abs_vy: {max: 0.12}
  min_vx: {min: 0.5}
