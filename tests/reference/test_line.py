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
