# Identification settings: the TS model learned from the recordings run1 ... run6 (testbench identify --settings
# scenarios/logs/identify.yml). .yml, not .yaml: `testbench run scenarios/` takes every *.yaml as a scenario.
# The recordings: python -m testbench.recording scenarios/logs --gzip (BARC_HiFi, topics at their own rates).
data:
  logs: [run1, run2, run3, run4, run5, run6]   # train run1-run4, check run5, test run6 (held out by recording)
  time: [t_s, t_ns]                             # ROS-style stamps: seconds + nanoseconds
  signals: {delta: cmd.steer, a: cmd.accel, vx: odom.v_long, vy: null, omega: imu.yaw_rate}
  scale: {omega: 0.0174533}                     # the gyro logs deg/s
# 7 000 training samples, not the 135 000 of the shipped model: a stronger pull toward the global fit and toward
# the local linearization than models/identify.yaml (1e-7, 1e-5) keeps the 32 rules determined and consistent
anfis: {ridge: 1.0e-4, consistency: 1.0e-4}
