"""The racing velocity profile: every limit at every grid point, periodicity, and the textbook loop version."""
from __future__ import annotations

import math

import numpy as np
import pytest

from testbench.blocks import settings_from
from testbench.errors import InputError
from testbench.reference.profile import PEAK_LATERAL_ACCEL, VelocityProfile
from testbench.reference.track import Track

TOL = 1e-9


def textbook(track: Track, vp: VelocityProfile, s: np.ndarray) -> np.ndarray:
    """Forward and backward passes as explicit loops over three laps of the grid; the middle lap is kept."""
    kappa = np.maximum(np.abs(track.curvature(s)), np.abs(track.curvature(s - 1e-9)))[:-1]
    lim = vp.limit(kappa)
    ds = np.tile(np.diff(s), 3)
    lim3 = np.tile(lim, 3)
    v = lim3.copy()
    for i in range(1, len(v)):
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2 * vp.a_drive * ds[i - 1]))
    for i in range(len(v) - 2, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * vp.a_brake * ds[i]))
    n = len(lim)
    return np.append(v[n:2 * n], v[n])


@pytest.mark.parametrize("name", ["l_shape", "oval"])
@pytest.mark.parametrize("settings", [{}, {"accel_factor": 0.2, "a_lat_max": 2.0}, {"yaw_margin": 0.6}])
def test_profile_respects_every_limit_and_is_periodic(name, settings):
    track, vp = Track.load(name), VelocityProfile(**settings)
    prof = vp.build(track)
    kappa = np.abs(track.curvature(prof.s))
    assert np.all(prof.v <= np.sqrt(vp.a_lat_max / np.maximum(kappa, 1e-12)) + TOL)
    assert np.all(prof.v * kappa <= vp.yaw_margin * vp.omega_max + TOL)
    assert np.all(prof.v <= vp.speed_margin * vp.v_max + TOL)
    dw, ds = np.diff(prof.v**2), np.diff(prof.s)
    assert np.all(dw <= 2 * vp.a_drive * ds + TOL) and np.all(-dw <= 2 * vp.a_brake * ds + TOL)
    assert prof.v[0] == pytest.approx(prof.v[-1], abs=TOL) and prof.s[-1] == pytest.approx(track.length)
    assert np.all(np.isin(track.starts, prof.s))  # corner entries are grid points
    # the fastest such profile: equal to the loop version run over three laps
    assert prof.v == pytest.approx(textbook(track, vp, prof.s), abs=1e-9)


def test_profile_numbers_on_the_shipped_tracks():
    vp = VelocityProfile()
    assert vp.a_lat_max == pytest.approx(0.8 * 2 * 7.76 / 1.98) and PEAK_LATERAL_ACCEL == pytest.approx(7.838, abs=1e-3)
    assert vp.a_drive == pytest.approx(0.5 * (4.0 - 0.981)) and vp.a_brake == pytest.approx(0.5 * (1.0 + 0.981))
    l_shape, oval = vp.build(Track.load("l_shape")), vp.build(Track.load("oval"))
    corner = 0.85 * 1.96 / (math.pi / 4.5)  # the yaw-rate limit binds in the corners
    for prof in (l_shape, oval):
        assert prof.v.min() == pytest.approx(corner) and prof.v.max() == pytest.approx(0.95 * 2.7)
    assert l_shape.lap_time == pytest.approx(7.912, abs=1e-3)
    assert oval.lap_time == pytest.approx(5.352, abs=1e-3)
    # the trapezoidal lap time against sum ds / v on a 10x finer grid
    fine = VelocityProfile(ds=0.001).build(Track.load("l_shape"))
    assert l_shape.lap_time == pytest.approx(np.sum(np.diff(fine.s) / fine.v[1:]), abs=2e-3)


def test_profile_interpolates_periodically_and_on_open_tracks():
    prof = VelocityProfile().build(Track.load("oval"))
    s = np.array([0.5, 3.0, 12.9])
    assert prof(s + 13.0) == pytest.approx(prof(s)) and isinstance(prof(0.5), float)
    straight = Track.from_segments([[10.0, 0.0], [math.pi / 2, 1.0]], 0.4)
    assert not straight.closed
    vp = VelocityProfile(yaw_margin=1.0)
    p = vp.build(straight)
    assert p.v[0] == pytest.approx(0.95 * 2.7) and p.v[-1] == pytest.approx(1.96)
    brake_from = 10.0 - ((0.95 * 2.7) ** 2 - 1.96**2) / (2 * vp.a_brake)
    assert p(brake_from - 0.05) == pytest.approx(0.95 * 2.7) and p(10.0) == pytest.approx(1.96)


@pytest.mark.parametrize("closed", [True, False])
def test_one_point_equals_numpy_interp(closed):
    """A float takes the planner's plain-float path: np.interp's formula, so the same number as an array."""
    track = Track.load("l_shape") if closed else Track.from_segments([[10.0, 0.0], [math.pi / 2, 1.0]], 0.4)
    prof = VelocityProfile().build(track)
    rng = np.random.default_rng(3)
    s = np.concatenate([rng.uniform(-1.5 * track.length, 2.5 * track.length, 2000), prof.s, prof.s[1:] - 1e-9,
                        [0.0, track.length, -0.0]])
    vectorized = prof(s)
    one = [prof(float(v)) for v in s]
    assert all(isinstance(v, float) for v in one)
    np.testing.assert_allclose(one, vectorized, rtol=0, atol=1e-15)


def test_profile_settings_are_validated():
    with pytest.raises(InputError, match="accel_factor"):
        settings_from(VelocityProfile, {"accel_factor": 1.5}, "reference.profile")
    with pytest.raises(InputError, match="unknown setting 'vmax'"):
        settings_from(VelocityProfile, {"vmax": 2.0}, "reference.profile")


def test_a_speed_dependent_drive_limit_and_a_friction_ellipse_follow_their_ode():
    """The step-by-step passes against scipy's integration of w' = 2 a(v) grip(w) (w = v^2) out of a slow point."""
    from scipy.integrate import solve_ivp

    s = np.linspace(0.0, 6.0, 601)
    kappa_arc = 0.3
    for friction, kappa in (("separate", 0.0), ("ellipse", kappa_arc)):
        k = np.full_like(s, kappa)
        k[0] = 2.0  # the slow point the car accelerates out of
        vp = VelocityProfile(friction=friction, drive_curve=[[0.0, 2.0], [2.0, 1.0]], accel_factor=1.0,
                             yaw_margin=1.0, speed_margin=1.0, v_max=10.0, omega_max=100.0, a_lat_max=3.0)
        prof = vp.build_on(s, k, closed=False)
        v0 = math.sqrt(3.0 / 2.0)  # the lateral limit at the slow point

        def rhs(_, w, kappa=kappa, friction=friction):
            drive = np.interp(math.sqrt(w[0]), [0.0, 2.0], [2.0, 1.0])
            grip = math.sqrt(max(0.0, 1.0 - (w[0] * kappa / 3.0) ** 2)) if friction == "ellipse" else 1.0
            return [2.0 * drive * grip]

        # the first step starts on the slow point, at its limits (no grip left there with the ellipse)
        start = 1 if friction == "ellipse" else 0
        ref = solve_ivp(rhs, (s[start], 4.0), [v0 ** 2], t_eval=s[start:][s[start:] <= 4.0], rtol=1e-10, atol=1e-12)
        got = prof.v[start:start + ref.y.shape[1]]
        np.testing.assert_allclose(got, np.sqrt(ref.y[0]), atol=0.01)


def test_the_friction_ellipse_is_slower_and_the_default_unchanged():
    track = Track.load("l_shape")
    plain = VelocityProfile().build(track)
    assert np.array_equal(VelocityProfile(friction="separate").build(track).v, plain.v)
    combined = VelocityProfile(friction="ellipse").build(track)
    assert np.all(combined.v <= plain.v + 1e-12) and combined.lap_time > plain.lap_time
    with pytest.raises(ValueError, match="drive_curve"):
        VelocityProfile(drive_curve=[[1.0, 2.0], [0.5, 1.0]])
