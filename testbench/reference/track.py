"""Race tracks: a centre line of straights and circular arcs, exact geometry, projection of poses, lap counting.

A track is a list of (length, curvature) segments from the start line (curvature 0 = straight, > 0 = left turn)
and a half width. The start line is at the origin with heading +X (the plant's default initial pose). The centre
line is integrated in closed form (arcs are exact circles), so the shipped tracks close to round-off.

Frenet coordinates of a pose: progress s along the centre line (in [0, length) on a closed track), lateral error
e_y (positive to the LEFT of the centre line) and heading error e_psi = psi - psi_track(s), wrapped to [-pi, pi).
The projection is the exact nearest point per segment (closed form for lines and arcs). With a guess of s (the
previous step's s) only the part of the track within `window` of the guess is searched: cheap, and unambiguous
where the track comes close to itself.

Scalars (a planner's one pose per step) take plain-float paths of the same formulas (`heading`, `curvature`,
`mean_curvature`, `project` with a guess), much cheaper than the vectorized numpy code for one element
(docs/performance.md) and equal to it within round-off.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, overload

import numba
import numpy as np

from testbench.errors import InputError
from testbench.kernelcache import note_compiling
from testbench.resources import package_path

note_compiling(__file__)  # before numba compiles (or loads) this module's kernels

CLOSE_TOL = 1e-3
"""A track is closed when its end meets its start within this distance [m] and heading [rad]."""
OVERLAP_SAMPLES = 2000
"""`Track.overlap` samples the centre line and the borders at least this many times per lap."""
OVERLAP_TOLERANCE = 0.05
"""`Track.overlap` accepts a border this fraction of another part's width inside it."""
LOCAL_FOLD = 2.0
"""`Track.overlap` ignores a border crossing itself or the other border within this many track widths (left plus
right) of progress."""
PROJECT_WINDOW = 1.0
"""Half length [m] of the stretch of track searched around a guess of s by `Track.project`."""


def search_window(driven: float, base: float = PROJECT_WINDOW) -> float:
    """Half length [m] of the stretch searched around the last progress when the car drove `driven` metres since:
    `base`, or twice that distance when it is farther (a full-size car at speed drives past `base` in one step)."""
    return max(base, 2.0 * driven)

_TWO_PI = 2.0 * np.pi
_HALF_PI = 0.5 * math.pi


_BLOCK_POINTS = 256
"""Points projected at once by `Track._nearest` (at most)."""
_BLOCK_CANDIDATES = 1 << 16
"""(point, segment) pairs evaluated at once by `Track._nearest` (unless one point alone has more)."""

_SCALAR = (float, int)
"""Types that take the plain-float paths (numpy's float64 is a float)."""


def shipped_tracks() -> Path:
    """The folder of the shipped tracks: `<name>.yaml` (`l_shape`, `oval`)."""
    return package_path("testbench.reference", "tracks")


@numba.njit("f8(f8)", cache=True, nogil=True)
def _wrap_angle1(a: float) -> float:
    """`wrap_angle` of one float (compiled: `_nearest_point` calls it too)."""
    return (a + math.pi) % _TWO_PI - math.pi


@overload
def wrap_angle(a: float) -> float:
    ...


@overload
def wrap_angle(a: np.ndarray) -> np.ndarray:
    ...


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % _TWO_PI - np.pi


@dataclass(frozen=True, eq=False)
class Track:
    """A track of straights and arcs; build it with `Track.from_segments` or `Track.load`."""

    lengths: np.ndarray
    """Segment lengths [m], (M,)."""
    curvatures: np.ndarray
    """Segment curvatures [1/m], (M,); > 0 turns left."""
    half_width: float
    """Half the track width [m]: |e_y| >= half_width is off the track (with `widths`: the narrowest width)."""
    name: str = "track"
    widths: Widths | None = None
    """Widths left and right of the centre line along it (a centre-line file); None: `half_width` on both sides."""
    placement: Placement | None = None
    """Where a centre-line file's coordinates lie on the track (None: a track of segments)."""
    starts: np.ndarray = field(init=False, repr=False)
    """Progress at the start of each segment [m], (M,)."""
    poses: np.ndarray = field(init=False, repr=False)
    """Centre-line pose [X, Y, psi] at the start of each segment and at the end of the track, (M + 1, 3)."""
    length: float = field(init=False)
    """Total centre-line length [m]."""
    closed: bool = field(init=False)
    """The centre line ends where it starts, with the same heading (within CLOSE_TOL): a loop with laps."""
    _geometry: _Geometry = field(init=False, repr=False)
    _segments: tuple[_Segment, ...] = field(init=False, repr=False)
    _start_list: list[float] = field(init=False, repr=False)
    _heads: list[tuple[float, float, float]] = field(init=False, repr=False)
    """(start, start heading, curvature) per segment, for `heading` of one float."""
    _turn: float = field(init=False, repr=False)
    """Heading change over the whole centre line [rad] (2 pi for a closed loop turning left)."""
    _laps: tuple[np.ndarray, np.ndarray, np.ndarray] = field(init=False, repr=False)
    """The windowed search's candidates over the lap shifts -1, 0, 1 (closed) or 0: unwrapped starts, ends and
    the segments' constants (`_LAP_COLUMNS`), in order."""

    def __post_init__(self) -> None:
        starts = np.concatenate([[0.0], np.cumsum(self.lengths)])
        poses = np.zeros((len(self.lengths) + 1, 3))
        for i, (length, kappa) in enumerate(zip(self.lengths, self.curvatures)):
            poses[i + 1] = _advance(poses[i], length, kappa)
        object.__setattr__(self, "starts", starts[:-1])
        object.__setattr__(self, "length", float(starts[-1]))
        object.__setattr__(self, "poses", poses)
        object.__setattr__(self, "_geometry", _Geometry.of(poses[:-1], self.curvatures))
        object.__setattr__(self, "_segments", _Segment.of(self._geometry, starts[:-1], self.lengths, self.curvatures))
        object.__setattr__(self, "_start_list", starts[:-1].tolist())
        object.__setattr__(self, "_heads", [(seg.start, seg.psi0, seg.kappa) for seg in self._segments])
        object.__setattr__(self, "_turn", float(poses[-1, 2]))
        gap, heading = self.closure_error()
        object.__setattr__(self, "closed", bool(gap <= CLOSE_TOL and heading <= CLOSE_TOL))
        shifts = (-1.0, 0.0, 1.0) if self.closed else (0.0,)
        laps = [(seg.start + self.length * shift, seg) for shift in shifts for seg in self._segments]
        columns = np.array([[getattr(seg, c) for c in _LAP_COLUMNS] for _, seg in laps], dtype=float)
        starts = np.array([a for a, _ in laps])
        object.__setattr__(self, "_laps", (starts, starts + columns[:, 0], columns))  # column 0: the length

    @classmethod
    def from_segments(cls, segments: Sequence[Sequence[float]], half_width: float, name: str = "track") -> Track:
        """A track from [(length, curvature), ...] (lengths > 0, arcs of at most one full turn)."""
        seg = np.asarray(segments, dtype=float)
        if seg.ndim != 2 or seg.shape[1] != 2 or len(seg) == 0:
            raise ValueError("segments must be a non-empty list of [length, curvature] pairs")
        if not np.all(np.isfinite(seg)) or np.any(seg[:, 0] <= 0):
            raise ValueError("segment lengths must be positive and curvatures finite")
        if np.any(np.abs(seg[:, 0] * seg[:, 1]) > _TWO_PI + 1e-9):
            raise ValueError("an arc segment may turn at most one full circle")
        if not (np.isfinite(half_width) and half_width > 0):
            raise ValueError("half_width must be positive")
        return cls(seg[:, 0].copy(), seg[:, 1].copy(), float(half_width), name)

    @classmethod
    def from_mapping(cls, data: Any, source: str = "<mapping>", where: str = "track") -> Track:
        """A track from `{segments: [[length, curvature], ...], half_width: m, name: str}` (YAML data)."""
        if not isinstance(data, Mapping) or "segments" not in data or "half_width" not in data:
            raise InputError("a track needs 'segments' ([[length, curvature], ...]) and 'half_width'",
                             file=source, key=where)
        unknown = sorted(set(data) - {"segments", "half_width", "name"})
        if unknown:
            raise InputError(f"unknown track key {unknown[0]!r}; allowed: half_width, name, segments",
                             file=source, key=".".join(filter(None, (where, unknown[0]))))
        try:
            track = cls.from_segments(data["segments"], data["half_width"], str(data.get("name", "track")))
        except (TypeError, ValueError) as exc:
            raise InputError(f"bad track: {exc}", file=source, key=where) from None
        overlap = track.overlap()
        if overlap is not None:
            raise InputError(f"bad track: {overlap}", file=source, key=".".join(filter(None, (where, "segments"))))
        return track

    @staticmethod
    def find(name_or_path: str | Path, base_dir: Path | None = None) -> Path:
        """The file of a shipped track's name or of a track file path (relative to `base_dir`)."""
        shipped = shipped_tracks() / f"{name_or_path}.yaml"
        if isinstance(name_or_path, str) and "/" not in name_or_path and shipped.is_file():
            return shipped
        path = Path(name_or_path)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not path.is_file():
            known = ", ".join(sorted(p.stem for p in shipped_tracks().glob("*.yaml")))
            raise InputError(f"track not found: {name_or_path!s} (shipped tracks: {known})", file=str(path))
        return path

    @classmethod
    def load(cls, name_or_path: str | Path, base_dir: Path | None = None) -> Track:
        """A shipped track by name (`l_shape`, `oval`) or a YAML track file (relative to `base_dir`)."""
        from testbench.yamlio import load_yaml

        path = cls.find(name_or_path, base_dir)
        data, _ = load_yaml(path)
        if isinstance(data, Mapping) and "name" not in data:
            data = {**data, "name": path.stem}
        return cls.from_mapping(data, source=str(path), where="")

    # ------------------------------------------------------------------------------------------- geometry

    def closure_error(self) -> tuple[float, float]:
        """Distance [m] and wrapped heading difference [rad] between the end and the start of the centre line."""
        end = self.poses[-1]
        return float(np.hypot(end[0], end[1])), float(np.abs(wrap_angle(end[2])))

    @overload
    def wrap(self, s: float) -> float:
        ...

    @overload
    def wrap(self, s: np.ndarray) -> np.ndarray:
        ...

    def wrap(self, s: np.ndarray | float) -> np.ndarray | float:
        """Progress mapped into [0, length) on a closed track, clipped to [0, length] on an open one."""
        if isinstance(s, _SCALAR):
            return self._wrap1(s)
        return np.mod(s, self.length) if self.closed else np.clip(s, 0.0, self.length)

    def _segment(self, s: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self.starts, s, side="right") - 1, 0, len(self.lengths) - 1)

    def _wrap1(self, s: float) -> float:
        return s % self.length if self.closed else min(max(s, 0.0), self.length)

    def _segment1(self, wrapped: float) -> _Segment:
        """The segment holding one wrapped progress value (`_segment` for a float)."""
        i = bisect_right(self._start_list, wrapped) - 1
        return self._segments[min(max(i, 0), len(self._segments) - 1)]

    def curvature(self, s: np.ndarray | float) -> np.ndarray | float:
        """Curvature at progress s [1/m] (piecewise constant; a segment's own value from its start on)."""
        if isinstance(s, _SCALAR):
            return self._segment1(self._wrap1(s)).kappa
        s = np.asarray(self.wrap(s), dtype=float)
        out = self.curvatures[self._segment(s)]
        return float(out) if out.ndim == 0 else out

    def heading(self, s: np.ndarray | float) -> np.ndarray | float:
        """Centre-line heading at progress s, continuous over laps on a closed track (+ the lap's turn per lap)."""
        if isinstance(s, _SCALAR):
            return self._heading1(s)
        s = np.asarray(s, dtype=float)
        wrapped = self.wrap(s)
        i = self._segment(wrapped)
        psi = self.poses[i, 2] + self.curvatures[i] * (wrapped - self.starts[i])
        if self.closed:
            psi = psi + np.floor(s / self.length) * self.poses[-1, 2]
        return float(psi) if psi.ndim == 0 else psi

    def _heading1(self, s: float) -> float:
        length = self.length
        if self.closed:
            try:
                wrapped, laps = s % length, math.floor(s / length) * self._turn
            except (ValueError, OverflowError):  # s is NaN or infinite: so is the heading
                return math.nan
        else:
            wrapped, laps = min(max(s, 0.0), length), 0.0
        start, psi0, kappa = self._heads[bisect_right(self._start_list, wrapped) - 1]  # wrapped >= 0 = starts[0]
        return psi0 + kappa * (wrapped - start) + laps

    def mean_curvature(self, s: np.ndarray | float, width: np.ndarray | float) -> np.ndarray | float:
        """Curvature averaged over [s - width/2, s + width/2] (exact: the heading change over the width).

        A moving average of the piecewise constant curvature: where it steps it ramps over `width` instead,
        centred on the step, as a car that needs time to steer drives it. width 0 gives `curvature(s)`."""
        if isinstance(s, _SCALAR) and isinstance(width, _SCALAR):
            if width > 1e-9:
                return (self._heading1(s + 0.5 * width) - self._heading1(s - 0.5 * width)) / width
            return self._segment1(self._wrap1(s)).kappa
        s, width = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(width, dtype=float))
        wide = width > 1e-9
        w = np.where(wide, width, 1.0)
        mean = (np.asarray(self.heading(s + 0.5 * w)) - self.heading(s - 0.5 * w)) / w
        out = np.where(wide, mean, self.curvature(s))
        return float(out) if out.ndim == 0 else out

    def centerline(self, s: np.ndarray | float) -> tuple[Any, Any, Any]:
        """Centre-line pose (X, Y, psi) at progress s (psi continuous along the track, not wrapped)."""
        s = np.asarray(self.wrap(s), dtype=float)
        i = self._segment(s)
        pose = _advance(self.poses[i], s - self.starts[i], self.curvatures[i])
        if pose.ndim == 1:
            return float(pose[0]), float(pose[1]), float(pose[2])
        return pose[..., 0], pose[..., 1], pose[..., 2]

    def widths_at(self, s: np.ndarray | float) -> tuple[Any, Any]:
        """Widths of the track left and right of the centre line at progress s [m] (e_y >= left or -e_y >= right
        is off the track)."""
        if self.widths is None:
            if isinstance(s, _SCALAR):
                return self.half_width, self.half_width
            full = np.full(np.shape(s), self.half_width)
            return full, full.copy()
        grid, left, right = self.widths
        wrapped = self.wrap(s)
        return np.interp(wrapped, grid, left), np.interp(wrapped, grid, right)

    def borders(self, ds: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
        """Left and right borders as (n, 2) arrays of points, every ds metres, for plotting."""
        return self.borders_at(np.linspace(0.0, self.length, max(2, int(np.ceil(self.length / ds)) + 1)))

    def borders_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Left and right border points at progress s, (n, 2) each."""
        x, y, psi = self.centerline(s)
        left, right = self.widths_at(s)
        normal = np.column_stack([-np.sin(psi), np.cos(psi)])
        centre = np.column_stack([x, y])
        return centre + left[:, None] * normal, centre - right[:, None] * normal

    def overlap(self) -> str | None:
        """Where the track overlaps itself, or None: the first crossing of the centre line with itself, else of a
        border with itself or the other border (a loop that crosses itself, a closed line that turns more than
        once, borders wider than a corner's radius or that reach another part of the track). The polylines are
        sampled at least `OVERLAP_SAMPLES` times per lap and at least every quarter of the narrowest width; two
        crossing segments have midpoints within the longest segment of each other (scipy's cKDTree finds them)."""
        from scipy.spatial import cKDTree

        narrowest = min(self.half_width, *(np.min(w) for w in self.widths[1:])) if self.widths else self.half_width
        ds = min(self.length / OVERLAP_SAMPLES, 0.25 * narrowest) if narrowest > 0 else self.length / OVERLAP_SAMPLES
        s = np.linspace(0.0, self.length, max(3, int(np.ceil(self.length / ds))) + 1)
        x, y, _ = self.centerline(s)
        left, right = self.borders_at(s)
        left_w, right_w = self.widths_at(s)
        named = [("centre line", np.column_stack([x, y])), ("left border", left), ("right border", right)]
        # a border's own local fold inside a tight corner (the normals' envelope, within a few widths of progress)
        # is the Frenet frame's, not a second part of the track: a border crossing counts beyond LOCAL_FOLD widths
        local = LOCAL_FOLD * (left_w + right_w)
        for first, second in ((0, 0), (1, 1), (2, 2), (1, 2)):
            reach = None if first == 0 else local
            hit = _crossing(named[first][1], named[second][1], same=first == second, closed=self.closed, s=s,
                            period=self.length if self.closed else None, local=reach)
            if hit is not None:
                at = np.interp(hit[:2], np.arange(len(s)), s)
                what = (f"the {named[first][0]} crosses itself" if first == second
                        else "the left border crosses the right border")
                return (f"{what} at s = {at[0]:.2f} m and s = {at[1]:.2f} m of the centre line "
                        f"({self._place(*hit[2])}): the track overlaps itself")
        # borders that do not cross but run inside another part of the track (two straights of a hairpin nearer
        # than their widths): a border point within the widths of a centre point far away in progress
        tangent = np.column_stack([np.gradient(x, s), np.gradient(y, s)])
        tangent /= np.hypot(*tangent.T)[:, None]
        centre = named[0][1]
        for side, border in (("left", left), ("right", right)):
            near = cKDTree(border).sparse_distance_matrix(cKDTree(centre), float(np.max(left_w + right_w)),
                                                          output_type="ndarray")
            i, j = near["i"].astype(int), near["j"].astype(int)
            gap = np.abs(s[i] - s[j])
            if self.closed:
                gap = np.minimum(gap, self.length - gap)
            d = border[i] - centre[j]
            along = d[:, 0] * tangent[j, 0] + d[:, 1] * tangent[j, 1]
            lateral = -d[:, 0] * tangent[j, 1] + d[:, 1] * tangent[j, 0]
            inside = ((gap > np.maximum(local[i], local[j])) & (np.abs(along) <= ds)
                      & (lateral < left_w[j] * (1 - OVERLAP_TOLERANCE))
                      & (lateral > -right_w[j] * (1 - OVERLAP_TOLERANCE)))
            if np.any(inside):
                k = int(np.flatnonzero(inside)[0])
                return (f"the {side} border at s = {s[i[k]]:.2f} m runs inside the track at s = {s[j[k]]:.2f} m of "
                        f"the centre line ({self._place(*border[i[k]])}): the track overlaps itself")
        return None

    def _place(self, x: float, y: float) -> str:
        """A point of the track for a message: in the coordinates of its centre-line file if it has one."""
        if self.placement is None:
            return f"x = {x:.6g}, y = {y:.6g} on the track"
        fx, fy = self.placement.to_file(x, y)
        return f"x = {float(fx):.6g}, y = {float(fy):.6g} in the file"

    # ----------------------------------------------------------------------------------------- projection

    def project(self, X: Any, Y: Any, psi: Any, s_guess: Any = None,
                window: float = PROJECT_WINDOW) -> tuple[Any, Any, Any]:
        """Frenet coordinates (s, e_y, e_psi) of pose(s): the nearest centre-line point.

        Scalars give floats; arrays (broadcast together, also with an array `s_guess`) give arrays. Without a
        guess the whole track is searched; with one, only progress within `window` of it.
        """
        if (isinstance(s_guess, _SCALAR) and isinstance(X, _SCALAR) and isinstance(Y, _SCALAR)
                and isinstance(psi, _SCALAR) and 2 * window < self.length):
            guess = self._wrap1(s_guess)
            found = self._nearest1(X, Y, guess - window, guess + window)
            if found is not None:
                return found[0], found[1], _wrap_angle1(psi - found[2])
        X, Y, psi = np.broadcast_arrays(np.asarray(X, float), np.asarray(Y, float), np.asarray(psi, float))
        shape = X.shape
        x, y = X.reshape(-1), Y.reshape(-1)
        if s_guess is None or 2 * window >= self.length:
            s, ey, track_psi = self._nearest(x, y, None)
        else:
            guesses = np.broadcast_to(np.asarray(s_guess, float), shape).reshape(-1)
            s, ey, track_psi = self._nearest(x, y, self.wrap(guesses) + np.array([[-window], [window]]))
        epsi = wrap_angle(psi.reshape(-1) - track_psi)
        if not shape:
            return float(s[0]), float(ey[0]), float(epsi[0])
        return s.reshape(shape), ey.reshape(shape), epsi.reshape(shape)

    def _nearest(self, x: np.ndarray, y: np.ndarray, bounds: np.ndarray | None) -> tuple[np.ndarray, ...]:
        """Nearest point per (point, candidate segment) in closed form, then the best one per point.

        bounds (2, N): the searched progress interval per point (unwrapped; None = the whole track). The
        candidates are the segments of the lap shifts -1, 0, 1 (closed, with bounds) or 0 (`_laps`) that overlap
        the intervals of a block of points: the points are taken in the order of their intervals, in blocks of
        at most `_BLOCK_CANDIDATES` (point, candidate) pairs, so time and memory grow with the number of points
        and the segments each interval covers, not with their product."""
        starts, ends, _ = self._laps
        n_seg = len(self.lengths)
        if bounds is None:
            zero = n_seg if self.closed else 0  # the lap shift 0
            spans = np.array([[zero], [zero + n_seg]]) + np.zeros((2, len(x)), dtype=int)
        else:
            spans = np.stack([np.maximum(np.searchsorted(ends, bounds[0], side="left") - 1, 0),
                              np.minimum(np.searchsorted(starts, bounds[1], side="right") + 1, len(starts))])
        order = np.argsort(spans[0], kind="stable")
        out = np.empty((3, len(x)))
        i = 0
        while i < len(order):
            n = min(len(order) - i, _BLOCK_POINTS)
            while True:
                rows = order[i:i + n]
                first, stop = int(spans[0, rows].min()), int(spans[1, rows].max())
                if n == 1 or n * (stop - first) <= _BLOCK_CANDIDATES:
                    break
                n //= 2
            out[:, rows] = self._nearest_block(x[rows], y[rows], None if bounds is None else bounds[:, rows],
                                               np.arange(first, max(stop, first + 1)))
            i += n
        return self.wrap(out[0]), out[1], out[2]

    def _nearest_block(self, x: np.ndarray, y: np.ndarray, bounds: np.ndarray | None,
                       candidates: np.ndarray) -> np.ndarray:
        """`_nearest` of a block of points over the candidate lap segments (indices into `_laps`): (3, N) rows of
        progress (unwrapped), e_y and the track heading."""
        g = self._geometry
        k = candidates % len(self.lengths)
        start = self._laps[0][candidates]
        if bounds is None:
            lo, hi = np.zeros((1, 1)), self.lengths[k][None, :]
        else:
            lo = np.maximum(bounds[0][:, None] - start, 0.0)
            hi = np.minimum(bounds[1][:, None] - start, self.lengths[k])
        dx, dy = x[:, None] - g.x0[k], y[:, None] - g.y0[k]
        arc, radius = g.arc[k], g.radius[k]
        # straight: foot point along the tangent; arc: angle of the point seen from the circle's centre
        theta = np.mod(g.sigma[k] * (np.arctan2(dy - g.cy[k], dx - g.cx[k]) - g.psi0[k]) + np.pi / 2, _TWO_PI)
        free = np.where(arc, theta * radius, dx * g.c0[k] + dy * g.s0[k])
        inside = (free >= lo) & (free <= hi)
        # outside the searched interval: the end that is nearer (circularly, on an arc)
        gap_lo, gap_hi = free - lo, free - hi
        gap_lo = np.where(arc, wrap_angle(gap_lo / radius), gap_lo)
        gap_hi = np.where(arc, wrap_angle(gap_hi / radius), gap_hi)
        t = np.where(inside, free, np.where(np.abs(gap_lo) <= np.abs(gap_hi), lo, hi))
        pose = _advance(self.poses[:-1][k], t, self.curvatures[k])
        ex, ey = x[:, None] - pose[..., 0], y[:, None] - pose[..., 1]
        dist2 = np.where(lo <= hi, ex**2 + ey**2, np.inf)
        best = np.argmin(dist2, axis=1)
        rows = np.arange(len(x))
        s, psi, ex, ey = (start + t)[rows, best], pose[rows, best, 2], ex[rows, best], ey[rows, best]
        return np.stack([s, -ex * np.sin(psi) + ey * np.cos(psi), psi])

    def _nearest1(self, x: float, y: float, lo_s: float, hi_s: float) -> tuple[float, float, float] | None:
        """`_nearest` of one point, searched over progress [lo_s, hi_s] (unwrapped): (s, e_y, track heading), or
        None if no segment lies in the interval (compiled: `_nearest_point`)."""
        found, s, ey, psi = _nearest_point(x, y, lo_s, hi_s, *self._laps)
        return (self._wrap1(s), ey, psi) if found else None

    # --------------------------------------------------------------------------------------- progress, laps

    def project_trace(self, X: np.ndarray, Y: np.ndarray, psi: np.ndarray,
                      start_s: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Frenet coordinates along a trace of poses: (unwrapped progress, e_y, e_psi), each step projected near
        the progress before it. On a closed track the progress starts near `start_s` (within half a lap) and
        grows by `length` per lap.

        The trace is cut into blocks of at most window/2 of driven distance; each block is projected at once
        with the progress just before it as the guess (what the planner does step by step, but vectorized). The
        window is `PROJECT_WINDOW`, or twice the longest step where the car drives farther in one (a full-size
        car at speed)."""
        X, Y, psi = (np.asarray(a, float) for a in (X, Y, psi))
        steps = np.hypot(np.diff(X), np.diff(Y))
        driven = np.concatenate([[0.0], np.cumsum(steps)])
        window = search_window(float(steps.max())) if steps.size else PROJECT_WINDOW
        cuts = np.flatnonzero(np.diff(np.floor(driven / (0.5 * window)))) + 1
        out = np.empty((3, len(X)))
        prev, half = float(start_s), 0.5 * self.length
        for rows in np.split(np.arange(len(X)), cuts) if len(X) else ():
            s, out[1, rows], out[2, rows] = self.project(X[rows], Y[rows], psi[rows], s_guess=prev, window=window)
            out[0, rows] = prev + (s - prev + half) % self.length - half if self.closed else s
            prev = float(out[0, rows[-1]])
        return out[0], out[1], out[2]

    def laps(self, time: np.ndarray, progress: np.ndarray) -> list[float]:
        """Lap times [s]: lap k completes when the unwrapped progress first passes k * length (k = 1, 2, ...),
        the crossing time interpolated between steps; the first lap is counted from time[0]."""
        return self.sectors(time, progress, ())[0]

    def sectors(self, time: np.ndarray, progress: np.ndarray,
                boundaries: Sequence[float]) -> tuple[list[float], list[float]]:
        """Lap times and sector times [s] of the completed laps: sector boundaries at progress `boundaries`
        (0 < b < length, ascending) and the start line s = 0; each crossing is the first time the unwrapped
        progress passes it, interpolated between steps; the first lap and sector start at time[0]. Sector times
        are lap by lap, len(boundaries) + 1 per completed lap."""
        time, progress = np.asarray(time, float), np.asarray(progress, float)
        if not self.closed or len(time) < 2:
            return [], []
        reached = np.maximum.accumulate(progress)
        first, last = np.floor(reached[[0, -1]] / self.length).astype(int)
        laps = self.length * np.arange(max(first, 0) + 1, last + 1)
        marks = np.sort(np.concatenate([laps, (laps[:, None] - self.length + np.asarray(boundaries, float)).ravel()]))
        marks = marks[marks > reached[0]]
        idx = np.searchsorted(reached, marks, side="left")  # >= 1: reached[0] < every mark
        p0, p1 = reached[idx - 1], reached[idx]
        t_cross = time[idx - 1] + (marks - p0) / (p1 - p0) * (time[idx] - time[idx - 1])
        at_lap = np.isin(marks, laps)
        lap_times = np.diff(np.concatenate([[time[0]], t_cross[at_lap]])).tolist()
        done = len(lap_times) * (len(boundaries) + 1)
        sector_times = np.diff(np.concatenate([[time[0]], t_cross]))[:done].tolist() if boundaries else []
        return lap_times, sector_times


class _Geometry(NamedTuple):
    """Per-segment constants of the projection, (M,) each: start pose, tangent, arc centre (relative), radius."""

    x0: np.ndarray
    y0: np.ndarray
    psi0: np.ndarray
    c0: np.ndarray
    s0: np.ndarray
    arc: np.ndarray
    sigma: np.ndarray
    radius: np.ndarray
    cx: np.ndarray
    cy: np.ndarray

    @classmethod
    def of(cls, starts: np.ndarray, kappa: np.ndarray) -> _Geometry:
        arc = kappa != 0.0
        k = np.where(arc, kappa, 1.0)
        c0, s0 = np.cos(starts[:, 2]), np.sin(starts[:, 2])
        return cls(starts[:, 0], starts[:, 1], starts[:, 2], c0, s0, arc, np.sign(kappa), np.abs(1.0 / k),
                   -s0 / k, c0 / k)


class Widths(NamedTuple):
    """A track's widths left and right of its centre line at progress grid s (from 0 to the length), linear
    between."""

    s: np.ndarray
    left: np.ndarray
    right: np.ndarray


class Placement(NamedTuple):
    """How a centre-line file lies on its track: file coordinates times `scale`, moved so that the point (x0, y0)
    (scaled) is the origin and heading psi0 is +X."""

    scale: float
    x0: float
    y0: float
    psi0: float

    def to_track(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Track coordinates of file coordinates x, y (unscaled)."""
        dx, dy = self.scale * np.asarray(x, float) - self.x0, self.scale * np.asarray(y, float) - self.y0
        c, s = math.cos(self.psi0), math.sin(self.psi0)
        return c * dx + s * dy, -s * dx + c * dy

    def to_file(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """File coordinates (unscaled) of track coordinates x, y: the inverse of `to_track`."""
        c, s = math.cos(self.psi0), math.sin(self.psi0)
        x, y = np.asarray(x, float), np.asarray(y, float)
        return (c * x - s * y + self.x0) / self.scale, (s * x + c * y + self.y0) / self.scale


class _Segment(NamedTuple):
    """One segment's constants as plain floats, for the scalar paths (see `_Geometry`)."""

    start: float
    length: float
    kappa: float
    x0: float
    y0: float
    psi0: float
    c0: float
    s0: float
    arc: bool
    sigma: float
    radius: float
    cx: float
    cy: float

    @classmethod
    def of(cls, g: _Geometry, starts: np.ndarray, lengths: np.ndarray, kappa: np.ndarray) -> tuple[_Segment, ...]:
        columns = (starts, lengths, kappa, g.x0, g.y0, g.psi0, g.c0, g.s0, g.arc, g.sigma, g.radius, g.cx, g.cy)
        return tuple(cls(*row) for row in zip(*(np.asarray(c).tolist() for c in columns)))


_LAP_COLUMNS = ("length", "kappa", "x0", "y0", "psi0", "c0", "s0", "arc", "sigma", "radius", "cx", "cy")


@numba.njit("Tuple((b1, f8, f8, f8))(f8, f8, f8, f8, f8[:], f8[:], f8[:, :])", cache=True, nogil=True)
def _nearest_point(x: float, y: float, lo_s: float, hi_s: float, starts: np.ndarray, ends: np.ndarray,
                   segs: np.ndarray) -> tuple[bool, float, float, float]:
    """`Track._nearest` of one point over progress [lo_s, hi_s]: (found, unwrapped s, e_y, track heading). The same
    candidates in the same order (lap shift, then segment; the first of equal distances wins) as the vectorized
    search, but only those near the interval are visited (segments in `_LAP_COLUMNS` order)."""
    best_d2, best_s, best_ex, best_ey, best_psi = math.inf, 0.0, 0.0, 0.0, 0.0
    found = False
    first = max(int(np.searchsorted(ends, lo_s, side="left")) - 1, 0)
    stop = min(np.searchsorted(starts, hi_s, side="right") + 1, starts.shape[0])
    for k in range(first, stop):
        start = starts[k]
        length, kappa, x0, y0, psi0, c0, s0, arc, sigma, radius, cx, cy = segs[k]
        lo, hi = max(lo_s - start, 0.0), min(hi_s - start, length)
        if lo > hi:
            continue
        dx, dy = x - x0, y - y0
        if arc:
            free = ((sigma * (math.atan2(dy - cy, dx - cx) - psi0) + _HALF_PI) % _TWO_PI) * radius
        else:
            free = dx * c0 + dy * s0
        if lo <= free <= hi:
            t = free
        else:  # the end that is nearer (circularly, on an arc)
            gap_lo, gap_hi = free - lo, free - hi
            if arc:
                gap_lo, gap_hi = _wrap_angle1(gap_lo / radius), _wrap_angle1(gap_hi / radius)
            t = lo if abs(gap_lo) <= abs(gap_hi) else hi
        half = 0.5 * kappa * t  # `_advance` from the segment's start (np.sinc's formula)
        z = math.pi * (half / math.pi if half != 0.0 else 1e-20)
        chord = t * (math.sin(z) / z)
        mid = psi0 + half
        ex, ey = x - (x0 + chord * math.cos(mid)), y - (y0 + chord * math.sin(mid))
        d2 = ex * ex + ey * ey
        if d2 < best_d2:
            found, best_d2, best_s, best_ex, best_ey, best_psi = True, d2, start + t, ex, ey, psi0 + 2 * half
    return found, best_s, -best_ex * math.sin(best_psi) + best_ey * math.cos(best_psi), best_psi


def _advance(pose: np.ndarray, t: np.ndarray | float, kappa: np.ndarray | float) -> np.ndarray:
    """The pose after driving t metres at curvature kappa from `pose` (..., 3): exact chord formula.

    The chord of an arc is t*sinc(kappa*t/2) long at the mean heading, which also holds for kappa = 0."""
    pose = np.asarray(pose, dtype=float)
    half = 0.5 * np.asarray(kappa) * np.asarray(t)
    chord = np.asarray(t) * np.sinc(half / np.pi)
    mid = pose[..., 2] + half
    return np.stack([pose[..., 0] + chord * np.cos(mid), pose[..., 1] + chord * np.sin(mid),
                     pose[..., 2] + 2 * half], axis=-1)


def _crossing(a: np.ndarray, b: np.ndarray, same: bool, closed: bool, s: np.ndarray, period: float | None,
              local: np.ndarray | None) -> tuple[float, float, np.ndarray] | None:
    """Where two polylines sampled at progress s first properly cross (the same polyline: not its neighbouring
    segments; closed: its last point is its first): the fractional indices on each and the point, or None. With
    `local`, crossings whose progress differs by less than local[i] or local[j] (over the lap's end with a
    `period`) are not counted."""
    from scipy.spatial import cKDTree

    mid_a, mid_b = 0.5 * (a[1:] + a[:-1]), 0.5 * (b[1:] + b[:-1])
    reach = max(np.max(np.hypot(*np.diff(a, axis=0).T)), np.max(np.hypot(*np.diff(b, axis=0).T)))
    tree_a = cKDTree(mid_a)
    if same:
        pairs = tree_a.query_pairs(reach, output_type="ndarray")
    else:
        near = tree_a.sparse_distance_matrix(cKDTree(mid_b), reach, output_type="ndarray")
        pairs = np.column_stack([near["i"], near["j"]]).astype(int)
    if same:
        count = len(mid_a)
        gap = np.abs(pairs[:, 0] - pairs[:, 1])
        pairs = pairs[(gap > 1) & ~(closed & (gap == count - 1))]
    if local is not None and len(pairs):
        gap = np.abs(s[pairs[:, 0]] - s[pairs[:, 1]])
        if period is not None:
            gap = np.minimum(gap, period - gap)
        pairs = pairs[gap > np.maximum(local[pairs[:, 0]], local[pairs[:, 1]])]
    if not len(pairs):
        return None
    p, q = a[pairs[:, 0]], a[pairs[:, 0] + 1]
    r, t = b[pairs[:, 1]], b[pairs[:, 1] + 1]

    def side(o: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.sign((u[:, 0] - o[:, 0]) * (v[:, 1] - o[:, 1]) - (u[:, 1] - o[:, 1]) * (v[:, 0] - o[:, 0]))

    proper = (side(p, q, r) * side(p, q, t) < 0) & (side(r, t, p) * side(r, t, q) < 0)
    if not np.any(proper):
        return None
    first = int(np.flatnonzero(proper)[np.argmin(pairs[proper].min(axis=1))])
    (p, q), (r, t) = (a[pairs[first, 0]], a[pairs[first, 0] + 1]), (b[pairs[first, 1]], b[pairs[first, 1] + 1])
    def cross(e: np.ndarray, f: np.ndarray) -> float:
        return float(e[0] * f[1] - e[1] * f[0])

    u = cross(r - p, t - r) / cross(q - p, t - r)  # where on p q
    w = cross(r - p, q - p) / cross(q - p, t - r)  # and on r t
    return float(pairs[first, 0] + u), float(pairs[first, 1] + w), p + u * (q - p)
