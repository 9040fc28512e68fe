name: coast_down
description: >
  Coast-down from 2 m/s, open loop (a = 0, straight): rolling resistance alone decelerates the car at mu*g =
  0.981 m/s^2 until it stops (after 2.039 s and 2.039 m), then holds it; the run ends when vx has been below
  1e-3 m/s for 1 s.
tags: [manoeuvre, coast-down, low-speed, open-loop, plant]
duration: 6.0
seed: 2
noise: none
plant:
  initial: {vx: 2.0}
reference:
  type: signals
  delta: 0.0
  a: 0.0
controller: {type: open-loop}
stop_when: {vx: {below: 0.001}, hold: 1.0}
criteria:
  distance_m: {min: 2.035, max: 2.043}   # v0^2 / (2 mu g) = 2.0387 m
  stop_time_s: {min: 3.03, max: 3.10}    # 2.0387 s to the stop, then 1 s at rest
  min_vx: {min: 0.0}
  max_abs_omega: {max: 1.0e-9}           # straight: no steering, no yaw, no drift to the side
  max_abs_lateral_offset_m: {max: 1.0e-9}
