extends: base.yaml
name: mpc_hifi
description: >
  mpc_tracking's references on the higher-fidelity plant BARC_HiFi (steering servo and motor lag, load transfer,
  friction ellipse) with the TS model learned on BARC, without offset-free tracking.
plant: {fmu: BARC_HiFi}
