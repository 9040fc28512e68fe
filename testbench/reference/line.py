"""The path the racing planner follows on a track: the centre line, or a racing line planned inside the track.

Both are seen through the centre line's Frenet frame: at centre-line progress s the path lies at the lateral
offset n(s) with the heading psi_c(s) + theta(s); its own arc length is sigma(s). The planner projects the car
on the centre line (s, e_y, e_psi), follows the path on the errors e_y - n(s) and e_psi - theta(s), and reads
the velocity profile and the curvature at the path's arc length sigma. For the centre line n = theta = 0 and
sigma = s (`CentreLine`, no lookups at all).

The racing line (`plan_racing_line`) minimizes curvature and length inside the track: on a grid of the centre
line (offsets n_i along the normals, |n_i| <= half width - margin, points p_i = c_i + n_i N_i) the convex
quadratic program (cvxpy, Clarabel)

    min  sum_i |D2 p_i|^2 / l_i^3  +  w sum_i |D1 p_i|^2 / ds     s.t.  |N_i . D2 p_i| / l_i^2 <= kappa_max

(D1, D2 the periodic first and second differences, l_i the point spacing of the previous iterate: the curvature
of the line is D2 p / l^2), solved a few times with the spacing updated. The first term is the integral of the
squared curvature (minimum curvature), the second the path length; `kappa_max` caps the curvature where the car
can still drive at the top of the profile (the yaw-rate limit) and steer (the steering limit), so the optimum
of the weighted sum at the speed cap is close to minimum time. The line is a periodic cubic spline through the
solution, tabulated every `TABLE_STEP` of its arc length.

On a track whose widths vary (a centre-line file) the offsets are bounded by the local widths less the margin
(and kept short of a corner's centre of curvature), and each program after the first takes the curvature of the
previous iterate's own spacing along its own normal (2 (D+ p / l+ - D- p / l-) / (l+ + l-) . m_i), which stays
accurate where the line crosses the centre line at an angle; the programs are repeated until the polyline's
curvature meets the cap. The grid follows the track's curvature (`grid_points`), and every planned or imported
line is checked against its margin and cap (`check_line`).

The minimum-lap-time line (`plan_min_time_line`) is iterated minimum curvature with the velocity profile in the
loop: the same programs with a weight per grid point, b_i on the squared curvature and r_i on the length after
the point, under the steering cap alone (a corner may be taken tighter than the racing line's cap, the profile
then slows the car for it). From the fastest of the racing and the minimum curvature lines, the profile's speed
v_i along the fastest line so far gives b_i = (v_cap / v_i)^k (curvature costs where the car is slowed, for a few
exponents k) and r_i = v_cap / v_i (the time per metre); the line kept is the fastest in the profile's own lap
time. Every step is a convex program of the racing line's size, so the guarantees (borders, cap, linear cost)
are the racing line's; the weights are a heuristic, so the result is the best line found, not a proven optimum.
"""
from __future__ import annotations

import dataclasses
import math
from bisect import bisect_right
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from testbench.reference.profile import VelocityProfile
from testbench.reference.track import Track

TABLE_STEP = 0.01
"""Spacing of the racing line's tables [m] of arc length."""


class Path(Protocol):
    """What the racing planner needs of the path it follows (scalars in, floats out)."""

    length: float
    """Arc length of the path over one lap [m]."""

    def frame(self, s: float) -> tuple[float, float, float]:
        """At centre-line progress s: the path's lateral offset n, heading offset theta and arc length sigma."""

    def centre(self, sigma: float) -> float:
        """Centre-line progress at the path's arc length sigma (unwrapped over laps)."""

    def mean_curvature(self, sigma: float, width: float) -> float:
        """The path's curvature averaged over [sigma - width/2, sigma + width/2]."""


class CentreLine:
    """The centre line of a track as a `Path` (sigma = s)."""

    def __init__(self, track: Track):
        self.track = track
        self.length = track.length
        self.mean_curvature = track.mean_curvature

    def frame(self, s: float) -> tuple[float, float, float]:
        return 0.0, 0.0, s

    def centre(self, sigma: float) -> float:
        return sigma


class _Table:
    """Linear interpolation of one float on a periodic grid x (x[0] = 0, x[-1] = period); the values grow by
    `lap` per period (a heading over a closed loop, an arc length)."""

    def __init__(self, x: np.ndarray, y: np.ndarray, lap: float = 0.0):
        self.x, self.y = np.asarray(x, float).tolist(), np.asarray(y, float).tolist()
        self.period, self.lap = self.x[-1], lap

    def __call__(self, value: float) -> float:
        laps = math.floor(value / self.period)
        u = value - laps * self.period
        x, y = self.x, self.y
        j = min(bisect_right(x, u), len(x) - 1) - 1
        return y[j] + (y[j + 1] - y[j]) * (u - x[j]) / (x[j + 1] - x[j]) + laps * self.lap


class RacingLine:
    """A closed path given by tables over one lap (see the module docstring); build it with `plan_racing_line`."""

    def __init__(self, track: Track, sigma: np.ndarray, s: np.ndarray, offset: np.ndarray, heading: np.ndarray,
                 curvature: np.ndarray):
        """sigma (n,) the line's arc length from 0 to its length; at each: the centre progress s (from 0, unwrapped
        to track.length), the offset n, the heading (continuous) and the curvature of the line."""
        self.track = track
        self.length = float(sigma[-1])
        self.sigma, self.s, self.offset, self.heading, self.curvature = sigma, s, offset, heading, curvature
        theta = heading - np.asarray(track.heading(s))
        # tables over the centre progress (for `frame`) and over the arc length
        self._n_of_s = _Table(s, offset)
        self._theta_of_s = _Table(s, theta)
        self._sigma_of_s = _Table(s, sigma, lap=self.length)
        self._s_of_sigma = _Table(sigma, s, lap=track.length)
        self._psi_of_sigma = _Table(sigma, heading, lap=float(heading[-1] - heading[0]))

    def frame(self, s: float) -> tuple[float, float, float]:
        return self._n_of_s(s), self._theta_of_s(s), self._sigma_of_s(s)

    def centre(self, sigma: float) -> float:
        return self._s_of_sigma(sigma)

    def mean_curvature(self, sigma: float, width: float) -> float:
        if width > 1e-9:
            return (self._psi_of_sigma(sigma + 0.5 * width) - self._psi_of_sigma(sigma - 0.5 * width)) / width
        return float(np.interp(sigma % self.length, self.sigma, self.curvature))

    def points(self) -> tuple[np.ndarray, np.ndarray]:
        """The line's X, Y at its table points (for plots)."""
        x, y, psi = self.track.centerline(self.s)
        return x - self.offset * np.sin(psi), y + self.offset * np.cos(psi)


@dataclass
class RacingLineSettings:
    """Settings of the racing line (`reference: {type: racing, line: racing, racing_line: {...}}`)."""

    margin: float = 0.12
    """Distance the line keeps from the track borders [m] (room for the tracking error)."""
    length_weight: float = 3.0
    """Weight of the path length against the integral of the squared curvature (0: minimum curvature)."""
    points: int | None = None
    """Grid points of the optimization along the centre line; None: `grid_points` (from the curvature)."""
    iterations: int = 4
    """Quadratic programs solved, each with the point spacing of the one before."""
    time_iterations: int = 2
    """Lines of the minimum-time line (`line: min-time`, `plan_min_time_line`) weighted by the profile along the
    line before."""
    steer_margin: float = 0.9
    """The line's curvature stays within this fraction of what the steering bound allows (the car steers
    neutrally, lf = lr: |kappa| <= |delta| / (lf + lr) = 0.996 1/m at |delta| = 0.249 rad)."""

    def __post_init__(self) -> None:
        if not self.margin >= 0 or not self.length_weight >= 0:
            raise ValueError("racing_line margin and length_weight must be >= 0")
        if (self.points is not None and self.points < 20) or self.iterations < 1 or self.time_iterations < 0:
            raise ValueError("racing_line needs points >= 20, iterations >= 1 and time_iterations >= 0")
        if not 0 < self.steer_margin <= 1:
            raise ValueError(f"racing_line steer_margin must be in (0, 1], got {self.steer_margin!r}")


MIN_POINTS = 200
"""Fewest grid points `grid_points` chooses."""
MAX_POINTS = 40000
"""Most grid points `grid_points` chooses (beyond, the planner refuses and says what to set)."""
GRID_TURN = 0.1
"""Largest heading change of the racing line between two grid points [rad] (at its curvature cap)."""
SAGITTA = 0.25
"""Largest sagitta of the track's tightest border curve over one grid step, as a fraction of the margin."""
FOLD = 0.5
"""On a track with widths the grid's offsets on the inside of a corner stay within this fraction of its radius."""
CONVERGED = 0.01
"""On a track with widths, QPs are solved beyond `iterations` (up to three times as many) until the line's
largest curvature through its points is within this fraction of the cap."""
MARGIN_TOLERANCE = 0.05
"""The check after planning accepts a line this fraction of the margin nearer to a border."""
CURVATURE_TOLERANCE = 0.1
"""The check after planning accepts a curvature this fraction above the cap (the spline between the grid points
rounds the line's curvature steps)."""


def grid_points(track: Track, settings: RacingLineSettings, kappa_max: float) -> int:
    """Grid points for the racing line of a track: `settings.points`, or the most of MIN_POINTS and what the
    curvature needs, a spacing ds with ds kappa_max <= GRID_TURN (the line at its cap) and ds^2 kappa / 8 <=
    SAGITTA margin (kappa the centre line's largest curvature plus that of the borders' offset). ValueError
    beyond MAX_POINTS, saying what to set."""
    if settings.points is not None:
        return settings.points
    left, right = track.widths_at(track.starts)
    kappa = np.abs(track.curvatures)
    inner = np.minimum(left, right)
    border = np.max(kappa / np.maximum(1.0 - kappa * inner, 0.1))  # the inner border's curvature
    ds = min(GRID_TURN / kappa_max, math.sqrt(8.0 * SAGITTA * max(settings.margin, 0.01) / max(border, 1e-9)))
    n = max(MIN_POINTS, math.ceil(track.length / ds))
    if n > MAX_POINTS:
        raise ValueError(f"the racing line of this {track.length:.0f} m track needs {n} grid points (spacing "
                         f"{ds:.3g} m for its curvature), more than {MAX_POINTS}: set racing_line.points (fewer "
                         "points, a coarser line) or a larger track scale")
    return n


def plan_racing_line(track: Track, settings: RacingLineSettings, kappa_max: float) -> RacingLine:
    """The racing line of a closed track (module docstring), checked (`check_line`); ValueError on an open track,
    a margin that leaves no room or a line that breaks the check, RuntimeError when the program has no solution
    (e.g. kappa_max below what the track needs)."""
    grid = _min_curvature(track, settings, kappa_max)
    line = line_through(track, grid.x, grid.y, grid.s)
    check_line(line, settings.margin, kappa_max, _hint(len(grid.s)))
    return line


def _hint(n: int) -> str:
    """What to set when a planned line of n grid points breaks its check."""
    return (f"set racing_line.points above {n}, a smaller margin or curvature cap (racing_line.steer_margin, "
            "profile.yaw_margin)")


class _Grid(NamedTuple):
    """A line planned on a grid of the centre line: the grid (progress s, points c, normals n), the offsets'
    bounds and the solution (offsets, points x, y)."""

    s: np.ndarray
    cx: np.ndarray
    cy: np.ndarray
    nx: np.ndarray
    ny: np.ndarray
    low: np.ndarray
    high: np.ndarray
    offset: np.ndarray
    x: np.ndarray
    y: np.ndarray


def _min_curvature(track: Track, settings: RacingLineSettings, kappa_max: float,
                   weights: tuple[np.ndarray, np.ndarray] | None = None, start: _Grid | None = None) -> _Grid:
    """The minimum curvature and length line's grid and offsets (module docstring), unchecked; `weights`: each grid
    point's weight of its squared curvature and of the length of the chord after it (None: 1); `start`: a line on
    the same grid whose spacing and normals the first program takes (then only the last `iterations` program is
    solved before the convergence test, not all of them: the start is near)."""
    import cvxpy as cp

    if not track.closed:
        raise ValueError("a racing line needs a closed track")
    n = grid_points(track, settings, kappa_max)
    ds = track.length / n
    s = np.arange(n) * ds
    if track.widths is None:
        room = track.half_width - settings.margin
        low = high = None
    else:
        left, right = track.widths_at(s)
        # inside a corner the normals meet at its centre of curvature: keep the grid short of it
        kappa = np.asarray(track.mean_curvature(s, ds), float)
        reach = FOLD / np.maximum(np.abs(kappa), 1e-9)
        low = -np.minimum(right - settings.margin, np.where(kappa < 0, reach, np.inf))
        high = np.minimum(left - settings.margin, np.where(kappa > 0, reach, np.inf))
        room = float(min(np.min(high), np.min(-low)))
    if not room > 0:
        raise ValueError(f"racing_line margin {settings.margin} m leaves no room on a track of half width "
                         f"{track.half_width} m" if track.widths is None else
                         f"racing_line margin {settings.margin} m leaves no room where the track is "
                         f"{settings.margin + room:.3g} m wide on one side")
    cx, cy, psi = track.centerline(s)
    nx, ny = -np.sin(psi), np.cos(psi)
    spacing = np.full(n, ds)
    offset = np.zeros(n)

    def d2(v):
        return cp.hstack([v[-1:], v[:-1]]) - 2 * v + cp.hstack([v[1:], v[:1]])

    def d1(v):
        return cp.hstack([v[1:], v[:1]]) - v

    # on a track with widths the curvature is that of the previous iterate's non-uniform spacing, along its normal
    along_line = track.widths is not None
    chord, mx, my, x, y = np.full(n, ds), nx, ny, cx, cy
    if start is not None:
        offset, x, y = start.offset, start.x, start.y
        chord, spacing, mx, my = _linearization(x, y)
    for iteration in range(settings.iterations - 1 if start is not None else 0,
                           settings.iterations * (3 if along_line else 1)):
        if iteration >= settings.iterations and _menger(x, y) <= kappa_max * (1.0 + CONVERGED):
            break
        var = cp.Variable(n)
        px, py = cx + cp.multiply(nx, var), cy + cp.multiply(ny, var)
        if along_line:
            kx, ky, normal_k = _curvature_along(px, py, chord, mx, my)
        else:
            inv2 = 1.0 / spacing ** 2
            kx, ky = cp.multiply(d2(px), inv2), cp.multiply(d2(py), inv2)
            normal_k = cp.multiply(nx, kx) + cp.multiply(ny, ky)
        if weights is None:
            cost = (cp.sum(cp.multiply(spacing, cp.square(kx) + cp.square(ky)))
                    + settings.length_weight * (cp.sum_squares(d1(px)) + cp.sum_squares(d1(py))) / ds)
        else:
            bend, run = weights
            cost = (cp.sum(cp.multiply(spacing * bend, cp.square(kx) + cp.square(ky)))
                    + settings.length_weight * cp.sum(cp.multiply(run, cp.square(d1(px)) + cp.square(d1(py)))) / ds)
        bounds = [cp.abs(var) <= room] if low is None else [var >= low, var <= high]
        problem = cp.Problem(cp.Minimize(cost), [*bounds, cp.abs(normal_k) <= kappa_max])
        problem.solve(solver="CLARABEL")
        if var.value is None or problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            raise RuntimeError(f"racing line not found (Clarabel: {problem.status}); the curvature cap "
                               f"{kappa_max:.3g} 1/m may be below what the track needs")
        offset = np.clip(var.value, -room, room) if low is None else np.clip(var.value, low, high)
        x, y = cx + nx * offset, cy + ny * offset
        chord, spacing, mx, my = _linearization(x, y)
    return _Grid(s, cx, cy, nx, ny, np.full(n, -room) if low is None else low,
                 np.full(n, room) if high is None else high, offset, x, y)


def _linearization(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Of a closed polyline: its chords (from each point to the next), the spacing at each point (the mean of its
    two chords) and its unit normals (to the left of the central differences)."""
    chord = np.hypot(np.diff(np.r_[x, x[0]]), np.diff(np.r_[y, y[0]]))
    spacing = 0.5 * (chord + np.r_[chord[-1], chord[:-1]])
    tx, ty = np.roll(x, -1) - np.roll(x, 1), np.roll(y, -1) - np.roll(y, 1)
    return chord, spacing, -ty / np.hypot(tx, ty), tx / np.hypot(tx, ty)


def _curvature_along(px, py, chord: np.ndarray, mx: np.ndarray, my: np.ndarray):
    """The curvature vector (kx, ky) of the closed polyline px, py (cvxpy expressions) with the chords `chord`
    of a previous iterate, 2 (D+ p / l+ - D- p / l-) / (l+ + l-), and its component along the normals m."""
    import cvxpy as cp

    ahead, behind = chord, np.r_[chord[-1], chord[:-1]]
    weight = 2.0 / (ahead + behind)
    kx, ky = (cp.multiply(weight, cp.multiply(cp.hstack([v[1:], v[:1]]) - v, 1.0 / ahead)
                          - cp.multiply(v - cp.hstack([v[-1:], v[:-1]]), 1.0 / behind))
              for v in (px, py))
    return kx, ky, cp.multiply(mx, kx) + cp.multiply(my, ky)


def _menger(x: np.ndarray, y: np.ndarray) -> float:
    """The largest curvature of the circles through three consecutive points of a closed polyline."""
    ax, ay = x - np.roll(x, 1), y - np.roll(y, 1)
    bx, by = np.roll(x, -1) - x, np.roll(y, -1) - y
    a, b, c = np.hypot(ax, ay), np.hypot(bx, by), np.hypot(ax + bx, ay + by)
    return float(np.max(np.abs(2.0 * (ax * by - ay * bx)) / (a * b * c)))


def line_through(track: Track, x: np.ndarray, y: np.ndarray, s: np.ndarray) -> RacingLine:
    """The closed line through points x, y (a periodic cubic spline over their chord length, tabulated every
    TABLE_STEP of its arc length) whose points lie near centre-line progress s (increasing from near 0, one lap)."""
    from scipy.interpolate import CubicSpline

    chord = np.hypot(np.diff(np.r_[x, x[0]]), np.diff(np.r_[y, y[0]]))
    knots = np.r_[0.0, np.cumsum(chord)]
    spline_x = CubicSpline(knots, np.r_[x, x[0]], bc_type="periodic")
    spline_y = CubicSpline(knots, np.r_[y, y[0]], bc_type="periodic")
    t = np.linspace(0.0, knots[-1], max(2, int(np.ceil(knots[-1] / TABLE_STEP))) + 1)
    px, py = spline_x(t), spline_y(t)
    dx, dy, ddx, ddy = spline_x(t, 1), spline_y(t, 1), spline_x(t, 2), spline_y(t, 2)
    speed = np.hypot(dx, dy)
    sigma = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])  # arc length
    heading = np.unwrap(np.arctan2(dy, dx))
    curvature = (dx * ddy - dy * ddx) / speed ** 3
    # centre progress of every table point: projected near the grid point it lies between
    centre_s, line_n, _ = track.project(px, py, heading, s_guess=np.interp(t, knots, np.r_[s, track.length]))
    centre_s = np.unwrap(centre_s, period=track.length)
    centre_s[-1] = centre_s[0] + track.length
    return RacingLine(track, sigma, centre_s - centre_s[0], line_n, heading, curvature)


def check_line(line: RacingLine, margin: float, kappa_max: float | None, hint: str) -> None:
    """ValueError naming the place (progress along the centre line, x, y) where a line comes nearer to a border
    than `margin` or is curved more than `kappa_max` (None: not checked), beyond MARGIN_TOLERANCE and
    CURVATURE_TOLERANCE; `hint` says what to set."""
    track = line.track
    left, right = track.widths_at(line.s)
    room = np.minimum(left - line.offset, right + line.offset)
    worst = int(np.argmin(room))
    if room[worst] < margin * (1.0 - MARGIN_TOLERANCE) - 1e-9:
        x, y, _ = track.centerline(line.s[worst])
        raise ValueError(f"the racing line comes {room[worst]:.3f} m from the {'left' if left[worst] - line.offset[worst] <= right[worst] + line.offset[worst] else 'right'} border at "
                         f"s = {line.s[worst] % track.length:.2f} m (x = {x:.2f}, y = {y:.2f} m), inside its margin "
                         f"{margin:g} m: {hint}")
    if kappa_max is not None:
        worst = int(np.argmax(np.abs(line.curvature)))
        if abs(line.curvature[worst]) > kappa_max * (1.0 + CURVATURE_TOLERANCE):
            x, y, _ = track.centerline(line.s[worst])
            raise ValueError(f"the racing line's curvature {abs(line.curvature[worst]):.3f} 1/m at s = "
                             f"{line.s[worst] % track.length:.2f} m (x = {x:.2f}, y = {y:.2f} m) is above its "
                             f"cap {kappa_max:.3g} 1/m: {hint}")


def load_line(path, track: Track, margin: float) -> RacingLine:
    """A racing line from a file of points (columns `x_m, y_m`, as `circuit.read_columns` reads them; in the
    coordinates of the track's centre-line file, or of the track for a track of segments), in the track's
    direction, checked to keep `margin` from the borders (`check_line`). ValueError if it does not or runs the
    other way round."""
    from testbench.reference.circuit import read_columns

    cols = read_columns(path, ("x_m", "y_m"))
    x, y = cols.values["x_m"], cols.values["y_m"]
    if track.placement is not None:
        x, y = track.placement.to_track(x, y)
    if len(x) > 1 and math.hypot(x[-1] - x[0], y[-1] - y[0]) < 1e-9:
        x, y = x[:-1], y[:-1]  # the loop's end written out
    if len(x) < 10 or np.any(np.hypot(np.diff(x), np.diff(y)) == 0):
        raise ValueError(f"{path}: a line needs at least 10 points, no two consecutive ones equal")
    start, _, _ = track.project(float(x[0]), float(y[0]), 0.0)
    progress, _, _ = track.project_trace(x, y, np.zeros(len(x)), start_s=start)
    lap = track.length
    if not 0.5 * lap < progress[-1] - progress[0] < 1.5 * lap:
        raise ValueError(f"{path}: the line does not go once round the track in its direction (it covers "
                         f"{(progress[-1] - progress[0]) / lap:.2f} laps)")
    wrapped = np.mod(progress, lap)
    first = int(np.argmin(wrapped))
    x, y = np.roll(x, -first), np.roll(y, -first)
    line = line_through(track, x, y, np.unwrap(np.roll(wrapped, -first), period=lap))
    check_line(line, margin, None, "set a smaller racing_line.margin or give a line inside the track")
    return line


TIME_BENDS = (2.0, 4.0, 8.0, 16.0)
"""The minimum-time line weighs a grid point's squared curvature by (v_cap / v)^b, v the profile's speed there
along the fastest line so far (curvature costs where the car is slowed), for each of these exponents b, and the
length after it by v_cap / v (its time per metre)."""


def plan_min_time_line(track: Track, settings: RacingLineSettings, profile: VelocityProfile, kappa_max: float,
                       kappa_steer: float) -> RacingLine:
    """The minimum-lap-time line of a closed track under `profile` (module docstring): the racing line and the
    minimum curvature line (length weight 0), each under the racing line's cap kappa_max (where the track allows
    it) and under the steering cap kappa_steer; then, `time_iterations` times, lines weighted by the profile along
    the fastest line so far (`TIME_BENDS`), until none is faster. The fastest in the profile's lap time, checked
    against kappa_steer: never slower than the racing or the minimum curvature line."""
    best: tuple[float, RacingLine, _Grid, RacingLineSettings, float] | None = None
    for kappa in sorted({kappa_max, kappa_steer}):
        for weight in sorted({settings.length_weight, 0.0}):
            kind = dataclasses.replace(settings, length_weight=weight)
            try:
                grid = _min_curvature(track, kind, kappa)
            except RuntimeError:  # the track needs more than this cap
                continue
            best = _faster(best, profile, track, grid, kind, kappa)
    if best is None:
        raise RuntimeError(f"minimum-time line not found: the steering cap {kappa_steer:.3g} 1/m is below what "
                           "the track needs")
    cap = profile.speed_margin * profile.v_max
    for _ in range(settings.time_iterations):
        time, _, grid, kind, kappa = best
        slow = cap / _grid_speeds(profile, grid.x, grid.y)
        for bend in TIME_BENDS:
            try:
                weighted = _min_curvature(track, kind, kappa, (slow ** bend, slow), start=grid)
            except RuntimeError:  # the solver gave up on these weights: the others remain
                continue
            best = _faster(best, profile, track, weighted, kind, kappa)
        if not best[0] < time:
            break
    check_line(best[1], settings.margin, kappa_steer, _hint(len(best[2].s)))
    return best[1]


def _faster(best: tuple[float, RacingLine, _Grid, RacingLineSettings, float] | None, profile: VelocityProfile,
            track: Track, grid: _Grid, kind: RacingLineSettings,
            kappa: float) -> tuple[float, RacingLine, _Grid, RacingLineSettings, float]:
    """The faster of `best` (lap time, line, grid, settings, cap) and the line through `grid`."""
    line = line_through(track, grid.x, grid.y, grid.s)
    time = _lap(profile, line)
    return best if best is not None and best[0] <= time else (time, line, grid, kind, kappa)


def _grid_speeds(profile: VelocityProfile, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The profile's speeds at the points of the closed polyline x, y (curvature through three points)."""
    ax, ay = x - np.roll(x, 1), y - np.roll(y, 1)
    bx, by = np.roll(x, -1) - x, np.roll(y, -1) - y
    a, b, c = np.hypot(ax, ay), np.hypot(bx, by), np.hypot(ax + bx, ay + by)
    kappa = np.abs(2.0 * (ax * by - ay * bx)) / (a * b * c)
    sigma = np.r_[0.0, np.cumsum(b)]
    return profile.build_on(sigma, np.r_[kappa, kappa[:1]], closed=True).v[:-1]


def _lap(profile: VelocityProfile, line: RacingLine) -> float:
    """The profile's lap time along a line."""
    return profile.build_on(line.sigma, np.abs(line.curvature), closed=True).lap_time
