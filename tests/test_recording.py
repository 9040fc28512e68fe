"""Synthetic recordings: topic files at their own rates with jitter, ROS stamps, a gyro in deg/s, no vy,
standstill and a reversing part."""
from __future__ import annotations

import numpy as np

from testbench.recording import CMD, IMU, ODOM, write_recording


def load(path):
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return (data[:, 0] - 1_700_000_000) + data[:, 1] * 1e-9, data[:, 2:]


def test_a_recording_has_what_a_car_logs(tmp_path, barc_fmu):
    write_recording(tmp_path / "run1", duration=30.0, seed=4, fmu="BARC", truth=tmp_path / "truth.csv")
    assert sorted(p.name for p in (tmp_path / "run1").iterdir()) == ["cmd.csv", "imu.csv", "odom.csv"]
    headers = {n: (tmp_path / "run1" / f"{n}.csv").read_text().splitlines()[0] for n in ("cmd", "imu", "odom")}
    assert headers == {"cmd": "t_s,t_ns,steer,accel", "imu": "t_s,t_ns,yaw_rate", "odom": "t_s,t_ns,v_long"}
    for name, topic in (("cmd", CMD), ("imu", IMU), ("odom", ODOM)):
        t, _ = load(tmp_path / "run1" / f"{name}.csv")
        period = np.diff(t)
        assert abs(1 / np.median(period) - topic.rate) < 1
        assert 0.3 * topic.jitter < np.std(period) < 3 * topic.jitter  # jittered stamps
    t_imu, gyro = load(tmp_path / "run1" / "imu.csv")
    t_true, true = load(tmp_path / "truth.csv")
    moving = np.interp(t_imu, t_true, true[:, 0]) > 0.2
    forward = np.interp(t_imu, t_true, true[:, 2])
    turning = moving & (np.abs(forward) > 0.2)
    ratio = gyro[turning, 0] / np.degrees(forward[turning])
    assert abs(np.median(np.abs(ratio)) - 1) < 0.05  # deg/s (the sign turned while reversing)
    _, odom = load(tmp_path / "run1" / "odom.csv")
    assert (odom[:, 0] < -0.1).sum() > 20  # a reversing stretch
    assert (np.abs(true[:, 0]) < 1e-6).sum() > 30  # a standstill (the truth at rest, commands at 30 Hz)
