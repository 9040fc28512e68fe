name: car_speed_yaw_tracking
description: >
  The passenger car with its learned TS model (models/car_ts.json, `testbench identify --plant` on
  open_loop_step_steer.yaml): TS-MHE + TS-MPC tracking speed steps from 10 to 25 m/s and back with yaw-rate
  steps and a sine, at the car's 0.05 s step, inside its own input limits and rates (the model's envelope: no
  `vehicle:` section needed). The weights are the paper's normalised by the car's envelope (no hand tuning).
  Wheel-speed noise 0.02 m/s and gyro noise 0.002 rad/s (std).
tags: [car, ts-mpc, ts-mhe, tracking]
duration: 40.0
step: 0.05
seed: 4
model: car_ts
plant:
  fmu: Car
  initial: {vx: 10.0}
noise: {preset: none, vx: {std: 0.02}, omega: {std: 0.002}}
reference:
  type: signals
  vx: {type: sum, of: [10.0, {type: step, final: 15.0, time: 2.0, rise_time: 8.0},
                       {type: step, final: -10.0, time: 20.0, rise_time: 6.0},
                       {type: step, final: 8.0, time: 30.0, rise_time: 4.0}]}
  omega: {type: sum, of: [{type: step, final: 0.15, time: 4.0, rise_time: 1.0},
                          {type: step, final: -0.3, time: 12.0, rise_time: 2.0},
                          {type: sine, amplitude: 0.1, frequency: 0.2, start: 16.0},
                          {type: step, final: 0.15, time: 26.0, rise_time: 1.0}]}
estimator: {type: ts-mhe}
controller: {type: ts-mpc}
criteria:
  rmse_vx: {max: 0.3}
  rmse_omega: {max: 0.02}
  rmse_vy_hat: {max: 0.05}
  min_vx: {min: 9.5}
  max_vx: {min: 24.5, max: 25.5}
  input_violations: {max: 0}
  rate_violations: {max: 0}
  mpc_failures: {max: 0}
  mhe_failures: {max: 0}
