# The bench mapping of BARC_HiFi: bench name -> FMU variable name (see the README of testbench, "Plant FMUs").
# A scenario with `plant: {fmu: BARC_HiFi}` gets it; its own `plant.mapping` entries override these, and
# `plant.parameters` / `plant.initial` may use the FMU's names (e.g. parameters: {tau_steer: 0.08}).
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
