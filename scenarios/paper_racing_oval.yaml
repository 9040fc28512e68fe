extends: paper_racing.yaml
name: paper_racing_oval
description: The paper's experiment on the oval track (TS-MHE + TS-MPC, racing after 85 s).
tags: [paper, racing, ts-mpc, ts-mhe, oval]
group: paper_racing_oval
reference: {type: racing, track: oval, cruise_speed: 1.0, switch_time: 85.0}
criteria:
  best_lap_s: {max: 5.8}
