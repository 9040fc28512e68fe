"""The preview rows of the path-following references, compiled (numba, cached on disk).

Every step the racing planner evaluates, for each of the controller's preview rows, its velocity profile, the
path's heading and curvature and the centre line's curvature, then the path-following law along the rows. In
plain Python that step is dominated by function calls; compiled, the rows cost a fraction of it
(docs/performance.md). Everything the rows read is a `Table`: a
piecewise-linear function of progress, y0[j] + dy[j] (u - x[j]) / dx[j] on x[j] <= u < x[j + 1] (dx = 1 holds
the slope in dy), with the lookups' own wrapping, so the numbers are those of `Track`, `RacingLine` and
`Profile` in plain floats.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from testbench.kernelcache import note_compiling

note_compiling(__file__)  # before numba compiles (or loads) this module's kernels

CLIP, MODULO, FLOOR = 0.0, 1.0, 2.0
"""How a table wraps its argument: clipped into [x_0, x_end] (an open track), Python's u % period (`Track`,
`Profile`) or u - floor(u / period) period plus `lap` per period (`RacingLine`'s tables)."""


class Table(NamedTuple):
    """A piecewise-linear function of progress; rows x, y0, dy, dx (4, m + 1) and (period, lap, wrap)."""

    rows: np.ndarray
    meta: np.ndarray

    @classmethod
    def linear(cls, x, y, period: float, lap: float = 0.0, wrap: float = FLOOR, slope_form: bool = False) -> Table:
        """Linear interpolation of y over x (x[-1] = the end); slope_form: np.interp's slope (dy/dx) (u - x)."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        dy, dx = np.append(np.diff(y), 0.0), np.append(np.diff(x), 1.0)
        if slope_form:
            dy, dx = dy / dx, np.ones_like(dx)
        return cls(np.ascontiguousarray(np.stack([x, y, dy, dx])), np.array([period, lap, wrap]))

    @classmethod
    def segments(cls, starts, end: float, y0, slope, period: float, lap: float, wrap: float) -> Table:
        """y0[j] + slope[j] (u - starts[j]) per segment (a track's heading; slope 0: its curvature)."""
        x = np.append(np.asarray(starts, float), end)
        y0 = np.append(np.asarray(y0, float), np.asarray(y0, float)[-1] + slope[-1] * (end - x[-2]))
        dy = np.append(np.asarray(slope, float), 0.0)
        return cls(np.ascontiguousarray(np.stack([x, y0, dy, np.ones_like(x)])), np.array([period, lap, wrap]))

    @classmethod
    def identity(cls) -> Table:
        """u itself (no rows)."""
        return cls(np.zeros((4, 0)), np.array([1.0, 0.0, CLIP]))


@numba.njit("f8(f8[:, :], f8[:], f8)", cache=True, nogil=True)
def lookup(rows: np.ndarray, meta: np.ndarray, u: float) -> float:
    """The table's value at u."""
    m = rows.shape[1]
    if m == 0:
        return u
    period, lap, wrap = meta[0], meta[1], meta[2]
    laps = 0.0
    if wrap == MODULO:
        laps = math.floor(u / period)
        u = u % period
    elif wrap == FLOOR:
        laps = math.floor(u / period)
        u = u - laps * period
    else:
        u = min(max(u, rows[0, 0]), rows[0, m - 1])
    if u >= rows[0, m - 1]:
        return rows[1, m - 1] + laps * lap
    j = max(int(np.searchsorted(rows[0], u, side="right")) - 1, 0)
    return rows[1, j] + rows[2, j] * (u - rows[0, j]) / rows[3, j] + laps * lap


@numba.njit("f8(f8, f8, f8, f8, f8)", cache=True, nogil=True)
def sideslip(v: float, kappa: float, lr: float, m_lf: float, stiffness: float) -> float:
    """Steady-state sideslip of the linear single-track model (`following.steady_sideslip`)."""
    return kappa * (lr - m_lf * v * v / stiffness)


@numba.njit("void(f8[:], f8[:], f8, f8, f8, f8[:], f8[:])", cache=True, nogil=True)
def follow_rows(speeds: np.ndarray, curvatures: np.ndarray, e_y: float, e_psi: float, h: float, law: np.ndarray,
                out: np.ndarray) -> None:
    """The path-following law along the preview (`following.follow`); law = (k_ey, k_epsi, sideslip 0/1,
    omega_max, lr, m lf, stiffness)."""
    k_ey, k_epsi, use_slip, omega_max = law[0], law[1], law[2], law[3]
    for i in range(speeds.shape[0]):
        v, k = speeds[i], curvatures[i]
        feed = k * v
        beta = sideslip(v, k, law[4], law[5], law[6]) if use_slip != 0.0 else 0.0
        sin_course = math.sin(e_psi + beta)
        om = min(max(feed - v * (k_ey * e_y + k_epsi * sin_course), -omega_max), omega_max)
        out[i] = om
        e_y, e_psi = e_y + h * v * sin_course, e_psi + h * (om - feed)


@numba.njit("void(f8[:], f8, f8, f8, f8, f8[:], f8[:, :], f8[:], f8[:, :], f8[:], f8[:, :], f8[:], f8[:, :], f8[:], "
            "f8[:, :], f8[:], f8[:, :], f8[:], f8[:, :], f8[:], f8[:], f8[:, :])", cache=True, nogil=True)
def racing_rows(plan: np.ndarray, t: float, sigma: float, e_y: float, e_psi: float, cfg: np.ndarray,
                profile: np.ndarray, profile_meta: np.ndarray, heading: np.ndarray, heading_meta: np.ndarray,
                curvature: np.ndarray, curvature_meta: np.ndarray, centre: np.ndarray, centre_meta: np.ndarray,
                track_curvature: np.ndarray, track_meta: np.ndarray, left: np.ndarray, left_meta: np.ndarray,
                right: np.ndarray, right_meta: np.ndarray, law: np.ndarray, out: np.ndarray) -> None:
    """The racing planner's rows (n, 7) = (v, omega, ey, epsi, centre-line curvature, ey_min, ey_max) from its
    last plan of speeds, the time, the car's progress sigma along the path and its errors to it (`RacingPlanner`);
    ey_min, ey_max are the track's widths right and left at each row's centre progress, less the margin.

    cfg = (h, switch_time, switch_ramp, cruise_speed, smoothing_time, up, down, margin, ey, epsi): the step, the
    racing blend, the speed change limits per step, the lateral bound's margin and the errors to the centre
    line."""
    h, switch, ramp, cruise, smoothing, up, down, margin = cfg[0], cfg[1], cfg[2], cfg[3], cfg[4], cfg[5], cfg[6], cfg[7]
    n, last = out.shape[0], plan.shape[0] - 1
    prev, driven = plan[0], 0.0
    speeds, kappa = out[:, 0], out[:, 4]  # filled first: the speeds, the path curvature (then replaced)
    for i in range(n):
        speed = plan[i + 1 if i < last else last]
        s_i = sigma + h * driven
        driven += speed
        racing = min(max((t + h * i - switch) / ramp, 0.0), 1.0)
        fastest = lookup(profile, profile_meta, s_i)
        target = min(cruise, fastest) + racing * max(fastest - cruise, 0.0)
        width = smoothing * speed
        if width > 1e-9:
            kappa[i] = (lookup(heading, heading_meta, s_i + 0.5 * width)
                        - lookup(heading, heading_meta, s_i - 0.5 * width)) / width
        else:
            kappa[i] = lookup(curvature, curvature_meta, s_i)
        c_i = lookup(centre, centre_meta, s_i)
        out[i, 5] = lookup(track_curvature, track_meta, c_i)
        out[i, 2] = -(lookup(right, right_meta, c_i) - margin)  # held here until the law has used column 2
        out[i, 3] = lookup(left, left_meta, c_i) - margin
        prev = speeds[i] = min(max(target, prev - down), prev + up)
    omega = out[:, 1]
    follow_rows(speeds, kappa, e_y, e_psi, h, law, omega)
    for i in range(n):
        out[i, 6], out[i, 4] = out[i, 3], out[i, 5]
        out[i, 5] = out[i, 2]
        out[i, 2], out[i, 3] = cfg[8], cfg[9]


def track_tables(track) -> tuple[Table, Table]:
    """A track's centre-line heading and curvature as tables of progress s (as `Track.heading`, `curvature`)."""
    wrap = MODULO if track.closed else CLIP
    turn = float(track.poses[-1, 2]) if track.closed else 0.0
    heading = Table.segments(track.starts, track.length, track.poses[:-1, 2], track.curvatures, track.length, turn,
                             wrap)
    curvature = Table.segments(track.starts, track.length, track.curvatures, np.zeros(len(track.starts)),
                               track.length, 0.0, wrap)
    return heading, curvature


def width_tables(track) -> tuple[Table, Table]:
    """A track's widths left and right of the centre line as tables of progress s (as `Track.widths_at`)."""
    if track.widths is None:
        grid = np.array([0.0, track.length])
        left = right = np.full(2, track.half_width)
    else:
        grid, left, right = track.widths
    wrap = MODULO if track.closed else CLIP
    return (Table.linear(grid, left, track.length, wrap=wrap, slope_form=True),
            Table.linear(grid, right, track.length, wrap=wrap, slope_form=True))


def profile_table(profile) -> Table:
    """A velocity profile as a table (`Profile.__call__`)."""
    return Table.linear(profile.s, profile.v, profile.length, wrap=MODULO if profile.closed else CLIP,
                        slope_form=True)


def path_tables(path) -> tuple[Table, Table, Table]:
    """A path's heading and curvature over its arc length sigma and its centre-line progress s(sigma)."""
    from testbench.reference.line import RacingLine

    if isinstance(path, RacingLine):
        return (Table.linear(path.sigma, path.heading, path.length, lap=float(path.heading[-1] - path.heading[0])),
                Table.linear(path.sigma, path.curvature, path.length, wrap=MODULO, slope_form=True),
                Table.linear(path.sigma, path.s, path.length, lap=path.track.length))
    heading, curvature = track_tables(path.track)  # the centre line: sigma = s
    return heading, curvature, Table.identity()
