name: launch_from_rest
description: >
  Launch from rest to 2 m/s on a straight (TS-MHE + TS-MPC, paper noise). The brake holds the car while the
  reference is 0; below the model's envelope (0.1 m/s) the PI law launches it and the kinematic estimate stands
  in for the MHE, then the MPC takes over. Step response of vx to the 0 -> 2 m/s reference step.
tags: [manoeuvre, launch, low-speed, ts-mpc, ts-mhe]
duration: 8.0
seed: 5
plant:
  initial: {vx: 0.0}
noise: paper
reference:
  type: signals
  vx: {type: step, initial: 0.0, final: 2.0, time: 1.0}
  omega: 0.0
estimator: {type: ts-mhe}
controller: {type: ts-mpc}
criteria:
  vx_rise_time_s: {max: 0.8}          # 10-90 % of the 2 m/s step; measured 0.55 s
  vx_overshoot_pct: {max: 2.0}        # measured 0.82 %
  vx_settling_time_s: {max: 1.5}      # within 2 % (0.04 m/s) of 2 m/s; measured 0.95 s
  rmse_vx: {max: 0.005, from: 4.0}    # after the launch; measured 3e-4 m/s
  max_vx: {max: 2.05}
  # it launches straight (omega_ref 0): measured 0.014 rad/s, 0.040 m and 0.0033 rad (the TS model's small
  # lateral-longitudinal coupling); the MPC that steered to buy speed gave 0.60 rad/s, 1.32 m and 0.10 rad
  max_abs_omega: {max: 0.03}
  max_abs_lateral_offset_m: {max: 0.1}
  final_lateral_offset_m: {max: 0.1}
  final_heading_error_rad: {max: 0.01}
  input_violations: {max: 0}
  rate_violations: {max: 0}
  mpc_failures: {max: 0}
  mhe_failures: {max: 0}
