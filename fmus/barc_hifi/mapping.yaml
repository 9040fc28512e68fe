# The BARC_HiFi plant for a scenario: bench names -> FMU variable names (testbench/plant/fmu.py convention).
# Use it as a base scenario:   extends: <relative path to>/fmus/barc_hifi/mapping.yaml
# (`plant.mapping` merges, so a scenario may still set plant.initial and plant.parameters by FMU name, e.g.
# parameters: {tau_steer: 0.08, h_cg: 0.06}). The FMU path is relative to this file: build it first with
#   python -c "from testbench.plant.fmu import ensure_built; ensure_built('fmus/barc_hifi')"
abstract: true
plant:
  fmu: ../BARC_HiFi.fmu
  mapping:
    delta: steering_cmd
    a: accel_cmd
    vx: v_long
    vy: v_lat
    omega: yaw_rate
    X: pos_x
    Y: pos_y
    psi: heading
    vx0: v_long_0
    vy0: v_lat_0
    omega0: yaw_rate_0
    X0: pos_x_0
    Y0: pos_y_0
    psi0: heading_0
