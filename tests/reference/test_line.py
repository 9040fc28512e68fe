"""The racing line: inside the track less its margin, within its curvature cap, shorter and faster than the centre
line, closed, and its tables consistent with the geometry (checked by projecting its points independently)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from testbench.reference.line import CentreLine, RacingLineSettings, plan_racing_line
from testbench.reference.profile import VelocityProfile
from testbench.reference.track import Track

KAPPA_MAX = 0.7


@pytest.fixture(scope="module", params=["l_shape", "oval"])
def planned(request):
    track = Track.load(request.param)
    return track, plan_racing_line(track, RacingLineSettings(), KAPPA_MAX)


def test_line_stays_inside_the_track_with_its_margin(planned):
    track, line = planned
    x, y = line.points()
    _, ey, _ = track.project(x, y, line.heading)  # independent: the track's own projection of the points
    assert np.max(np.abs(ey)) <= track.half_width - RacingLineSettings().margin + 1e-3
    np.testing.assert_allclose(ey, line.offset, atol=1e-9)
    assert np.max(np.abs(ey)) > 0.2  # it does use the track


def test_line_is_closed_smooth_and_within_its_curvature_cap(planned):
    _, line = planned
    x, y = line.points()
    assert math.hypot(x[-1] - x[0], y[-1] - y[0]) < 1e-9
    assert line.heading[-1] - line.heading[0] == pytest.approx(2 * math.pi, abs=1e-6)
    assert np.max(np.abs(line.curvature)) <= 1.1 * KAPPA_MAX  # the cap on the grid, the spline between
    # the tabulated curvature is the heading's derivative along the arc length
    dpsi = np.gradient(line.heading, line.sigma)
    assert np.max(np.abs(dpsi[1:-1] - line.curvature[1:-1])) < 0.02
    steps = np.hypot(np.diff(x), np.diff(y))
    assert np.diff(line.sigma) == pytest.approx(steps, rel=1e-4, abs=1e-7)


def test_line_is_shorter_and_faster_than_the_centre_line(planned):
    track, line = planned
    vp = VelocityProfile(speed_margin=0.98, yaw_margin=0.95, accel_factor=0.9)
    centre = vp.build(track).lap_time
    fast = vp.build_on(line.sigma, np.abs(line.curvature), closed=True).lap_time
    assert line.length < 0.95 * track.length
    assert fast < 0.95 * centre
    assert fast == pytest.approx(line.length / (0.98 * 2.7), rel=0.02)  # at the speed cap almost everywhere


def test_frame_and_centre_invert_each_other(planned):
    track, line = planned
    for s in np.linspace(0.0, 2 * track.length, 37):
        n, theta, sigma = line.frame(float(s))
        assert line.centre(sigma) == pytest.approx(s, abs=1e-6)
        assert abs(n) <= track.half_width
        assert abs(theta) < 0.5
    assert line.frame(track.length + 1.0)[2] == pytest.approx(line.frame(1.0)[2] + line.length)
    assert line.mean_curvature(3.0, 0.0) == pytest.approx(float(np.interp(3.0, line.sigma, line.curvature)))


def test_centre_line_is_the_identity():
    track = Track.load("l_shape")
    centre = CentreLine(track)
    assert centre.frame(3.0) == (0.0, 0.0, 3.0) and centre.centre(3.0) == 3.0
    assert centre.mean_curvature(3.0, 0.2) == track.mean_curvature(3.0, 0.2) and centre.length == track.length


def test_bad_lines_are_errors():
    track = Track.load("l_shape")
    with pytest.raises(ValueError, match="no room"):
        plan_racing_line(track, RacingLineSettings(margin=0.4), KAPPA_MAX)
    with pytest.raises(RuntimeError, match="curvature cap"):
        plan_racing_line(track, RacingLineSettings(), 0.3)  # the 90 degree corners need more
    with pytest.raises(ValueError, match="closed track"):
        plan_racing_line(Track.from_segments([[2.0, 0.0], [1.0, 0.5]], 0.4), RacingLineSettings(), KAPPA_MAX)


# ------------------------------------------------------------------------------------- tracks of any length

from pathlib import Path

from testbench.reference.circuit import centreline_track
from testbench.reference.line import MAX_POINTS, check_line, grid_points, load_line

CIRCUITS = Path(__file__).parents[2] / "scenarios" / "circuits"
CAP = 0.7036  # paper_racing_line's: 0.95 * 1.96 / (0.98 * 2.7)


@pytest.fixture(scope="module")
def circuit():
    """The Norisring at 1/10 and its racing line, with the planning's peak of traced memory."""
    import tracemalloc

    track = centreline_track(CIRCUITS / "Norisring.csv", scale=0.1)
    tracemalloc.start()
    line = plan_racing_line(track, RacingLineSettings(), CAP)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return track, line, peak


def test_the_grid_follows_the_curvature_with_200_points_at_least():
    assert grid_points(Track.load("l_shape"), RacingLineSettings(), CAP) == 200  # paper_racing_line's grid
    assert grid_points(Track.load("l_shape"), RacingLineSettings(points=57), CAP) == 57
    track = centreline_track(CIRCUITS / "BrandsHatch.csv", scale=0.1)
    n = grid_points(track, RacingLineSettings(), CAP)
    assert track.length / n <= 0.1 / CAP + 1e-12 and n < 1.01 * track.length * CAP / 0.1 + 1
    with pytest.raises(ValueError, match=rf"needs \d+ grid points .* more than {MAX_POINTS}: set racing_line.points"):
        grid_points(centreline_track(CIRCUITS / "BrandsHatch.csv", scale=2.0), RacingLineSettings(), CAP)


def test_a_long_tracks_line_keeps_its_margin_and_cap_in_bounded_memory(circuit):
    track, line, peak = circuit
    assert peak < 300e6  # the (points, laps, segments) arrays of a whole-track search would be gigabytes
    x, y = line.points()
    margin = RacingLineSettings().margin
    # independent of the planner's tables: the track's projection of the line's points, and their straight
    # distance to the densely sampled borders (shorter than along the normal where a width changes fast)
    s, ey, _ = track.project(x, y, line.heading, s_guess=line.s)
    left, right = track.widths_at(s)
    assert np.min(np.minimum(left - ey, right + ey)) >= 0.95 * margin
    from scipy.spatial import cKDTree

    for border in track.borders(ds=0.005):
        assert cKDTree(border).query(np.column_stack([x, y]))[0].min() >= 0.85 * margin
    assert np.max(np.abs(line.curvature)) <= 1.1 * CAP
    assert line.length < track.length and abs(line.s[-1] - track.length) < 1e-9


def test_a_line_that_breaks_its_margin_is_refused_with_its_place(tmp_path):
    track = Track.load("l_shape")
    s = np.linspace(0.0, track.length, 400, endpoint=False)
    x, y, psi = track.centerline(s)
    offset = np.where((s > 6.0) & (s < 7.0), 0.35, 0.0)  # 5 cm from the left border on the 90 degree corner
    rows = np.column_stack([x - offset * np.sin(psi), y + offset * np.cos(psi)])
    path = tmp_path / "line.csv"
    path.write_text("# x_m,y_m\n" + "".join(f"{a:.9f},{b:.9f}\n" for a, b in rows))
    with pytest.raises(ValueError, match=r"comes 0\.0\d+ m from the left border at s = 6\.\d\d m \(x = .*margin 0\.12"):
        load_line(path, track, 0.12)
    line = load_line(path, track, 0.04)
    np.testing.assert_allclose(np.interp(s, line.s, line.offset), offset, atol=0.02)
    back = rows[::-1]
    path.write_text("x_m;y_m\n" + "".join(f"{a:.9f};{b:.9f}\n" for a, b in back))
    with pytest.raises(ValueError, match="does not go once round"):
        load_line(path, track, 0.04)


def test_the_check_names_a_curvature_above_the_cap(circuit):
    _, line, _ = circuit
    with pytest.raises(ValueError, match=r"curvature 0\.\d+ 1/m at s = [\d.]+ m \(x = .* above its cap 0\.5"):
        check_line(line, 0.12, 0.5, "hint")
    check_line(line, 0.12, CAP, "hint")


def test_an_imported_file_line_is_placed_like_its_track(tmp_path, circuit):
    track, line, _ = circuit
    place = track.placement
    x, y = line.points()
    # back into the file's coordinates (unscaled, unrotated): what a line file of the circuit holds
    c, s = math.cos(place.psi0), math.sin(place.psi0)
    fx, fy = (c * x - s * y + place.x0) / place.scale, (s * x + c * y + place.y0) / place.scale
    path = tmp_path / "line.csv"
    path.write_text("# x_m,y_m\n" + "".join(f"{a:.6f},{b:.6f}\n" for a, b in zip(fx[::20], fy[::20])))
    imported = load_line(path, track, 0.1)
    assert imported.length == pytest.approx(line.length, rel=1e-3)
    np.testing.assert_allclose(np.interp(line.s, imported.s, imported.offset), line.offset, atol=5e-3)


# ------------------------------------------------------------------------------------------ minimum lap time

from testbench.reference.line import plan_min_time_line

STEER_CAP = 0.9 * 0.249 / 0.25  # racing_line.steer_margin * |delta|max / (lf + lr)
GRIP = VelocityProfile(friction="ellipse", a_lat_max=3.0, accel_factor=0.5)
"""A profile where the corners are grip-limited (the car slows in them): there curvature costs time."""
GRIP_CAP = 0.85 * 1.96 / (0.95 * 2.7)  # its racing line's cap: the yaw-rate margin at the speed cap


def _lap(vp: VelocityProfile, line) -> float:
    return vp.build_on(line.sigma, np.abs(line.curvature), closed=True).lap_time


@pytest.fixture(scope="module")
def min_time():
    track = Track.load("l_shape")
    return track, plan_min_time_line(track, RacingLineSettings(), GRIP, GRIP_CAP, STEER_CAP)


def test_the_min_time_line_is_faster_than_the_min_curvature_and_racing_lines(min_time):
    track, line = min_time
    lap = _lap(GRIP, line)
    curvature = _lap(GRIP, plan_racing_line(track, RacingLineSettings(length_weight=0.0), GRIP_CAP))
    racing = _lap(GRIP, plan_racing_line(track, RacingLineSettings(), GRIP_CAP))
    assert lap < curvature - 0.01 and lap < racing - 0.1  # 7.67 s against 7.69 s and 7.89 s
    # at the speed cap almost everywhere (the racing line's regime) it is never slower than the racing line
    fast = VelocityProfile(friction="ellipse", speed_margin=0.98, yaw_margin=0.95, accel_factor=0.9)
    for name in ("l_shape", "oval"):
        other = Track.load(name)
        cap = 0.95 * 1.96 / (0.98 * 2.7)
        assert _lap(fast, plan_min_time_line(other, RacingLineSettings(), fast, cap, STEER_CAP)) <= _lap(
            fast, plan_racing_line(other, RacingLineSettings(), cap)) + 1e-9


def test_the_min_time_line_stays_inside_under_the_steering_cap(min_time):
    track, line = min_time
    x, y = line.points()
    _, ey, _ = track.project(x, y, line.heading)  # independent of the line's tables
    assert np.max(np.abs(ey)) <= track.half_width - RacingLineSettings().margin + 1e-3
    assert np.max(np.abs(line.curvature)) <= 1.1 * STEER_CAP
    assert math.hypot(x[-1] - x[0], y[-1] - y[0]) < 1e-9
    # the car slows in the corners of this profile: the line is not at the speed cap everywhere
    speed = GRIP.build_on(line.sigma, np.abs(line.curvature), closed=True).v
    assert speed.min() < 0.8 * 0.95 * 2.7


def test_a_min_time_line_takes_the_steering_cap_where_the_racing_cap_is_too_low_and_else_is_refused():
    track = Track.load("l_shape")
    with pytest.raises(RuntimeError, match="curvature cap 0.3"):
        plan_racing_line(track, RacingLineSettings(), 0.3)  # the 90 degree corners need more
    line = plan_min_time_line(track, RacingLineSettings(time_iterations=0), GRIP, 0.3, STEER_CAP)
    assert 0.3 < np.max(np.abs(line.curvature)) <= 1.1 * STEER_CAP
    with pytest.raises(RuntimeError, match="minimum-time line not found: the steering cap 0.3"):
        plan_min_time_line(track, RacingLineSettings(), GRIP, 0.3, 0.3)
