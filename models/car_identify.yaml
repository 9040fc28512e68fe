# Settings of `testbench identify` for the shipped passenger-car model models/car_ts.json:
#   testbench identify --plant scenarios/car/open_loop_step_steer.yaml --settings models/car_identify.yaml \
#       --out models/car_ts.json
# The plant, its envelope (`vehicle:`) and the step (0.05 s) come from that scenario; the excitation scales to the
# envelope. Every other key takes the defaults of models/identify.yaml (BARC's; field meanings:
# testbench.identify.settings.IdentifySettings).
seed: 1
trajectories: 120        # excitation runs on the car FMU
steps: 400               # steps per run at 0.05 s (20 s)
steer_hold: [0.1, 2.0]   # hold time of each steering target [s]: up to 2 s (BARC's 1 s), so slow steering is
                         # in the data too (retrain against the 1 s model: independent-data vy one-step error
                         # 6.6 -> 4.5 %, worst 30-step gain over ARX 21 -> 52)
