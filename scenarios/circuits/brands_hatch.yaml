name: circuit_brands_hatch
description: >
  Brands Hatch (TUM racetrack database, LGPL-3.0; see README.md here) at 1/10 scale: 390 m of centre line with
  its varying widths left and right. The BARC FMU races two laps on the planned racing line from the start,
  TS-MHE estimating vy, TS-MPC bounded laterally by the local widths; lap and sector times by progress on the
  centre line.
tags: [racing, circuit, racing-line, ts-mpc, ts-mhe]
duration: 360.0
seed: 2020
plant:
  initial: {vx: 0.5}
noise: paper
reference:
  type: racing
  track: {file: BrandsHatch.csv, scale: 0.1}
  line: racing
  switch_time: 0.0
  smoothing_time: 0.2
  sectors: 3
  profile: {speed_margin: 0.98, yaw_margin: 0.95, accel_factor: 0.9}
estimator: {type: ts-mhe}
controller: {type: ts-mpc}
criteria:
  track_violations: {max: 0}    # judged against the file's own widths left and right
  input_violations: {max: 0}
  rate_violations: {max: 0}
  laps_completed: {min: 2}
  mpc_failures: {max: 0}
  mhe_failures: {max: 0}
