name: car_launch_from_rest
description: >
  The passenger car launched from rest to 15 m/s on a straight (TS-MHE + TS-MPC on models/car_ts.json): below the
  model's envelope (8 m/s) the PI law drives and the kinematic estimate stands in for the MHE (the low-speed
  hand-over, with the car's wheelbase and holding brake), then the MPC takes over. It must launch straight and
  follow the 2.5 m/s^2 ramp inside the car's 3 m/s^2 and 10 m/s^3.
tags: [car, launch, low-speed, ts-mpc, ts-mhe]
duration: 14.0
step: 0.05
seed: 5
model: car_ts
plant:
  fmu: Car
  initial: {vx: 0.0}
noise: {preset: none, vx: {std: 0.02}, omega: {std: 0.002}}
reference:
  type: signals
  vx: {type: step, initial: 0.0, final: 15.0, time: 1.0, rise_time: 6.0}
  omega: 0.0
estimator: {type: ts-mhe}
controller: {type: ts-mpc}
criteria:
  rmse_vx: {max: 0.05, from: 9.0}        # after the ramp (over the whole run the brake's release and the launch
                                         # lag the ramp: 0.23 m/s)
  max_vx: {max: 15.3}
  ctrl_low_speed_steps: {min: 20}        # the PI law launched it
  max_abs_omega: {max: 0.02}
  max_abs_lateral_offset_m: {max: 0.3}
  final_heading_error_rad: {max: 0.01}
  input_violations: {max: 0}
  rate_violations: {max: 0}
  mpc_failures: {max: 0}
