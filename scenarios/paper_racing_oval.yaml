extends: paper_racing.yaml
name: paper_racing_oval
description: The paper's experiment on the oval track (TS-MHE + TS-MPC, racing at the limits after 85 s).
tags: [paper, racing, ts-mpc, ts-mhe, oval]
group: paper_racing_oval
reference: {track: oval}
criteria:
  best_lap_s: {max: 4.96}       # within 3 % of the centre line's bound 13 m / 2.7 m/s = 4.81 s
