name: car_circuit_norisring
description: >
  The passenger car on the Norisring at full scale (TUM racetrack database, LGPL-3.0: scenarios/circuits/): 2.3 km
  of centre line with its own widths left and right. Two racing laps on the minimum-time line (`line: min-time`;
  the racing line's curvature cap, set by the yaw rate at the top speed, is too tight for the hairpin) from a
  rolling start, TS-MHE + TS-MPC on the car's learned model (models/car_ts.json), the velocity profile and the line's
  curvature cap from the car's envelope (top speed 28 m/s, yaw rate 0.6 rad/s, acceleration -8 ... 3 m/s^2),
  lateral acceleration 0.8 g.
tags: [car, racing, circuit, racing-line, ts-mpc, ts-mhe]
duration: 240.0
step: 0.05
seed: 2020
model: car_ts
plant:
  fmu: Car
  initial: {vx: 10.0}
noise: {preset: none, vx: {std: 0.02}, omega: {std: 0.002}}
reference:
  type: racing
  track: {file: ../circuits/Norisring.csv, scale: 1.0}
  line: min-time
  cruise_speed: 10.0
  switch_time: 0.0
  smoothing_time: 0.2
  sectors: 3
  bound_margin: 0.5
  racing_line: {margin: 1.2, points: 2300}   # a point every metre (the curvature rule asks for 0.06 m: the hairpin's inner border)
  profile: {a_lat_max: 7.0, speed_margin: 0.98, yaw_margin: 0.9, accel_factor: 0.5}
estimator: {type: ts-mhe}
controller: {type: ts-mpc}
criteria:
  track_violations: {max: 0}    # judged against the file's own widths left and right
  input_violations: {max: 0}
  rate_violations: {max: 0}
  laps_completed: {min: 2}
  best_lap_s: {max: 110}        # measured 106.8 s and 104.1 s
  mpc_failures: {max: 0}
  mhe_failures: {max: 0}
