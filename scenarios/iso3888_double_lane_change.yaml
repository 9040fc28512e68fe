name: iso3888_double_lane_change
description: >
  ISO 3888-2 double lane change (obstacle avoidance) on the 1/10 scale course for the 0.2 m wide car at an
  entry speed of 1.5 m/s: TS-MHE + TS-MPC following the lane-centre path with the racing planner's
  path-following law. No cone may be hit and the body must stay inside the lanes.
tags: [manoeuvre, iso3888-2, lane-change, ts-mpc, ts-mhe]
duration: 6.0
seed: 8
plant:
  initial: {vx: 1.5}
noise: paper
reference: {type: iso3888-2, entry_speed: 1.5, car_width: 0.2, car_length: 0.4, scale: 0.1, line: centre}
estimator: {type: ts-mhe}
controller: {type: ts-mpc}
criteria:
  cones_hit: {max: 0}
  lane_violations: {max: 0}
  max_lateral_error: {max: 0.03}
  exit_speed: {min: 1.45}
  rate_violations: {max: 0}
  mpc_failures: {max: 0}
