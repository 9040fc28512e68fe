name: car_iso3888_double_lane_change
description: >
  ISO 3888-2 double lane change at full scale for the passenger car (1.8 m wide, 4.6 m long: the course and the
  body from the model's envelope) at 50 km/h: TS-MHE + TS-MPC following the path of least peak curvature on which
  the body clears every lane edge by 0.11 m (`line: min-curvature` and its `lane_margin`, the defaults). No cone may be hit and the body
  must stay inside the lanes, inside the car's own limits and rates.
tags: [car, manoeuvre, iso3888-2, lane-change, ts-mpc, ts-mhe]
duration: 6.0
step: 0.05
seed: 8
model: car_ts
plant:
  fmu: Car
  initial: {vx: 13.89}
noise: {preset: none, vx: {std: 0.02}, omega: {std: 0.002}}
reference: {type: iso3888-2, entry_speed: 13.89}
estimator: {type: ts-mhe}
controller: {type: ts-mpc}
criteria:
  cones_hit: {max: 0}
  lane_violations: {max: 0}
  max_lateral_error: {max: 0.15}
  exit_speed: {min: 13.7}
  rate_violations: {max: 0}
  input_violations: {max: 0}
  mpc_failures: {max: 0}
