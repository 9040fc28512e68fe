"""Tracks from centre-line files: points of the centre line with the track's width to the right and the left.

The format is the TUM racetrack database's (`x_m, y_m, w_tr_right_m, w_tr_left_m` per row, metres, a `#` header
line naming the columns allowed; the right and left widths are measured along the centre line's normal). The
file becomes a `Track` of short circular arcs, so every geometric operation of the bench (projection, lap
counting, the planner's tables) is the one of the segment tracks:

1. `scale` multiplies every length; a closed track (the default) is a loop from the last point back to the first.
2. Smoothing: a cubic smoothing spline through the points (scipy `splprep`, periodic on a closed track) whose
   points deviate from the file's by `smoothing` metres RMS (0: through every point).
3. Resampling: arcs between points of the spline at most `step` apart along it, and closer where it turns (at
   most `MAX_TURN` of heading change per arc); each arc has the heading change of the spline between its ends,
   so the headings at the joints are the spline's. On a closed track the arcs' lengths are then corrected by
   the least (relative) amount that closes the loop exactly.
4. Placement: the track starts at its first point, moved to the origin with heading +X (the plant's default
   pose; `Placement` maps file coordinates onto the track).
5. Widths: at each file point, the file's widths less the offset of the smoothed centre line (its point at the
   same spline parameter) along the file's normal, so they describe the same borders, also where a border's
   offset curve folds inside a tight corner; linear in progress between the points. A smoothed centre line that
   leaves the borders anywhere is refused, naming the place. Inside a corner the width is limited to `REACH` of
   the radius (the lateral error is measured along the normals, which meet at the centre of curvature).
6. A track that overlaps itself (`Track.overlap`: its centre line or borders crossing, a border inside another
   part of the track) is refused, naming both places.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from testbench.errors import InputError
from testbench.reference.track import Placement, Track, Widths
from testbench.yamlio import read_text

COLUMNS = ("x_m", "y_m", "w_tr_right_m", "w_tr_left_m")
"""The columns of a centre-line file, in this order unless a header line names them."""
MIN_POINTS = 10
"""Fewest points of a centre-line file."""
MAX_TURN = 0.05
"""Largest heading change of one arc of a file track [rad]."""
REACH = 0.9
"""The width inside a corner is at most this fraction of the centre line's radius there."""
DENSE = 20
"""Spline evaluations per file point when resampling."""


class Columns(NamedTuple):
    """Numeric columns of a text file by name, with the file line of each row (1-based)."""

    values: dict[str, np.ndarray]
    lines: np.ndarray


def read_columns(path: Path, names: tuple[str, ...]) -> Columns:
    """The columns `names` of a CSV file (`,` or `;` separated; `#` lines are comments, the last one before the
    data may name the columns; without names the first len(names) columns are taken in order). Input errors name
    the file and line."""
    text = read_text(path)
    header: list[str] | None = None
    rows: list[tuple[int, list[str]]] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        fields = [f.strip() for f in line.lstrip("#").replace(";", ",").split(",")]
        if line.startswith("#") or (not rows and header is None and not _numeric(fields[0])):
            if not rows and all(f and not _numeric(f) for f in fields):
                header = fields
            continue
        rows.append((number, fields))
    index = list(range(len(names)))
    if header is not None and any(n in header for n in names):
        missing = [n for n in names if n not in header]
        if missing:
            raise InputError(f"missing column(s) {', '.join(missing)} (header: {', '.join(header)}; needed: "
                             f"{', '.join(names)})", file=str(path))
        index = [header.index(n) for n in names]
    values = np.empty((len(rows), len(names)))
    for r, (number, fields) in enumerate(rows):
        if len(fields) <= max(index):
            raise InputError(f"expected {max(index) + 1} columns ({', '.join(names)}), got {len(fields)}",
                             file=str(path), line=number)
        try:
            values[r] = [float(fields[i]) for i in index]
        except ValueError:
            raise InputError(f"not a number in {fields!r}", file=str(path), line=number) from None
        if not np.all(np.isfinite(values[r])):
            bad = names[int(np.flatnonzero(~np.isfinite(values[r]))[0])]
            raise InputError(f"{bad} is not a finite number", file=str(path), line=number)
    return Columns({n: values[:, i] for i, n in enumerate(names)}, np.array([n for n, _ in rows], dtype=int))


def _numeric(field: str) -> bool:
    try:
        float(field)
    except ValueError:
        return False
    return True


def centreline_track(path: Path, scale: float = 1.0, closed: bool = True, smoothing: float | None = None,
                     step: float | None = None, name: str | None = None) -> Track:
    """The track of a centre-line file (module docstring). smoothing: RMS deviation [m] of the smoothed centre line
    from the file's points (default 1 % of the median track width); step: longest arc [m] (default half the
    median point spacing)."""
    from scipy.interpolate import splev, splprep

    where = str(path)
    cols = read_columns(path, COLUMNS)
    data = np.column_stack([cols.values[c] for c in COLUMNS]) * scale
    if len(data) < MIN_POINTS:
        raise InputError(f"a centre-line file needs at least {MIN_POINTS} points, this one has {len(data)}",
                         file=where)
    bad = np.flatnonzero(np.min(data[:, 2:], axis=1) <= 0)
    if len(bad):
        raise InputError("track widths must be positive", file=where, line=int(cols.lines[bad[0]]))
    if closed and math.hypot(*(data[-1, :2] - data[0, :2])) <= 1e-9 * float(np.ptp(data[:, :2])):
        data, cols = data[:-1], Columns(cols.values, cols.lines[:-1])  # the loop's end written out
    gaps = np.hypot(*np.diff(data[:, :2], axis=0).T)
    if np.any(gaps == 0):
        raise InputError("a point repeats the one before it", file=where, line=int(cols.lines[np.argmin(gaps) + 1]))
    width = np.median(data[:, 2] + data[:, 3])
    sigma = 0.01 * width if smoothing is None else float(smoothing)
    x, y = (np.r_[data[:, 0], data[0, 0]], np.r_[data[:, 1], data[0, 1]]) if closed else (data[:, 0], data[:, 1])
    try:
        tck, u_points = splprep([x, y], s=len(x) * sigma ** 2, per=int(closed), k=3, quiet=2)[:2]
    except (ValueError, TypeError) as exc:
        raise InputError(f"no smoothing spline through the centre line: {exc}", file=where) from None
    u = np.linspace(0.0, 1.0, DENSE * len(x) + 1)
    dx, dy = splev(u, tck, der=1)
    ddx, ddy = splev(u, tck, der=2)
    speed = np.hypot(dx, dy)
    arc = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(u))])
    kappa = (dx * ddy - dy * ddx) / speed ** 3
    longest = 0.5 * float(np.median(gaps)) if step is None else float(step)
    # knots uniform in "cost": one unit per `longest` metres or per MAX_TURN of heading change, whichever is more
    density = np.maximum(np.abs(kappa) / MAX_TURN, 1.0 / longest)
    cost = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(arc))])
    knots_u = np.interp(np.linspace(0.0, cost[-1], max(2, math.ceil(cost[-1]) + 1)), cost, u)
    kx, ky = splev(knots_u, tck)
    tx, ty = splev(knots_u, tck, der=1)
    heading = np.unwrap(np.arctan2(ty, tx))
    lengths = np.diff(np.interp(knots_u, u, arc))
    turns = np.diff(heading)
    if closed:
        turn = heading[-1] - heading[0]
        if abs(abs(turn) - 2 * math.pi) > 0.5:
            raise InputError(f"the closed centre line turns {turn / (2 * math.pi):.2f} times, not once: it crosses "
                             "itself (or set closed: false)", file=where)
        turns[-1] += np.sign(turn) * 2 * math.pi - turn  # the loop turns exactly once
        lengths = _closing_lengths(lengths, turns, heading[:-1])
    place = Placement(scale, float(kx[0]), float(ky[0]), float(heading[0]))
    track = Track(lengths, turns / lengths, float(np.min(data[:, 2:])), name or path.stem, placement=place)
    at = u_points[:len(data)]
    track = _with_widths(track, data, place, tuple(splev(at, tck)), np.interp(at, u, arc), closed, where)
    overlap = track.overlap()
    if overlap is not None:
        raise InputError(overlap, file=where)
    return track


def _closing_lengths(lengths: np.ndarray, turns: np.ndarray, start_heading: np.ndarray) -> np.ndarray:
    """Arc lengths that close the loop: the least change in the sum of squared relative changes that makes the
    arcs' displacements (each linear in its length at a fixed heading change) sum to zero."""
    mid = start_heading + 0.5 * turns
    unit = np.sinc(0.5 * turns / np.pi) * np.stack([np.cos(mid), np.sin(mid)])  # displacement per metre, (2, M)
    gap = unit @ lengths
    weight = lengths ** 2
    change = -weight * (unit.T @ np.linalg.solve((unit * weight) @ unit.T, gap))
    return lengths + change


def _with_widths(track: Track, data: np.ndarray, place: Placement, centre: tuple[np.ndarray, np.ndarray],
                 s: np.ndarray, closed: bool, where: str) -> Track:
    """The track with the file's borders as widths left and right of its centre line (module docstring, 5):
    each file point's widths less the offset, along the file's normal there, of the smoothed centre line's point
    at the same spline parameter (at progress s)."""
    cx, cy = place.to_track(data[:, 0] / place.scale, data[:, 1] / place.scale)
    px, py = place.to_track(centre[0] / place.scale, centre[1] / place.scale)
    points = np.column_stack([cx, cy])
    tangent = np.roll(points, -1, axis=0) - np.roll(points, 1, axis=0)
    if not closed:  # one-sided differences at the ends
        tangent[0], tangent[-1] = points[1] - points[0], points[-1] - points[-2]
    tangent /= np.hypot(*tangent.T)[:, None]
    offset = -(px - cx) * tangent[:, 1] + (py - cy) * tangent[:, 0]  # along the normal to the left
    left, right = data[:, 3] - offset, data[:, 2] + offset
    for side, values in (("left", left), ("right", right)):
        worst = int(np.argmin(values))
        if not values[worst] > 0:
            raise InputError(f"the smoothed centre line leaves the track's {side} border at s = {s[worst]:.2f} m "
                             f"(file point x = {data[worst, 0] / place.scale:g}, y = {data[worst, 1] / place.scale:g}; "
                             f"{-values[worst]:.3f} m outside): set a smaller smoothing", file=where)
    grid = np.append(track.starts, track.length)
    period = track.length if closed else None
    left, right = (np.interp(grid, *_sorted(s, w, period)) for w in (left, right))
    if closed:
        left[-1], right[-1] = left[0], right[0]
    # Frenet coordinates end at a corner's centre of curvature: the inner width stays short of its radius
    kappa = track.curvatures
    turn = np.maximum(np.r_[kappa, kappa[:1] if closed else kappa[-1:]], np.r_[kappa[-1:] if closed else kappa[:1], kappa])
    bend = np.minimum(np.r_[kappa, kappa[:1] if closed else kappa[-1:]], np.r_[kappa[-1:] if closed else kappa[:1], kappa])
    left = np.minimum(left, np.where(turn > 0, REACH / np.maximum(turn, 1e-12), np.inf))
    right = np.minimum(right, np.where(bend < 0, REACH / np.maximum(-bend, 1e-12), np.inf))
    half = float(min(left.min(), right.min()))
    return Track(track.lengths, track.curvatures, half, track.name, widths=Widths(grid, left, right),
                 placement=place)


def _sorted(s: np.ndarray, width: np.ndarray, period: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Progress and width ordered by progress, repeated a lap before and after on a closed track (for np.interp)."""
    order = np.argsort(s)
    s, width = s[order], width[order]
    if period is None:
        return s, width
    return np.concatenate([s - period, s, s + period]), np.tile(width, 3)
