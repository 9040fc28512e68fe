name: pi_racing_l_shape
description: >
  The racing planner on the L-shaped track with the PI baseline instead of the MPC: two cruise laps at 1 m/s,
  then the racing profile from t = 40 s. The planner's path-following keeps the car on the track.
tags: [closed-loop, pi, racing, track]
group: racing_l_shape
duration: 60.0
seed: 5
plant:
  initial: {vx: 0.5}
noise: paper
reference: {type: racing, track: l_shape, cruise_speed: 1.0, switch_time: 40.0}
estimator: {type: measured}
controller: {type: pi}
criteria:
  track_violations: {max: 0}
  max_abs_ey: {max: 0.2}
  best_lap_s: {max: 8.5}
  input_violations: {max: 0}
  rate_violations: {max: 0}
