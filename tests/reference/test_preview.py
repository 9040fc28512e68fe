"""The compiled preview tables and law against the plain-float geometry they replace in the planner's loop."""
from __future__ import annotations

import math

import numpy as np
import pytest

from testbench.reference.following import (
    FollowingSettings,
    follow,
    law_vector,
    steady_sideslip,
)
from testbench.reference.line import CentreLine, RacingLineSettings, plan_racing_line
from testbench.reference.preview import lookup, path_tables, profile_table, track_tables
from testbench.reference.profile import VelocityProfile
from testbench.reference.track import Track
from testbench.vehicle import BARC

OPEN = Track.from_segments([[2.0, 0.0], [math.pi / 2, 1.0], [1.5, -0.5]], 0.3)


def progress(track: Track) -> list[float]:
    rng = np.random.default_rng(1)
    s = rng.uniform(-2.5 * track.length, 3.5 * track.length, 400).tolist()
    return s + [0.0, track.length, *track.starts.tolist(), -1e-12, track.length * (1 - 1e-16)]


@pytest.mark.parametrize("track", [Track.load("l_shape"), Track.load("oval"), OPEN], ids=["l_shape", "oval", "open"])
def test_track_tables_are_its_heading_and_curvature(track):
    heading, curvature = track_tables(track)
    for s in progress(track):
        assert lookup(*heading, s) == track.heading(s)  # the same operations: bit for bit
        assert lookup(*curvature, s) == track.curvature(s)
        assert lookup(*heading, s + 0.05) - lookup(*heading, s - 0.05) == pytest.approx(
            0.1 * track.mean_curvature(s, 0.1), abs=1e-12)


@pytest.mark.parametrize("track", [Track.load("l_shape"), OPEN], ids=["closed", "open"])
def test_profile_table_is_the_profile(track):
    profile = VelocityProfile().build(track)
    table = profile_table(profile)
    for s in progress(track):
        assert lookup(*table, s) == profile(s)


def test_racing_line_tables_are_its_lookups():
    track = Track.load("l_shape")
    line = plan_racing_line(track, RacingLineSettings(), 0.7)
    heading, curvature, centre = path_tables(line)
    for sigma in progress(track):
        assert lookup(*centre, sigma) == pytest.approx(line.centre(sigma), abs=1e-12)
        assert lookup(*heading, sigma + 0.05) - lookup(*heading, sigma - 0.05) == pytest.approx(
            0.1 * line.mean_curvature(sigma, 0.1), abs=1e-12)
        assert lookup(*curvature, sigma) == pytest.approx(line.mean_curvature(sigma, 0.0), abs=1e-12)
    _, _, identity = path_tables(CentreLine(track))
    assert lookup(*identity, 123.25) == 123.25


@pytest.mark.parametrize("sideslip", [True, False])
def test_follow_is_the_law_along_the_preview(sideslip):
    """omega_i = kappa_i v_i - v_i (k_ey e_y + k_epsi sin(e_psi + beta_i)), clipped, errors rolled forward."""
    law = FollowingSettings(k_ey=1.5, k_epsi=2.5, sideslip=sideslip)
    rng = np.random.default_rng(2)
    v, kappa = rng.uniform(0.5, 2.7, 9), rng.uniform(-1.5, 1.5, 9)
    h, e_y, e_psi = 1 / 30, 0.12, -0.3
    expected = []
    for vi, ki in zip(v, kappa):
        beta = steady_sideslip(vi, ki) if sideslip else 0.0
        om = float(np.clip(ki * vi - vi * (law.k_ey * e_y + law.k_epsi * math.sin(e_psi + beta)), -1.96,
                           1.96))  # BARC's yaw-rate bound
        expected.append(om)
        e_y, e_psi = e_y + h * vi * math.sin(e_psi + beta), e_psi + h * (om - ki * vi)
    assert follow(v, kappa, 0.12, -0.3, h, law_vector(law, BARC)) == pytest.approx(expected, abs=1e-15)
