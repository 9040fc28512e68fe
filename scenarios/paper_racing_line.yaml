extends: paper_racing.yaml
name: paper_racing_line
description: >
  The paper's experiment with the planner on a racing line: minimum curvature and length inside the track
  (0.12 m from the borders), with the velocity profile at the car's limits along it; TS-MHE + TS-MPC as in
  paper_racing.
tags: [paper, racing, racing-line, ts-mpc, ts-mhe]
reference: {line: racing}
criteria:
  best_lap_s: {max: 6.8}        # the learning MPC of the public BARC code reaches 6.8 s here, up to 3.4 m/s
  max_abs_ey: {max: 0.33}       # the line goes to 0.28 m from the centre; the MPC bounds |e_y| at 0.35 m
  rmse_vx_racing: {max: 0.02}
  rmse_omega_racing: {max: 0.04}
