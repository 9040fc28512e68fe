name: car_open_loop_step_steer
description: >
  The passenger car (plant FMU `Car`) at 15 m/s: a 0.02 rad step steer at t = 1 s, the acceleration holding the
  speed against rolling resistance and drag. Checks the car's yaw-rate response; its `vehicle:` section is the
  car's envelope, the one `testbench identify --plant` learns the shipped car model (models/car_ts.json) in.
tags: [open-loop, plant, car]
duration: 6.0
step: 0.05
seed: 1
plant:
  fmu: Car
  initial: {vx: 15.0}
vehicle:
  speed: [8.0, 28.0]      # m/s: 29-100 km/h
  lateral_speed: 1.0      # m/s
  yaw_rate: 0.6           # rad/s
  steer_rate: 0.8         # rad/s at the road wheels (a steering wheel at about 700 deg/s, ratio 15)
  accel_rate: 10.0        # m/s^3
  width: 1.8
  length: 4.6
  # steering +-0.5 rad and acceleration -8 ... 3 m/s^2: the limits the FMU declares on its inputs
reference:
  type: signals
  delta: {type: step, initial: 0.0, final: 0.02, time: 1.0, rise_time: 0.1}
  a: 0.181   # c_rr g + air_density cda v^2 / (2 m) at 15 m/s
controller: {type: open-loop}
criteria:
  input_violations: {max: 0}
  rate_violations: {max: 0}
  max_abs_omega: {min: 0.09, max: 0.115}   # v delta / (l + K v^2): 0.3 / (2.7 + K 225), slightly understeering
  max_abs_vy: {max: 0.1}
  min_vx: {min: 14.0}
