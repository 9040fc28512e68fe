"""ISO 3888-2 (obstacle avoidance, the "moose test" double lane change) as a reference source, `iso3888-2`.

The course (ISO 3888-2:2011, Table 1), in the standard's metres times `scale` (default 0.1: the bench's 1/10
car), with the lane widths from the car's own width W (not scaled) and the standard's added widths scaled:

| section | length | lane width | lane position (left of lane 1's right edge) |
|---|---|---|---|
| 1 entry lane | 12 | A = 1.1 W + 0.25 | 0 .. A |
| 2 lane change | 13.5 | | |
| 3 side lane | 11 | B = W + 1 | A + 1 .. A + 1 + B (offset 1 from lane 1's left edge) |
| 4 lane change | 12.5 | | |
| 5 exit lane | 12 | C = 1.3 W + 0.25, at least 3 | 0 .. C |

Cones stand on both edges of lanes 1, 3 and 5, at their ends and evenly between, at most 3 (scaled) apart. The
car starts `run_up` (scaled) before the entry gate on lane 1's centre line (the plant's initial pose: the
origin, heading +X), so Y below is lateral position relative to that line. It follows the path through the
lane centres (a shape-preserving cubic: straight in the lanes, an S-curve over sections 2 and 4), `run_out`
beyond the exit, with the path-following law (`following`), at `entry_speed` throughout (the standard's
driver releases the throttle at the entry gate; the controller here holds the speed, so the exit speed shows
what the manoeuvre costs).

Metrics: `cones_hit` (cones inside the car's body, a `car_length` x `car_width` rectangle centred at the
centre of gravity, at any row or between rows, the poses interpolated at quarter steps), `lane_violations`
(steps with a corner of the body outside the lane of the section it is in: driving around the cones),
`max_lateral_error`
(largest |e_y| to the path between the entry and exit gates, m), `entry_speed`, `exit_speed` (vx as the
centre of gravity crosses the entry and exit gates, m/s). Result files: `path.csv`, `cones.csv` (X, Y, hit).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from testbench.blocks import BlockContext, settings_from
from testbench.errors import InputError
from testbench.reference.following import FollowingSettings, context_model, steer_per_curvature, vehicle_slip_terms
from testbench.reference.path import Path, PathReference
from testbench.vehicle import Vehicle

SECTIONS = (12.0, 13.5, 11.0, 12.5, 12.0)
"""Section lengths of ISO 3888-2 [m, full scale]."""
CONE_SPACING = 3.0
"""Largest distance between two cones along a lane edge [m, full scale]."""
ISO_LINES = ("min-curvature", "centre")
"""The paths an `iso3888-2` reference can follow (`IsoSettings.line`)."""
STEER_RATE_MARGIN = 0.8
"""The `min-curvature` path's curvature changes at most this fraction as fast as the steering rate limit can
change the curvature at the entry speed (the rest left to the path-following law)."""
BODY_PATH_STEP = 0.25
"""Grid spacing of the `min-curvature` path's program [m, full scale]."""
SUBSAMPLES = 4
"""Poses checked against the cones per step (interpolated between rows)."""


@dataclass
class IsoSettings(FollowingSettings):
    """Settings of the `iso3888-2` reference source."""

    entry_speed: float = 1.5
    """Reference speed from the start to the end [m/s] (start the plant at it: `plant.initial.vx`)."""
    car_width: float | None = None
    """Width of the car's body W [m] (the lane widths follow from it); None: the vehicle's `width`."""
    car_length: float | None = None
    """Length of the car's body [m] (centred at the centre of gravity), for the cone contacts; None: the vehicle's
    `length`."""
    scale: float | None = None
    """Geometric scale of the standard's lengths and fixed widths (1: full size); None: the vehicle's length over
    4 m, at most 1 (BARC's 0.4 m: 0.1)."""
    run_up: float = 10.0
    """Straight before the entry gate [m, full scale]."""
    run_out: float = 10.0
    """Straight after the exit gate [m, full scale]."""
    ds: float | None = None
    """Spacing of the path's points [m]; None: a tenth of the scale (0.01 m at 1/10)."""
    line: str = "min-curvature"
    """The path followed: `min-curvature`, the path of least peak curvature along which the whole body stays
    `lane_margin` inside every lane (`body_path`); `centre`, the lane centres joined by S-curves."""
    lane_margin: float | None = None
    """`min-curvature`: clearance of the body's corners to the lane edges [m, full scale]; None: half the room the
    narrowest lane leaves beside the body ((lane width - car width) / 2)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("entry_speed", "car_width", "car_length", "scale", "ds"):
            if getattr(self, name) is not None and not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.line not in ISO_LINES:
            raise ValueError(f"line must be one of {', '.join(ISO_LINES)}, got {self.line!r}")
        for name in ("run_up", "run_out", "lane_margin"):
            if getattr(self, name) is not None and not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")

    def body(self, vehicle: Vehicle) -> Body:
        """The car's size, the course scale and the point spacing: the settings' own, else the vehicle's."""
        scale = self.scale if self.scale is not None else min(1.0, vehicle.length / 4.0)
        return Body(vehicle.width if self.car_width is None else self.car_width,
                    vehicle.length if self.car_length is None else self.car_length, scale,
                    scale / 10.0 if self.ds is None else self.ds)


class Body(NamedTuple):
    """What `IsoSettings` leave to the vehicle, resolved (`IsoSettings.body`)."""

    width: float
    length: float
    scale: float
    ds: float


@dataclass(frozen=True)
class Course:
    """The ISO 3888-2 course in the car's frame at t = 0 (X along the course from the car, Y left)."""

    gates: tuple[float, ...]
    """X of the section boundaries: entry gate .. exit gate (6 values)."""
    lanes: tuple[tuple[float, float, float, float], ...]
    """(X start, X end, Y right edge, Y left edge) of lanes 1, 3, 5."""

    @classmethod
    def of(cls, cfg: IsoSettings, body: Body) -> Course:
        s, w = body.scale, body.width
        a, b, c = 1.1 * w + 0.25 * s, w + 1.0 * s, max(1.3 * w + 0.25 * s, 3.0 * s)
        gates = tuple(cfg.run_up * s + np.concatenate([[0.0], np.cumsum(SECTIONS)]) * s)
        centre = a / 2  # lane 1's centre line is Y = 0
        lanes = ((gates[0], gates[1], -centre, a - centre),
                 (gates[2], gates[3], a + 1.0 * s - centre, a + 1.0 * s + b - centre),
                 (gates[4], gates[5], -centre, c - centre))
        return cls(tuple(float(g) for g in gates),
                   tuple((float(x0), float(x1), float(right), float(left)) for x0, x1, right, left in lanes))

    def centre(self, lane: int) -> float:
        return 0.5 * (self.lanes[lane][2] + self.lanes[lane][3])

    def lateral(self, run_out: float) -> list[tuple[float, float]]:
        """[X, Y] of the path through the lane centres (straight in the lanes, S-curves between them)."""
        g = self.gates
        y1, y3, y5 = self.centre(0), self.centre(1), self.centre(2)
        return [(0.0, y1), (g[1], y1), (g[2], y3), (g[3], y3), (g[4], y5), (g[5] + run_out, y5)]

    def cone_rows(self, scale: float) -> list[tuple[float, tuple[float, float]]]:
        """X and (right, left) Y of each pair of cones across a lane: at its ends and evenly between, at most
        CONE_SPACING (scaled) apart."""
        out = []
        for x0, x1, right, left in self.lanes:
            n = max(1, math.ceil((x1 - x0) / (CONE_SPACING * scale) - 1e-9))
            out += [(float(x), (right, left)) for x in np.linspace(x0, x1, n + 1)]
        return out

    def cones(self, scale: float) -> np.ndarray:
        """(n, 2) cone positions on both edges of the three lanes."""
        return np.array([(x, y) for x, pair in self.cone_rows(scale) for y in pair])


def body_path(course: Course, body: Body, margin: float, end: float, curvature_rate: float = math.inf
              ) -> list[tuple[float, float]]:
    """[X, Y] of the path of least peak curvature on which the car's body stays `margin` inside every lane.

    On a grid x_i every `BODY_PATH_STEP` (scaled) from the start to `end`, the lateral positions y_i solve the
    quadratic program (cvxpy, Clarabel)  min t + 1e-3 mean(c_i^2)  s.t.  |c_i| <= t, c_i = (y_i+1 - 2 y_i + y_i-1) / dx^2
    (the curvature for small headings), |c_i+1 - c_i| <= curvature_rate dx, straight at both ends, and

    - for each body corner (+-length/2 along, +-width/2 across) inside a lane's X range: y_i +- (length/2) psi_i
      +- width/2 between the lane's edges less the margin,
    - for the body's sides at each cone beside it: y_i + (x_cone - x_i) psi_i +- width/2 likewise,

    psi_i = (y_i+1 - y_i-1) / (2 dx) (the heading for small angles: the corners are linear in y). The peak
    curvature times v^2 is the lateral acceleration the manoeuvre needs at speed v."""
    import cvxpy as cp

    dx = BODY_PATH_STEP * body.scale
    x = np.linspace(0.0, end, max(4, math.ceil(end / dx) + 1))
    dx = float(x[1] - x[0])
    y, peak = cp.Variable(len(x)), cp.Variable()
    curvature = (y[2:] - 2 * y[1:-1] + y[:-2]) / dx**2
    heading = (y[2:] - y[:-2]) / (2 * dx)
    rows = [y[0] == 0, y[1] == 0, y[-1] == y[-2], cp.abs(curvature) <= peak]
    if math.isfinite(curvature_rate):
        rows.append(cp.abs(cp.diff(curvature)) <= curvature_rate * dx)
    half = 0.5 * body.width + margin
    for along in (0.5 * body.length, -0.5 * body.length):
        corner_x = x[1:-1] + along
        for x0, x1, right, left in course.lanes:
            inside = np.nonzero((corner_x >= x0) & (corner_x <= x1))[0]
            if inside.size:
                lateral = y[1:-1][inside] + along * heading[inside]
                rows += [lateral + half <= left, lateral - half >= right]
    for cone_x, lanes in course.cone_rows(body.scale):  # the body's sides clear every cone it passes
        beside = np.nonzero(np.abs(cone_x - x[1:-1]) <= 0.5 * body.length)[0]
        if beside.size:
            lateral = y[1:-1][beside] + cp.multiply(cone_x - x[1:-1][beside], heading[beside])
            rows += [lateral + half <= lanes[1], lateral - half >= lanes[0]]
    problem = cp.Problem(cp.Minimize(peak + 1e-3 * cp.sum_squares(curvature) / len(x)), rows)
    problem.solve(solver="CLARABEL")
    if problem.status != "optimal":
        raise ValueError(f"the car's body ({body.length:g} m x {body.width:g} m) does not fit through the lanes with "
                         f"a {margin:g} m margin (the path's program is {problem.status}): lower lane_margin or use "
                         "line: centre")
    return list(zip(x.tolist(), np.asarray(y.value, dtype=float).tolist()))


def _poses(trace: Any) -> tuple[np.ndarray, ...] | None:
    """X, Y, psi of a trace, None without a finite pose."""
    pose = tuple(np.asarray(trace[k], dtype=float) for k in ("X", "Y", "psi"))
    return pose if len(pose[0]) and all(np.isfinite(p).all() for p in pose) else None


def cone_hits(trace: Any, cones: np.ndarray, length: float, width: float) -> np.ndarray:
    """Which cones lie inside the car's body (a rectangle centred at the CoG along psi) at some pose of the
    trace, the poses interpolated at SUBSAMPLES per step."""
    pose = _poses(trace)
    if pose is None:
        return np.zeros(len(cones), dtype=bool)
    f = np.arange(SUBSAMPLES) / SUBSAMPLES
    X, Y, psi = ((v[:-1, None] + f * np.diff(v)[:, None]).ravel() if len(v) > 1 else v for v in pose)
    dx, dy = cones[None, :, 0] - X[:, None], cones[None, :, 1] - Y[:, None]
    c, s = np.cos(psi)[:, None], np.sin(psi)[:, None]
    along, across = c * dx + s * dy, -s * dx + c * dy
    return np.any((np.abs(along) <= 0.5 * length) & (np.abs(across) <= 0.5 * width), axis=0)


def lane_violations(trace: Any, lanes: tuple[tuple[float, float, float, float], ...], length: float,
                    width: float) -> int:
    """Steps with a corner of the car's body inside a lane section's X range but outside its lane."""
    pose = _poses(trace)
    if pose is None:
        return 0
    X, Y, psi = pose
    c, s = np.cos(psi)[:, None], np.sin(psi)[:, None]
    along, across = np.array([1, 1, -1, -1]) * 0.5 * length, np.array([1, -1, 1, -1]) * 0.5 * width
    cx, cy = X[:, None] + c * along - s * across, Y[:, None] + s * along + c * across  # (rows, 4 corners)
    out = np.zeros(len(X), dtype=bool)
    for x0, x1, right, left in lanes:
        out |= np.any((cx >= x0) & (cx <= x1) & ((cy < right) | (cy > left)), axis=1)
    return int(out.sum())


def _crossing_speed(trace: Any, x: float) -> float:
    """vx when the centre of gravity first crosses X = x (interpolated between rows); NaN if it never does."""
    X, vx = np.asarray(trace["X"], dtype=float), np.asarray(trace["vx"], dtype=float)
    beyond = np.flatnonzero(X >= x)
    if not beyond.size:
        return math.nan
    k = int(beyond[0])
    if k == 0:
        return float(vx[0])
    f = (x - X[k - 1]) / (X[k] - X[k - 1])
    return float(vx[k - 1] + f * (vx[k] - vx[k - 1]))


class IsoLaneChange(PathReference):
    """The `iso3888-2` reference source (see the module docstring); `course` and `cones` for metrics and plots."""

    metric_names = ("cones_hit", "lane_violations", "max_lateral_error", "rmse_lateral_error", "entry_speed",
                    "exit_speed")
    settings: IsoSettings

    def __init__(self, cfg: IsoSettings, step: float, vehicle: Vehicle | None = None, model: Any | None = None):
        """`vehicle`: the car's size where the settings give none (`IsoSettings.body`), its yaw-rate and steering
        rate bounds; `model`: the scenario's learned model, for the car's steady turning (its sideslip and steering
        per curvature: `following.vehicle_slip_terms`, `following.steer_per_curvature`)."""
        vehicle = vehicle or Vehicle()
        self.body = b = cfg.body(vehicle)
        self.course = Course.of(cfg, b)
        self.cones = self.course.cones(b.scale)
        end = self.course.gates[5] + cfg.run_out * b.scale
        if cfg.line == "min-curvature":  # the curvature may change as fast as the steering can follow
            rate = STEER_RATE_MARGIN * vehicle.steer_rate / (
                steer_per_curvature(vehicle, model, cfg.entry_speed) * cfg.entry_speed)
            room = min(left - right for _, _, right, left in self.course.lanes) - b.width
            margin = 0.25 * room if cfg.lane_margin is None else cfg.lane_margin * b.scale
            path = Path.along_road(_straight(end), body_path(self.course, b, margin, end, rate), b.ds)
        else:
            path = Path.along_road(_straight(end), self.course.lateral(cfg.run_out * b.scale), b.ds)
        super().__init__(path, lambda t: np.full_like(np.asarray(t, dtype=float), cfg.entry_speed), cfg, step,
                         vehicle, vehicle_slip_terms(vehicle, model))

    def metrics(self, trace: Any, evaluate_from: float = 0.0) -> dict[str, Any]:
        g = self.course.gates
        hits = cone_hits(trace, self.cones, self.body.length, self.body.width)
        X = np.asarray(trace["X"], dtype=float)
        inside = (X >= g[0]) & (X <= g[5])
        pose = _poses(trace)
        e_y = self.path.lateral_errors(*pose) if pose is not None else np.full(len(X), np.nan)
        course = np.abs(e_y[inside])
        return {"cones_hit": int(hits.sum()),
                "lane_violations": lane_violations(trace, self.course.lanes, self.body.length, self.body.width),
                "max_lateral_error": float(course.max()) if course.size else math.nan,
                "rmse_lateral_error": float(np.sqrt(np.mean(course**2))) if course.size else math.nan,
                "entry_speed": _crossing_speed(trace, g[0]), "exit_speed": _crossing_speed(trace, g[5])}

    def files(self, trace: Any) -> dict[str, str]:
        """path.csv and cones.csv (X, Y and whether the run hit each cone)."""
        hit = cone_hits(trace, self.cones, self.body.length, self.body.width)
        rows = "\n".join(f"{x:.5f},{y:.5f},{int(h)}" for (x, y), h in zip(self.cones, hit))
        return {**super().files(trace), "cones.csv": "X,Y,hit\n" + rows + "\n"}


def _straight(length: float) -> Any:
    from testbench.reference.track import Track

    return Track.from_segments([[length, 0.0]], half_width=1.0, name="iso3888-2")


def iso_lane_change(settings: Mapping[str, Any], context: BlockContext) -> IsoLaneChange:
    """`reference: {type: iso3888-2, entry_speed: 1.5, car_width: 0.2, scale: 0.1}`."""
    cfg = settings_from(IsoSettings, settings, "reference")
    try:
        return IsoLaneChange(cfg, context.step, context.vehicle, context_model(context))
    except ValueError as exc:  # the body does not fit through the lanes
        raise InputError(str(exc), key="reference.lane_margin") from None
