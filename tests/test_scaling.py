"""Defaults that scale with the vehicle: the paper's BARC tuning normalised by another car's envelope (MPC, MHE,
EKF weights and noise; path-following gains; the ISO 3888-2 course and body), exactly BARC's for BARC."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from testbench.blocks import BlockContext
from testbench.controller.mpc import (
    PAPER_Q,
    PAPER_R,
    stage_weights,
    ts_mpc,
)
from testbench.envelope import STEP
from testbench.errors import InputError
from testbench.estimator.kalman import KalmanEstimator
from testbench.estimator.mhe import PAPER_P0, TSMHE, MHESettings
from testbench.estimator.mhe import PAPER_Q as MHE_Q
from testbench.estimator.mhe import PAPER_R as MHE_R
from testbench.model.physics import PhysicsModel
from testbench.model.tsmodel import TSModel
from testbench.plant.barc import BarcParameters
from testbench.reference.following import FollowingSettings, steer_per_curvature
from testbench.reference.iso3888 import (
    Course,
    IsoLaneChange,
    IsoSettings,
    body_path,
    cone_hits,
)
from testbench.run import run_scenario
from testbench.vehicle import BARC, Vehicle

CAR = Vehicle(speed=(8.0, 28.0), lateral_speed=1.0, yaw_rate=0.6, steer=0.5, steer_rate=0.8, accel=(-8.0, 3.0),
              accel_rate=10.0, width=1.8, length=4.6)


def test_barc_gets_the_paper_tuning_bit_for_bit():
    assert stage_weights(None, None, BARC, STEP) == (PAPER_Q, PAPER_R)
    q, r = TSMHE.weights(PhysicsModel(), MHESettings(), BARC)
    assert tuple(q) == MHE_Q and tuple(r) == MHE_R
    assert BARC.state_scaled(PAPER_P0, 2) == PAPER_P0
    assert FollowingSettings().gains(BARC) == (1.0, 2.0)
    assert IsoSettings().body(BARC) == (0.2, 0.4, 0.1, 0.01)


def test_another_car_gets_the_tuning_per_fraction_of_its_ranges():
    """An error of the same fraction of the envelope's range costs the same: w (range_barc / range_car)^2."""
    q, r = stage_weights(None, None, CAR, 0.05)
    barc_range = np.array([BARC.speed[1] - BARC.speed[0], BARC.lateral_speed, BARC.yaw_rate])
    car_range = np.array([20.0, 1.0, 0.6])
    np.testing.assert_allclose(q, np.array(PAPER_Q) * (barc_range / car_range) ** 2, rtol=1e-14)
    barc_du = np.array([0.05, 0.5])  # BARC's rate limits per 1/30 s step
    car_du = np.array([0.8 * 0.05, 10.0 * 0.05])
    np.testing.assert_allclose(r, np.array(PAPER_R) * (barc_du / car_du) ** 2, rtol=1e-12)
    # the cost of a 5 % speed error relative to a 5 % yaw-rate error is the same for both cars
    for vehicle, (qq, _) in ((BARC, (PAPER_Q, PAPER_R)), (CAR, (q, r))):
        span = vehicle.state_range()
        ratio = qq[0] * (0.05 * span[0]) ** 2 / (qq[2] * (0.05 * span[2]) ** 2)
        assert ratio == pytest.approx(PAPER_Q[0] * 2.6**2 / (PAPER_Q[2] * 1.96**2), rel=1e-12)
    # a setting that is given is used as it is
    assert stage_weights((1.0, 2.0, 3.0), None, CAR, 0.05)[0] == (1.0, 2.0, 3.0)


def test_the_blocks_take_the_scaled_defaults_from_the_run_s_vehicle():
    context = BlockContext(vehicle=CAR, step=0.05, _model=PhysicsModel(step=0.05))
    mpc = ts_mpc({}, context)
    assert mpc.Q == stage_weights(None, None, CAR, 0.05)[0]
    mhe = TSMHE(PhysicsModel(step=0.05), MHESettings(), CAR)
    np.testing.assert_allclose(np.diag(mhe._w0), 1.0 / (np.array(PAPER_P0) * (CAR.state_range() / BARC.state_range()) ** 2))
    ekf = KalmanEstimator(PhysicsModel(step=0.05), vehicle=CAR)
    np.testing.assert_allclose(np.sqrt(np.diag(ekf._q)), np.array([1e-3, 1e-3, 3e-3]) * CAR.state_range() / BARC.state_range())


def test_path_following_gains_scale_with_the_car_s_length():
    k_ey, k_epsi = FollowingSettings().gains(CAR)
    assert k_ey == pytest.approx(1.0 / 11.5**2) and k_epsi == pytest.approx(2.0 / 11.5)
    assert k_epsi / (2.0 * math.sqrt(k_ey)) == pytest.approx(1.0)  # still critically damped
    assert FollowingSettings(k_ey=0.5).gains(CAR)[0] == 0.5


def test_steering_per_curvature_of_barc_is_its_single_track_understeer_line():
    """delta / kappa = L + K v^2 with K = m (lr - lf) / (C L) for equal front and rear stiffness C (the linear
    single-track model), against the fit to the physics model's steady states."""
    p = BarcParameters()
    length, stiffness = p.lf + p.lr, p.b * p.c * p.d
    for v in (1.0, 2.0):
        expected = length + p.m * (p.lr - p.lf) / (stiffness * length) * v * v
        assert steer_per_curvature(BARC, None, v) == pytest.approx(expected, rel=0.03)
    assert steer_per_curvature(CAR, None, 20.0) == pytest.approx(0.6 * 4.6)  # no model: kinematic, 0.6 x length


def test_the_iso_course_is_full_size_for_a_full_size_car_and_the_path_clears_every_cone():
    cfg = IsoSettings(entry_speed=19.44)
    body = cfg.body(CAR)
    assert body == (1.8, 4.6, 1.0, 0.1)
    course = Course.of(cfg, body)
    np.testing.assert_allclose(np.diff(course.gates), [12, 13.5, 11, 12.5, 12])
    end = course.gates[5] + 10.0
    lateral = np.array(body_path(course, body, 0.05, end))
    cones = course.cones(1.0)
    # driven exactly, with its own heading, the body touches no cone
    psi = np.arctan2(np.gradient(lateral[:, 1]), np.gradient(lateral[:, 0]))
    assert not cone_hits({"X": lateral[:, 0], "Y": lateral[:, 1], "psi": psi}, cones, 4.6, 1.8).any()
    centre = IsoLaneChange(IsoSettings(entry_speed=19.44, line="centre"), 0.05, CAR).path
    # and it needs far less curvature than the lane-centre path (the lateral acceleration the manoeuvre needs)
    kappa = np.abs(np.diff(lateral[:, 1], 2)) / np.diff(lateral[:, 0])[0] ** 2
    assert kappa.max() < 0.025 < np.abs(np.diff(centre.psi) / np.diff(centre.s)).max()
    # the iso3888-2 reference follows it: its path passes through the program's points
    # (the curvature changing at most 0.8 times as fast as the steering rate can make it, kinematic without a model)
    followed = IsoLaneChange(cfg, 0.05, CAR).path
    room = 1.1 * 1.8 + 0.25 - 1.8  # the entry lane, the narrowest: half of it on each side is the default margin
    rated = np.array(body_path(course, body, room / 4, end, 0.8 * CAR.steer_rate / (0.6 * 4.6 * 19.44)))
    np.testing.assert_allclose(np.interp(rated[:, 0], followed.points[:, 0], followed.points[:, 1]), rated[:, 1],
                               atol=1e-4)
    rate = np.abs(np.diff(np.diff(rated[:, 1], 2))) / np.diff(rated[:, 0])[0] ** 3
    assert rate.max() <= 0.8 * CAR.steer_rate / (0.6 * 4.6 * 19.44) * (1 + 1e-6) < np.abs(np.diff(np.diff(
        lateral[:, 1], 2))).max() / np.diff(lateral[:, 0])[0] ** 3


def test_a_body_that_cannot_pass_is_refused_at_lane_margin(tmp_path):
    scenario = tmp_path / "iso.yaml"
    scenario.write_text("duration: 1.0\nreference: {type: iso3888-2, entry_speed: 1.5, lane_margin: 2.0}\n"
                        "controller: {type: pi}\n")
    with pytest.raises(InputError, match="does not fit through the lanes") as err:
        run_scenario(scenario)
    assert err.value.key == "reference.lane_margin"


ROOT = Path(__file__).resolve().parents[1]


def test_the_shipped_car_model_is_what_identify_plant_learns(tmp_path):
    """`testbench identify --plant` with its default settings (models/plant_identify.yaml) gives the shipped car
    model: the same envelope, step and plant in its provenance, consequents equal to round-off, three MFs on the
    speed, the terminal designs, and the accuracy the README states."""
    out = tmp_path / "car_ts.json"
    proc = subprocess.run([sys.executable, "-m", "testbench", "identify", "--plant",  # the default --plant settings
                           str(ROOT / "scenarios/car/open_loop_step_steer.yaml"), "--out", str(out), "--report",
                           str(tmp_path / "r")], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    new, shipped = json.loads(out.read_text()), json.loads((ROOT / "models/car_ts.json").read_text())
    for key in ("vehicle", "step", "plant"):
        assert new["provenance"][key] == shipped["provenance"][key]
    assert Vehicle.from_mapping(shipped["provenance"]["vehicle"]).speed == (8.0, 28.0)
    a, b = TSModel.load(out), TSModel.load(ROOT / "models/car_ts.json")
    zeta = np.array([[15.0, 0.1, 0.2, 0.05, 0.5], [25.0, -0.3, -0.4, -0.1, -2.0]])
    np.testing.assert_allclose(a.matrices(zeta)[0], b.matrices(zeta)[0], atol=1e-6)
    assert shipped["counts"] == new["counts"] == [3, 2, 2, 2, 2]
    assert set(shipped["terminal"]["blend"]) == {"sampled", "vertices"} and list(shipped["terminal"]["taylor"]) == ["sampled"]
    accuracy = shipped["provenance"]["accuracy"]["one_step_pct"]["ts"]
    assert accuracy["vx"] < 2 and accuracy["vy"] < 4 and accuracy["omega"] < 4


def test_the_shipped_car_scenarios_pass_with_the_scaled_defaults(tmp_path):
    """TS-MHE + TS-MPC on the car with no weight given: tracking 10-25 m/s and ISO 3888-2 at 50 km/h."""
    track = run_scenario(ROOT / "scenarios/car/speed_yaw_tracking.yaml", out_dir=tmp_path / "t")
    m = track.metrics
    assert track.status == "passed" and m["rmse_vx"] < 0.05 and m["rmse_omega"] < 0.005 and m["rmse_vy_hat"] < 0.02
    assert m["max_vx"] > 24.5 and m["min_vx"] < 10.5
    iso = run_scenario(ROOT / "scenarios/car/iso3888_double_lane_change.yaml", out_dir=tmp_path / "i")
    assert iso.status == "passed" and iso.metrics["cones_hit"] == 0 and iso.metrics["lane_violations"] == 0
    launch = run_scenario(ROOT / "scenarios/car/launch_from_rest.yaml", out_dir=tmp_path / "l")
    assert launch.status == "passed" and launch.metrics["ctrl_low_speed_steps"] >= 20
    assert launch.metrics["rmse_vx"] < 0.4  # the holding brake is released in a fraction of a second
    # the run used the car's envelope from the model (no vehicle: section) and the full-size course
    meta = json.loads((tmp_path / "i" / "car_iso3888_double_lane_change" / "metrics.json").read_text())
    assert meta["provenance"]["settings"]["vehicle"]["length"] == 4.6


def test_the_pi_law_s_steering_feed_forward_takes_the_car_s_size():
    """delta_ff = wheelbase omega_ref / vx with BARC's 0.25 m, in proportion to another car's length."""
    from testbench.controller.pi import PIController, PISettings

    for vehicle, wheelbase in ((BARC, 0.25), (CAR, 0.25 * 11.5)):
        pi = PIController(PISettings(kp_yaw=0.0, ki_yaw=0.0), step=0.05, vehicle=vehicle)
        pi.reset(0, np.array([10.0, 0.0, 0.0]), np.array([wheelbase * 0.1 / 10.0, 0.0]))
        u = pi.make_step(np.array([10.0, 0.0, 0.0]), np.array([[10.0, 0.1]]))
        assert u[0] == pytest.approx(wheelbase * 0.1 / 10.0)


def test_the_car_races_a_full_size_circuit(tmp_path):
    """Norisring at full scale: the minimum-time line, the profile from the car's envelope, two laps inside the
    file's own widths (the planner's and the lap count's projections keep up at 1.4 m per step)."""
    result = run_scenario(ROOT / "scenarios/car/norisring.yaml", out_dir=tmp_path)
    m = result.metrics
    assert result.status == "passed", (m["track_violations"], m["laps_completed"], result.error)
    assert m["laps_completed"] >= 2 and m["track_violations"] == 0 and m["max_vx"] > 25.0


def test_the_sideslip_is_barc_s_for_barc_s_body_and_the_learned_model_s_for_another_car():
    from dataclasses import replace

    from testbench.reference.following import SLIP_TERMS, vehicle_slip_terms

    assert vehicle_slip_terms(replace(BARC, yaw_rate=0.6), None) == SLIP_TERMS  # another envelope, the same car
    assert vehicle_slip_terms(CAR, None) == (0.0, 0.0, 1.0)  # nothing known of another car's tyres
    car_model = TSModel.load(ROOT / "models/car_ts.json")
    a, b, _ = vehicle_slip_terms(CAR, car_model)
    # the linear single-track form beta = kappa (lr - m lf v^2 / (C_r L)) of the Car FMU (fmus/car/README.md):
    # lr = 1.5 m, m lf / (C_r L) = 1500 * 1.2 / (149 kN/rad * 2.7 m) = 0.0045 s^2/m; the fit to the learned model's
    # steady states (nonlinear tyres) lands within a factor of 1.5 of both
    assert 1.0 < a < 2.25 and 0.003 < b < 0.0068
