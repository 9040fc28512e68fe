name: replay_hifi
description: >
  Plant validation: the first 25 s of recording run1 (logged from BARC_HiFi) played open loop through BARC_HiFi.
  The log's delta and a drive the plant, its vx and omega are vx_ref and omega_ref: rmse_vx and rmse_omega
  measure the plant against the recording (the odometry's noise is 0.01 m/s).
tags: [replay, plant, logs]
group: replay_run1
duration: 25.0
seed: 1
noise: none
plant:
  fmu: BARC_HiFi
reference:
  type: replay
  log: [run1/cmd.csv.gz, run1/imu.csv.gz, run1/odom.csv.gz]
  time: [t_s, t_ns]
  signals: {delta: cmd.steer, a: cmd.accel, vx: odom.v_long, vy: null, omega: imu.yaw_rate}
  scale: {omega: 0.0174533}
controller: {type: open-loop}
criteria:
  rmse_vx: {max: 0.03}
  fit_vx_pct: {min: 95}
