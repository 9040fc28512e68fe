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
from typing import Any

import numpy as np

from testbench.blocks import BlockContext, settings_from
from testbench.reference.following import FollowingSettings
from testbench.reference.path import Path, PathReference
from testbench.vehicle import Vehicle

SECTIONS = (12.0, 13.5, 11.0, 12.5, 12.0)
"""Section lengths of ISO 3888-2 [m, full scale]."""
CONE_SPACING = 3.0
"""Largest distance between two cones along a lane edge [m, full scale]."""
SUBSAMPLES = 4
"""Poses checked against the cones per step (interpolated between rows)."""


@dataclass
class IsoSettings(FollowingSettings):
    """Settings of the `iso3888-2` reference source."""

    entry_speed: float = 1.5
    """Reference speed from the start to the end [m/s] (start the plant at it: `plant.initial.vx`)."""
    car_width: float = 0.2
    """Width of the car's body W [m] (the lane widths follow from it)."""
    car_length: float = 0.4
    """Length of the car's body [m] (centred at the centre of gravity), for the cone contacts."""
    scale: float = 0.1
    """Geometric scale of the standard's lengths and fixed widths (1: full size)."""
    run_up: float = 10.0
    """Straight before the entry gate [m, full scale]."""
    run_out: float = 10.0
    """Straight after the exit gate [m, full scale]."""
    ds: float = 0.01
    """Spacing of the path's points [m]."""

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("entry_speed", "car_width", "car_length", "scale", "ds"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("run_up", "run_out"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class Course:
    """The ISO 3888-2 course in the car's frame at t = 0 (X along the course from the car, Y left)."""

    gates: tuple[float, ...]
    """X of the section boundaries: entry gate .. exit gate (6 values)."""
    lanes: tuple[tuple[float, float, float, float], ...]
    """(X start, X end, Y right edge, Y left edge) of lanes 1, 3, 5."""

    @classmethod
    def of(cls, cfg: IsoSettings) -> Course:
        s, w = cfg.scale, cfg.car_width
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

    def cones(self, scale: float) -> np.ndarray:
        """(n, 2) cone positions on both edges of the three lanes."""
        out = []
        for x0, x1, right, left in self.lanes:
            n = max(1, math.ceil((x1 - x0) / (CONE_SPACING * scale) - 1e-9))
            for x in np.linspace(x0, x1, n + 1):
                out += [(x, right), (x, left)]
        return np.array(out)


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

    def __init__(self, cfg: IsoSettings, step: float, vehicle: Vehicle | None = None):
        self.course = Course.of(cfg)
        self.cones = self.course.cones(cfg.scale)
        end = self.course.gates[5] + cfg.run_out * cfg.scale
        path = Path.along_road(_straight(end), self.course.lateral(cfg.run_out * cfg.scale), cfg.ds)
        super().__init__(path, lambda t: np.full_like(np.asarray(t, dtype=float), cfg.entry_speed), cfg, step,
                         vehicle)

    def metrics(self, trace: Any, evaluate_from: float = 0.0) -> dict[str, Any]:
        g = self.course.gates
        hits = cone_hits(trace, self.cones, self.settings.car_length, self.settings.car_width)
        X = np.asarray(trace["X"], dtype=float)
        inside = (X >= g[0]) & (X <= g[5])
        pose = _poses(trace)
        e_y = self.path.lateral_errors(*pose) if pose is not None else np.full(len(X), np.nan)
        course = np.abs(e_y[inside])
        return {"cones_hit": int(hits.sum()),
                "lane_violations": lane_violations(trace, self.course.lanes, self.settings.car_length, self.settings.car_width),
                "max_lateral_error": float(course.max()) if course.size else math.nan,
                "rmse_lateral_error": float(np.sqrt(np.mean(course**2))) if course.size else math.nan,
                "entry_speed": _crossing_speed(trace, g[0]), "exit_speed": _crossing_speed(trace, g[5])}

    def files(self, trace: Any) -> dict[str, str]:
        """path.csv and cones.csv (X, Y and whether the run hit each cone)."""
        hit = cone_hits(trace, self.cones, self.settings.car_length, self.settings.car_width)
        rows = "\n".join(f"{x:.5f},{y:.5f},{int(h)}" for (x, y), h in zip(self.cones, hit))
        return {**super().files(trace), "cones.csv": "X,Y,hit\n" + rows + "\n"}


def _straight(length: float) -> Any:
    from testbench.reference.track import Track

    return Track.from_segments([[length, 0.0]], half_width=1.0, name="iso3888-2")


def iso_lane_change(settings: Mapping[str, Any], context: BlockContext) -> IsoLaneChange:
    """`reference: {type: iso3888-2, entry_speed: 1.5, car_width: 0.2, scale: 0.1}`."""
    return IsoLaneChange(settings_from(IsoSettings, settings, "reference"), context.step, context.vehicle)
