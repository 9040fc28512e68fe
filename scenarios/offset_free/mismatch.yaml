extends: base.yaml
name: mpc_mismatch
description: >
  mpc_tracking's references with the plant's rolling resistance mu (deceleration mu g) in [0.05, 0.2] and its
  mass m 20 % below or above the model's (mu 0.1, m 1.98 kg): without offset-free tracking the TS-MPC holds a
  steady speed offset of up to 0.2 m/s.
sweep:
  grid:
    plant.parameters.mu: [0.05, 0.1, 0.2]
    plant.parameters.m: [1.584, 1.98, 2.376]
