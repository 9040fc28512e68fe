"""ISO 3888-2: the course from the standard's table, cone and lane checks on known poses, and the double lane
change in closed loop: a known-good controller hits no cone, a lazy one does."""
from __future__ import annotations

import numpy as np
import pytest

from testbench.reference.iso3888 import (
    Course,
    IsoLaneChange,
    IsoSettings,
    cone_hits,
    lane_violations,
)
from testbench.run import run_scenario
from testbench.vehicle import BARC


@pytest.mark.parametrize("width, scale, lanes", [
    (1.8, 1.0, (2.23, 2.8, 3.0)),      # a passenger car: 1.1 W + 0.25, W + 1, max(1.3 W + 0.25, 3)
    (2.2, 1.0, (2.67, 3.2, 3.11)),     # a wide one: the exit lane above its 3 m minimum
    (0.2, 0.1, (0.245, 0.3, 0.3)),     # the bench's 1/10 car (the added widths and the minimum scaled)
])
def test_course_from_the_standards_table(width, scale, lanes):
    cfg = IsoSettings(car_width=width, scale=scale, run_up=0.0)
    course = Course.of(cfg, cfg.body(BARC))
    np.testing.assert_allclose(np.diff(course.gates), np.array([12, 13.5, 11, 12.5, 12]) * scale)
    (x10, x11, r1, l1), (x30, x31, r3, l3), (x50, x51, r5, l5) = course.lanes
    np.testing.assert_allclose([l1 - r1, l3 - r3, l5 - r5], lanes, atol=1e-12)
    assert r3 - l1 == pytest.approx(1.0 * scale)  # lane 3 starts 1 m (scaled) left of lane 1
    assert r5 == r1 and (r1 + l1) / 2 == 0.0  # lane 5 on lane 1's right edge; lane 1 centred on the start line
    assert (x10, x11, x30, x31, x50, x51) == course.gates[:2] + course.gates[2:4] + course.gates[4:]


def test_cones_stand_on_the_lane_edges_at_most_3_m_apart():
    cfg = IsoSettings(car_width=1.8, scale=1.0)
    cones = Course.of(cfg, cfg.body(BARC)).cones(1.0)
    assert len(cones) == 2 * (5 + 5 + 5)  # 12, 11, 12 m: 4 gaps each
    for x0, x1, right, left in Course.of(cfg, cfg.body(BARC)).lanes:
        on = cones[(cones[:, 0] >= x0) & (cones[:, 0] <= x1)]
        assert set(on[:, 1]) == {right, left} and np.max(np.diff(np.unique(on[:, 0]))) <= 3.0


def test_cone_and_lane_checks_on_known_poses():
    ref = IsoLaneChange(IsoSettings(), 1 / 30)
    path, lanes = ref.path, ref.course.lanes
    s = np.arange(0.0, path.length, 0.05)
    on_path = {"X": np.array([path.point(v)[0] for v in s]), "Y": np.array([path.point(v)[1] for v in s]),
               "psi": np.array([path.heading(v) for v in s])}
    assert not cone_hits(on_path, ref.cones, 0.4, 0.2).any() and lane_violations(on_path, lanes, 0.4, 0.2) == 0
    straight = {"X": s, "Y": np.zeros(len(s)), "psi": np.zeros(len(s))}  # around the side lane's cones
    assert not cone_hits(straight, ref.cones, 0.4, 0.2).any() and lane_violations(straight, lanes, 0.4, 0.2) > 20
    through = {"X": s, "Y": np.full(len(s), lanes[1][2]), "psi": np.zeros(len(s))}  # along the side lane's edge
    hit = cone_hits(through, ref.cones, 0.4, 0.2)
    # that edge's 5 cones, and the exit lane's left-edge 5 (0.045 m to its right, inside the 0.1 m half width)
    assert hit.sum() == 10 and set(ref.cones[hit, 1]) == {lanes[1][2], lanes[2][3]}
    past = {"X": np.array([3.0, 3.2]), "Y": np.array([lanes[1][2] + 0.09] * 2), "psi": np.zeros(2)}
    corner = {"X": np.array([lanes[1][0] - 0.21, lanes[1][0] - 0.19]), "Y": np.array([lanes[1][2] - 0.09] * 2),
              "psi": np.zeros(2)}
    assert not cone_hits(past, ref.cones, 0.4, 0.2).any()  # a cone 1 cm beside the body
    assert cone_hits(corner, ref.cones, 0.4, 0.2).sum() == 1  # between the rows: the front corner passes the cone


def _double_lane_change(controller: dict, estimator: str, **reference) -> dict:
    result = run_scenario({"name": "dlc", "duration": 6.0, "seed": 1, "plant": {"initial": {"vx": 1.5}},
                           "reference": {"type": "iso3888-2", "entry_speed": 1.5, "line": "centre", **reference},
                           "estimator": {"type": estimator}, "controller": controller,
                           "criteria": {"cones_hit": {"max": 0}, "lane_violations": {"max": 0}}})
    return result


def test_a_known_good_controller_passes_the_double_lane_change_hitting_no_cone(barc_fmu):
    """The paper's TS-MHE + TS-MPC at 1.5 m/s (1/10 scale course, 0.2 m wide car): no cone, inside every lane,
    within 2.5 cm of the lane-centre path, through the exit gate at the entry speed."""
    result = _double_lane_change({"type": "ts-mpc"}, "ts-mhe")
    m = result.metrics
    assert result.status == "passed", (m["cones_hit"], m["lane_violations"], result.error)
    assert m["max_lateral_error"] < 0.025 and m["entry_speed"] == pytest.approx(1.5, abs=0.01)
    assert m["exit_speed"] == pytest.approx(1.5, abs=0.01) and m["rate_violations"] == 0


def test_a_lazy_curvature_feed_forward_hits_cones(barc_fmu, tmp_path):
    """The same course with the path curvature averaged over 1.5 s of driving: the car cuts the lanes."""
    result = run_scenario({"name": "lazy", "duration": 6.0, "plant": {"initial": {"vx": 1.5}},
                           "reference": {"type": "iso3888-2", "smoothing_time": 1.5, "line": "centre"},
                           "controller": {"type": "pi"}, "criteria": {"cones_hit": {"max": 0}}}, out_dir=tmp_path)
    assert result.status == "failed" and result.metrics["cones_hit"] >= 1
    cones = np.loadtxt(tmp_path / "lazy" / "cones.csv", delimiter=",", skiprows=1)
    assert cones.shape == (30, 3) and cones[:, 2].sum() == result.metrics["cones_hit"]


def test_it_is_a_reference_block():
    from testbench.blocks import BlockContext, check_block, resolve

    ref = resolve("reference", "iso3888-2")({"type": "iso3888-2", "entry_speed": 1.2}, BlockContext(duration=5.0))
    check_block(ref, "reference")
    assert ref.make_step(0.0, {"vx": 1.2, "omega": 0.0, "X": 0.0, "Y": 0.0, "psi": 0.0}, 3)[:, 0].tolist() == [1.2] * 3
