name: replay_barc
description: >
  Plant validation against the wrong plant: recording run1 (logged from BARC_HiFi) played through BARC, which
  lacks the servo and motor lags, the load transfer and the friction ellipse: rmse_vx and fit_vx_pct show it.
tags: [replay, plant, logs]
group: replay_run1
duration: 25.0
seed: 1
noise: none
plant:
  fmu: BARC
reference:
  type: replay
  log: [run1/cmd.csv.gz, run1/imu.csv.gz, run1/odom.csv.gz]
  time: [t_s, t_ns]
  signals: {delta: cmd.steer, a: cmd.accel, vx: odom.v_long, vy: null, omega: imu.yaw_rate}
  scale: {omega: 0.0174533}
controller: {type: open-loop}
criteria:
  rmse_vx: {min: 0.03}   # the mismatch must show
