# The default settings of `testbench identify --plant SCENARIO` (a plant of your own; without --plant the default
# is models/identify.yaml, BARC's). The shipped passenger-car model models/car_ts.json is made with them:
#   testbench identify --plant scenarios/car/open_loop_step_steer.yaml --out models/car_ts.json
# The plant, its envelope (`vehicle:`) and the step come from the scenario; the excitation scales to the envelope.
# Every other key takes the defaults of models/identify.yaml (field meanings:
# testbench.identify.settings.IdentifySettings).
seed: 1
trajectories: 120        # excitation runs on the plant
steps: 400               # steps per run (20 s at a 0.05 s step)
steer_hold: [0.1, 2.0]   # hold time of each steering target [s]: up to 2 s (BARC's 1 s), so slow steering is
                         # in the data too
anfis:
  mfs: [3, 2, 2, 2, 2]   # MFs per scheduling variable [vx, vy, omega, delta, a]: three on the speed (a car's wide
                         # speed range: the tyres' response changes along it; 48 rules). Three on the steering too
                         # predict better still, but then no common Lyapunov function exists for the terminal
                         # designs. What each change gained on independent data: README, "Two cars"
