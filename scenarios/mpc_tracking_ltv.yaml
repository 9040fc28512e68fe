extends: mpc_tracking.yaml
name: mpc_tracking_ltv
description: The references of mpc_tracking.yaml tracked by the LTV-MPC on the linearized physics (the comparator).
tags: [ltv-mpc, ts-mhe, tracking]
controller: {type: ltv-mpc}
criteria:
  ctrl_time_ms_median: null
