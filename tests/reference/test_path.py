"""The `path` reference: path geometry against closed forms, the shared path-following law, a closed loop."""
from __future__ import annotations

import math

import numpy as np
import pytest

from testbench.blocks import BlockContext, check_block, resolve
from testbench.errors import InputError
from testbench.reference.following import FollowingSettings, follow, law_vector
from testbench.reference.path import Path
from testbench.reference.track import Track
from testbench.run import run_scenario
from testbench.vehicle import BARC


def test_lateral_position_on_a_straight_road():
    """y(s) through (0, 0), (2, 0), (4, 1), (6, 1): flat where the points are equal, an S between, no overshoot."""
    road = Track.from_segments([[6.0, 0.0]], half_width=1.0)
    path = Path.along_road(road, [[0, 0], [2, 0], [4, 1], [6, 1]], ds=0.01)
    assert path.points[:, 1].min() == 0.0 and path.points[:, 1].max() == pytest.approx(1.0, abs=1e-12)
    assert path.heading(1.0) == 0.0 and path.heading(path.length - 0.5) == pytest.approx(0.0, abs=1e-12)
    assert path.heading(3.0 * path.length / 6.2) > 0.3  # climbing in the S
    s, e_y, _ = path.project(3.0, 0.4, 0.0)
    i = np.argmin(np.hypot(*(path.points - [3.0, 0.4]).T))
    assert s == pytest.approx(path.s[i], abs=0.02) and abs(e_y) == pytest.approx(np.hypot(*(path.points[i] - [3, .4])),
                                                                                   abs=1e-3)
    assert path.project(1.0, 0.25, 0.1) == pytest.approx((1.0, 0.25, 0.1), abs=1e-12)  # left of the path: e_y > 0
    assert path.project(7.0, -0.5, 0.0)[:2] == pytest.approx((path.length + 1.0, -1.5), abs=1e-9)  # past the end


def test_lateral_offset_on_a_curved_road_is_a_concentric_arc():
    """0.3 m left of a left-turning arc of radius 2: an arc of radius 1.7, its curvature 1/1.7, length 1.7/2 of the
    road's; the heading is the road's."""
    road = Track.from_segments([[math.pi, 0.5]], half_width=1.0)
    path = Path.along_road(road, [[0, 0.3], [math.pi, 0.3]], ds=0.005)
    assert path.length == pytest.approx(math.pi * 1.7 / 2.0, rel=1e-5)
    radius = np.hypot(path.points[:, 0], path.points[:, 1] - 2.0)
    np.testing.assert_allclose(radius, 1.7, atol=1e-12)
    assert path.mean_curvature(1.0, 0.3) == pytest.approx(1 / 1.7, rel=1e-6)
    assert path.heading(path.length) == pytest.approx(math.pi / 2, abs=1e-12)


def test_polyline_corners_and_length():
    path = Path.polyline([[0, 0], [1, 0], [1, 1]], ds=0.01)
    assert path.length == pytest.approx(2.0) and len(path.points) == 201
    assert path.mean_curvature(1.0, 0.5) == pytest.approx(math.pi / 2 / 0.5)  # the corner's turn over the width
    with pytest.raises(ValueError, match="two consecutive points are equal"):
        Path.polyline([[0, 0], [0, 0]], ds=0.01)


def test_the_path_reference_uses_the_shared_law():
    """On a circle road of radius 2 at 1.2 m/s, off the path by 0.05 m: the rows are the shared law's."""
    ref = resolve("reference", "path")({"type": "path", "road": {"segments": [[12.0, 0.5]]},
                                        "lateral": [[0, 0], [12, 0]], "speed": 1.2, "smoothing_time": 0.0},
                                       BlockContext(duration=10.0))
    check_block(ref, "reference")
    ref.reset(0, np.zeros(3), np.zeros(2))
    rows = ref.make_step(0.0, {"vx": 1.2, "omega": 0.0, "X": 0.0, "Y": 0.05, "psi": 0.02}, 7)
    s, e_y, e_psi = ref.info["s"], ref.info["ey"], ref.info["epsi"]
    assert s == pytest.approx(0.0, abs=5e-4) and e_y == pytest.approx(0.05, abs=1e-4)  # the chords: ds kappa e_y
    assert e_psi == pytest.approx(0.02, abs=1e-4)
    kappa = [ref.path.mean_curvature(s + i * 1.2 / 30, 0.0) for i in range(7)]
    assert kappa[1:] == pytest.approx([0.5] * 6, rel=1e-3)  # row 0 straddles the start (straight before it)
    np.testing.assert_array_equal(rows[:, 0], 1.2)
    law = follow([1.2] * 7, kappa, e_y, e_psi, 1 / 30, law_vector(FollowingSettings(smoothing_time=0.0), BARC))
    np.testing.assert_allclose(rows[:, 1], law, rtol=1e-12)


@pytest.mark.parametrize("settings, key, message", [
    ({"points": [[0, 0], [1, 0]], "lateral": [[0, 0], [1, 0]]}, "reference", "not both"),
    ({"lateral": [[0, 0], [2, 1], [1, 0]]}, "reference.lateral", "must increase"),
    ({"points": [[0, 0]]}, "reference.points", "at least two"),
    ({"points": [[0, 0], [1, 0]], "road": {"segments": [[1, 0]]}}, "reference", "road goes with lateral"),
])
def test_bad_paths_are_input_errors(settings, key, message):
    with pytest.raises(InputError, match=message) as err:
        resolve("reference", "path")({"type": "path", **settings}, BlockContext(duration=1.0))
    assert err.value.key == key


def test_a_lane_change_along_a_road_in_closed_loop(barc_fmu, tmp_path):
    """PI on a 1 m lateral move over 4 m of a straight road at 1.5 m/s: the car follows within 3 cm, ends on the
    new lane and writes path.csv."""
    result = run_scenario({"name": "lane", "duration": 7.0, "plant": {"initial": {"vx": 1.5}},
                           "reference": {"type": "path", "lateral": [[0, 0], [3, 0], [7, 1.0], [12, 1.0]],
                                         "speed": 1.5},
                           "controller": {"type": "pi"},
                           "criteria": {"max_lateral_error": {"max": 0.03}}}, out_dir=tmp_path)
    assert result.status == "passed", (result.error, result.metrics["max_lateral_error"])
    assert result.trace["Y"][-1] == pytest.approx(1.0, abs=0.01) and result.metrics["rmse_lateral_error"] < 0.02
    assert (tmp_path / "lane" / "path.csv").read_text().startswith("X,Y\n0.00000,0.00000\n")


def test_a_path_reference_follows_a_car_that_drives_farther_than_its_window_in_one_step():
    """At 28 m/s and a 0.05 s step the car moves 1.4 m per step, more than PATH_WINDOW: the projection looks as
    far as two steps of driving, so the progress keeps up."""
    ref = resolve("reference", "path")({"type": "path", "lateral": [[0, 0], [400, 0]], "speed": 28.0},
                                      BlockContext(duration=10.0, step=0.05))
    ref.reset(0, np.zeros(3), np.zeros(2))
    for k in range(100):
        ref.make_step(0.05 * k, {"vx": 28.0, "omega": 0.0, "X": 1.4 * k, "Y": 0.0, "psi": 0.0}, 7)
        assert ref.info["s"] == pytest.approx(1.4 * k, abs=1e-6)
