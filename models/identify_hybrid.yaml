# Settings of `testbench identify` for a TS model learned with Jang's hybrid method (the paper's): the same data
# and structure as the shipped models/barc_ts.json (identify.yaml), trained as MATLAB's anfis does, with the
# consistency term. Use: testbench identify --settings models/identify_hybrid.yaml --out barc_ts_hybrid.json
# Field meanings: testbench.identify.settings.IdentifySettings and testbench.model.anfis.AnfisSettings.

seed: 1                  # excitation and noise seed (run k uses the random stream (seed, k))
trajectories: 300        # excitation runs on the plant FMU
steps: 450               # steps per run at 1/30 s (15 s)
split: [0.6, 0.2, 0.2]   # train / check / test fractions, split by run
noise_std: [0.001, 0.001, 0.0002]   # vx, vy, omega: the paper's std for vx and omega; vy takes vx's

# excitation: smooth random steering and a speed-keeping acceleration law
speed_range: [0.3, 2.7]  # random speed target [m/s], up to the envelope's top
speed_hold: [1.0, 4.0]   # hold time of each speed target [s]
speed_gain: 2.0          # P-law gain [1/s]
accel_dither: 2.0        # random acceleration dither amplitude [m/s^2]
steer_hold: [0.1, 1.0]   # hold time of each steering target (and dither value) [s]
steer_gain: [0.05, 1.0]  # per-step gain toward the steering target
steer_rate: [0.5, 1.0]   # steering rate limit, fraction of 0.05 rad/step
yaw_rate_limit: 2.0      # steering scaled to |delta| <= limit * (lf + lr) / vx [rad/s]

predict_change: true     # ANFIS learns x+ - x (exported as x+ = A x + B u + C)
horizon: 30              # open-loop evaluation horizon [steps]

anfis:
  mfs: 2                 # generalized-bell MFs per scheduling variable: 2^5 = 32 rules
  method: hybrid         # Jang's hybrid learning, as the paper trains ANFIS
  epochs: 300            # the hybrid method needs many more epochs than lm
  patience: 6            # early stopping on the check set
  ridge: 1.0e-7          # consequents pulled toward the global ARX fit
  consistency: 1.0e-5    # blended A(zeta), B(zeta) pulled toward the local linearization (for TS-MPC)
  consistency_samples: 4000
  premise_samples: 20000 # premises trained on a stride subsample; consequents on all training data

vertex_contraction: 0.999  # vertex systems contract under a common gain (the polytopic LMI is feasible)
vertex_Q: null           # weights of that gain's LMI design (null: the TS-MPC's default Q and R)
vertex_R: null

compare_methods: false   # also train the other method and report both
compare_epochs: 300
