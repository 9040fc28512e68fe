# The bench mapping of Car: bench name -> FMU variable name (see the README of testbench, "Plant FMUs").
# A scenario with `plant: {fmu: Car}` gets it; its own `plant.mapping` entries override these, and
# `plant.parameters` / `plant.initial` may use the FMU's names (e.g. parameters: {tyre_mu: 0.6}).
delta: steer_angle
a: accel_demand
vx: u_long
vy: v_lat
omega: r_yaw
X: x_pos
Y: y_pos
psi: yaw_angle
vx0: u_long_0
vy0: v_lat_0
omega0: r_yaw_0
X0: x_pos_0
Y0: y_pos_0
psi0: yaw_angle_0
