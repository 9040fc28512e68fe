"""Track geometry against independent references: numerical integration of the curvature and brute-force
nearest points on a densely sampled centre line."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from testbench.errors import InputError
from testbench.reference.track import Track

L_SHAPE_LENGTH = 19.2296  # docs/model.md
KAPPA = math.pi / 4.5


@pytest.fixture(scope="module", params=["l_shape", "oval"])
def track(request) -> Track:
    return Track.load(request.param)


def dense(track: Track, ds: float = 2e-4):
    """The centre line integrated numerically from the curvature alone (independent of the closed form): the
    heading by the midpoint rule on a grid through the segment ends, the position by the trapezoidal rule."""
    s = np.union1d(np.linspace(0.0, track.length, int(track.length / ds) + 1), track.starts)
    psi = np.concatenate([[0.0], np.cumsum(track.curvature(0.5 * (s[1:] + s[:-1])) * np.diff(s))])
    return s, cumulative_trapezoid(np.cos(psi), s, initial=0.0), cumulative_trapezoid(np.sin(psi), s, initial=0.0), psi


def test_shipped_tracks_close_and_have_the_spec_lengths():
    l_shape, oval = Track.load("l_shape"), Track.load("oval")
    assert l_shape.length == pytest.approx(L_SHAPE_LENGTH, abs=5e-5)
    assert l_shape.length == pytest.approx(13.5 + 18 / math.pi, abs=1e-12)
    assert oval.length == pytest.approx(13.0, abs=1e-12)
    for t in (l_shape, oval):
        gap, heading = t.closure_error()
        assert gap < 1e-6 and heading < 1e-6 and t.closed and t.half_width == 0.4
        assert t.heading(t.length) == pytest.approx(2 * math.pi)  # one full left turn per lap


def test_open_track_is_not_closed():
    t = Track.from_segments([[2.0, 0.0], [math.pi / 2, 1.0]], 0.3)
    assert not t.closed
    assert t.centerline(t.length) == pytest.approx((3.0, 1.0, math.pi / 2))


def test_centerline_matches_numerical_integration(track):
    s, x, y, psi = dense(track)
    cx, cy, cpsi = track.centerline(s[:-1])  # the last point wraps to s = 0 on a closed track
    assert np.max(np.hypot(cx - x[:-1], cy - y[:-1])) < 1e-6
    assert np.max(np.abs(cpsi - psi[:-1])) < 1e-6


def test_arc_has_the_right_radius():
    t = Track.load("l_shape")
    s = np.linspace(1.0, 5.5, 50)  # the first 180 deg left arc, centre (1, R)
    x, y, psi = t.centerline(s)
    radius = 1 / KAPPA
    assert np.hypot(x - 1.0, y - radius) == pytest.approx(np.full(50, radius), abs=1e-12)
    assert t.curvature(s[1:-1]) == pytest.approx(np.full(48, KAPPA))
    assert psi == pytest.approx(KAPPA * (s - 1.0))


@pytest.mark.parametrize("offset", [0.0, 0.25, -0.3])
def test_projection_of_offset_points(track, offset):
    """Points at a known offset on every segment (and around the start line) project back exactly; e_y > 0 left."""
    mid = track.starts + 0.5 * track.lengths
    s = np.concatenate([mid, track.starts + 1e-3, [track.length - 1e-3, 1e-4, 0.0]])
    x, y, psi = track.centerline(s)
    px, py = x - offset * np.sin(psi), y + offset * np.cos(psi)
    for guess in (None, s + 0.3):
        ps, ey, epsi = track.project(px, py, psi + 0.2, s_guess=guess)
        ds = (ps - s + track.length / 2) % track.length - track.length / 2
        assert np.max(np.abs(ds)) < 1e-9
        assert ey == pytest.approx(np.full(len(s), offset), abs=1e-9)
        assert epsi == pytest.approx(np.full(len(s), 0.2), abs=1e-9)


def test_projection_matches_brute_force_and_scalar_equals_vectorized(track):
    rng = np.random.default_rng(1)
    s_d, x_d, y_d, _ = dense(track, ds=1e-3)  # brute force: the nearest of these samples
    s_true = rng.uniform(0, track.length, 300)
    cx, cy, cpsi = track.centerline(s_true)
    off = rng.uniform(-0.39, 0.39, 300)
    px, py, heading = cx - off * np.sin(cpsi), cy + off * np.cos(cpsi), rng.uniform(-np.pi, np.pi, 300)
    ps, ey, epsi = track.project(px, py, heading)
    nearest = np.argmin(np.hypot(px[:, None] - x_d, py[:, None] - y_d), axis=1)
    ds = (ps - s_d[nearest] + track.length / 2) % track.length - track.length / 2
    assert np.max(np.abs(ds)) < 2e-3
    brute = np.hypot(px - x_d[nearest], py - y_d[nearest])  # samples 1e-3 apart: at most half of it along
    assert np.all(brute >= np.abs(ey) - 1e-6) and np.all(brute <= np.hypot(ey, 0.5e-3) + 1e-6)
    guess = s_true + rng.uniform(-0.5, 0.5, 300)
    vec = track.project(px, py, heading, s_guess=guess)
    for i in range(0, 300, 7):
        one = track.project(float(px[i]), float(py[i]), float(heading[i]), s_guess=float(guess[i]))
        assert all(isinstance(v, float) for v in one)
        assert one == pytest.approx((vec[0][i], vec[1][i], vec[2][i]), abs=1e-12)
        assert one == pytest.approx((ps[i], ey[i], epsi[i]), abs=1e-9)


OPEN = Track.from_segments([[2.0, 0.0], [math.pi / 2, 1.0], [1.5, -0.5]], 0.3)


@pytest.mark.parametrize("shape", ["l_shape", "oval", "open"])
def test_scalar_geometry_equals_the_vectorized(shape):
    """Floats take plain-float paths (what the planner calls every step); they must give the array results:
    heading, curvature and mean curvature anywhere (laps before and after, segment ends), and the windowed
    projection for poses on, beside and far from the centre line, with guesses off by up to 0.9 m."""
    track = OPEN if shape == "open" else Track.load(shape)
    rng = np.random.default_rng(7)
    s = np.concatenate([rng.uniform(-1.5 * track.length, 2.5 * track.length, 600), track.starts,
                        track.starts + track.length, track.starts - 1e-12, [0.0, track.length]])
    width = rng.choice([0.0, 1e-10, 0.3, 0.8, 3.0], len(s))
    for name, args in (("heading", (s,)), ("curvature", (s,)), ("mean_curvature", (s, width))):
        vectorized = getattr(track, name)(*args)
        one = [getattr(track, name)(*(float(a[i]) for a in args)) for i in range(len(s))]
        assert all(isinstance(v, float) for v in one)
        np.testing.assert_allclose(one, vectorized, rtol=0, atol=1e-13, err_msg=name)
    s_true = rng.uniform(0, track.length, 400)
    x, y, psi = track.centerline(s_true)
    off = rng.uniform(-0.6, 0.6, 400)
    px, py, heading = x - off * np.sin(psi), y + off * np.cos(psi), rng.uniform(-4, 4, 400)
    guess = s_true + rng.uniform(-0.9, 0.9, 400)
    for window in (1.0, 0.3):
        vec = track.project(px, py, heading, s_guess=guess, window=window)
        for i in range(len(px)):
            one = track.project(float(px[i]), float(py[i]), float(heading[i]), s_guess=float(guess[i]),
                                window=window)
            assert one == pytest.approx((vec[0][i], vec[1][i], vec[2][i]), abs=1e-12)


def test_guess_disambiguates_where_the_track_comes_close_to_itself():
    """A hairpin: two straights 0.5 m apart. A point 0.2 m left of the outbound straight is nearer the return
    straight; with the previous s as the guess it belongs to the outbound one."""
    hairpin = Track.from_segments([[4.0, 0.0], [math.pi * 0.25, 4.0], [4.0, 0.0], [math.pi * 0.25, 4.0]], 0.2)
    assert hairpin.closed
    s_global, ey_global, _ = hairpin.project(2.0, 0.3, 0.0)
    assert s_global == pytest.approx(4.0 + math.pi * 0.25 + 2.0) and ey_global == pytest.approx(0.2)
    s, ey, epsi = hairpin.project(2.0, 0.3, 0.0, s_guess=1.9)
    assert (s, ey, epsi) == pytest.approx((2.0, 0.3, 0.0))


def test_project_trace_unwraps_and_counts_laps(track):
    v, h = 2.0, 1 / 30
    time = np.arange(0, 3.2 * track.length / v, h)
    s = -0.01 + v * time  # starts just behind the line (noise on the pose): not a completed lap
    x, y, psi = track.centerline(s)
    progress, ey, epsi = track.project_trace(x, y, psi)
    assert progress == pytest.approx(s, abs=1e-9)
    assert np.max(np.abs(ey)) < 1e-9 and np.max(np.abs(epsi)) < 1e-9
    laps = track.laps(time, progress)
    lap = track.length / v
    assert laps == pytest.approx([lap + 0.01 / v, lap, lap], abs=1e-9)
    assert track.laps(time[:10], progress[:10]) == []


def test_project_trace_follows_a_car_that_drives_farther_than_the_window_in_one_step():
    """A full-size car at 28 m/s and a 0.05 s step drives 1.4 m per step, more than PROJECT_WINDOW: the progress
    still follows it (it was lost before, and no lap was counted)."""
    track = Track.from_segments([[200.0, 0.0], [100.0 * math.pi, 1.0 / 100.0], [200.0, 0.0],
                                 [100.0 * math.pi, 1.0 / 100.0]], half_width=6.0, name="full size")
    v, h = 28.0, 0.05
    time = np.arange(0, 2.2 * track.length / v, h)
    s = v * time
    x, y, psi = track.centerline(s)
    progress, ey, _ = track.project_trace(x, y, psi)
    assert progress == pytest.approx(s, abs=1e-6) and np.max(np.abs(ey)) < 1e-6
    assert len(track.laps(time, progress)) == 2


def test_mean_curvature_ramps_over_steps_and_keeps_the_turn():
    t = Track.load("l_shape")
    width = 0.4
    assert t.mean_curvature(3.0, width) == pytest.approx(KAPPA)  # inside an arc
    entry = t.mean_curvature(1.0 + np.array([-0.2, -0.1, 0.0, 0.1, 0.2]), width)
    assert entry == pytest.approx(KAPPA * np.array([0.0, 0.25, 0.5, 0.75, 1.0]))
    s_flip = 5.5  # left arc -> right arc
    assert t.mean_curvature(s_flip, width) == pytest.approx(0.0, abs=1e-12)
    # across the start line (straight to straight) and zero width
    assert t.mean_curvature(np.array([0.0, t.length - 0.1]), width) == pytest.approx([0.0, 0.0], abs=1e-12)
    assert t.mean_curvature(3.0, 0.0) == t.curvature(3.0)
    s = np.linspace(0, t.length, 20001)
    assert np.trapezoid(t.mean_curvature(s, width), s) == pytest.approx(2 * math.pi, abs=1e-6)


def test_borders_are_half_a_width_off_the_centre_line(track):
    left, right = track.borders(ds=0.1)
    for border, sign in ((left, 1.0), (right, -1.0)):
        _, ey, _ = track.project(border[:, 0], border[:, 1], 0.0)
        assert ey == pytest.approx(np.full(len(border), sign * track.half_width), abs=1e-9)


def test_loading_tracks(tmp_path):
    (tmp_path / "mine.yaml").write_text("half_width: 0.5\nsegments:\n  - [3.0, 0.0]\n  - [1.0, 0.5]\n")
    mine = Track.load("mine.yaml", base_dir=tmp_path)
    assert mine.name == "mine" and mine.length == 4.0 and mine.half_width == 0.5
    inline = Track.from_mapping({"segments": [[3.0, 0.0], [1.0, 0.5]], "half_width": 0.5})
    assert inline.centerline(4.0) == pytest.approx(mine.centerline(4.0))
    with pytest.raises(InputError, match="track not found"):
        Track.load("no_such_track")
    (tmp_path / "bad.yaml").write_text("half_width: 0.5\nsegments:\n  - [-1.0, 0.0]\n")
    with pytest.raises(InputError, match="lengths must be positive") as err:
        Track.load(tmp_path / "bad.yaml")
    assert err.value.file.endswith("bad.yaml")
    with pytest.raises(InputError, match="unknown track key 'width'"):
        Track.from_mapping({"segments": [[1.0, 0.0]], "half_width": 0.5, "width": 1})
    with pytest.raises(InputError, match="needs 'segments'"):
        Track.from_mapping({"half_width": 0.5})


def test_many_points_on_a_track_of_many_segments_project_in_bounded_memory():
    """40000 points near a 3900-segment track: the whole-track arrays would be (40000, 3, 3900) per quantity."""
    import tracemalloc
    from pathlib import Path

    from testbench.reference.circuit import centreline_track

    track = centreline_track(Path(__file__).parents[2] / "scenarios" / "circuits" / "BrandsHatch.csv", scale=0.1,
                             step=0.1)
    assert len(track.lengths) > 3800
    rng = np.random.default_rng(3)
    s = np.sort(rng.uniform(0.0, track.length, 40000))
    ey = rng.uniform(-0.3, 0.3, s.size)
    x, y, psi = track.centerline(s)
    tracemalloc.start()
    got_s, got_ey, _ = track.project(x - ey * np.sin(psi), y + ey * np.cos(psi), psi, s_guess=s + 0.2)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 100e6
    np.testing.assert_allclose(got_ey, ey, atol=1e-9)
    np.testing.assert_allclose(got_s, s, atol=1e-9)
    for k in range(0, s.size, 4001):  # the scalar (compiled) path agrees
        one = track.project(float(x[k] - ey[k] * np.sin(psi[k])), float(y[k] + ey[k] * np.cos(psi[k])), float(psi[k]),
                            s_guess=float(s[k] + 0.2))
        assert one == pytest.approx((got_s[k], got_ey[k], 0.0), abs=1e-9)


def test_a_track_that_overlaps_itself_is_refused_with_the_place(tmp_path):
    """A straight, a 270 degree left arc and a straight down through the first one (an open loop that crosses
    itself at (2.5, 0), s = 2.5 m and 3 + 0.75 pi + 0.5 m); a hairpin whose straights are 0.5 m apart is a
    track at half width 0.2 m and overlaps itself at 0.3 m (the borders of the two straights cross)."""
    crossing = {"segments": [[3.0, 0.0], [0.75 * math.pi, 2.0], [3.0, 0.0]], "half_width": 0.2}
    (tmp_path / "loop.yaml").write_text(
        "half_width: 0.2\nsegments:\n  - [3.0, 0.0]\n  - [2.356194490192345, 2.0]\n  - [3.0, 0.0]\n")
    with pytest.raises(InputError, match=r"the centre line crosses itself at s = 2\.50 m and s = 5\.86 m "
                                         r"of the centre line \(x = (\S+), y = (\S+) on the track\)") as err:
        Track.load(tmp_path / "loop.yaml")
    assert err.value.file.endswith("loop.yaml") and err.value.key == "segments"
    x, y = (float(v) for v in re.search(r"x = (\S+), y = (\S+) on", str(err.value)).groups())
    assert (x, y) == pytest.approx((2.5, 0.0), abs=1e-3)
    with pytest.raises(InputError, match="crosses itself"):
        Track.from_mapping(crossing)
    hairpin = [[4.0, 0.0], [math.pi * 0.25, 4.0], [4.0, 0.0], [math.pi * 0.25, 4.0]]
    assert Track.from_mapping({"segments": hairpin, "half_width": 0.2}).closed
    with pytest.raises(InputError, match=r"the left border at s = [\d.]+ m runs inside the track at s = [\d.]+ m .* overlaps itself"):
        Track.from_mapping({"segments": hairpin, "half_width": 0.3})
    for name in ("l_shape", "oval"):
        assert Track.load(name).overlap() is None
