"""The `path` reference: follow a path with the racing planner's path-following law (`following`).

A path is a polyline in the world frame (`points: [[X, Y], ...]`), or a lateral position along a road: `lateral:
[[s, y], ...]` (y left of the road's centre line at progress s, a shape-preserving cubic between the points:
flat where two points are equal, no overshoot) on a `road` of straight and circular segments (a track
mapping, `testbench.reference.track`; default: a straight along +X from the origin). Either way it becomes a
dense polyline (`Path`, points `ds` apart, with the exact heading at each point for a road path) whose
projection gives the car's progress s, lateral error e_y (left positive) and heading error e_psi.

Each step the reference projects the true pose (near the last progress), takes the reference speed from the
`speed` signal (any manoeuvre signal of time, default 1 m/s) for the preview rows, their progress at those
speeds, the path curvature averaged over the distance driven in `smoothing_time`, and gives the law's yaw-rate
references. Past its end a path continues straight. Metrics (from the true pose): `max_lateral_error`,
`rmse_lateral_error` (m). Trace columns (`info`): s, ey, epsi.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from testbench.blocks import BlockContext, settings_from
from testbench.errors import InputError, SimulationError
from testbench.reference.following import SLIP_TERMS, FollowingSettings, context_slip_terms, follow, law_vector
from testbench.reference.signals import Signal, make_signal
from testbench.reference.track import search_window
from testbench.vehicle import Vehicle

PATH_WINDOW = 1.0
"""Half length [m] of the stretch of path searched around the last progress."""


class Path:
    """A dense polyline: points (N, 2), their progress s (N,) and headings psi (N,), unwrapped. The heading
    between points is interpolated (a road path's exact headings; a polyline's corners turn within one ds)."""

    def __init__(self, points: np.ndarray, headings: np.ndarray):
        self.points = np.asarray(points, dtype=float)
        self.s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(self.points, axis=0).T))])
        self.psi = np.unwrap(np.asarray(headings, dtype=float))
        self.length = float(self.s[-1])
        self._s, self._psi = self.s.tolist(), self.psi.tolist()

    @classmethod
    def polyline(cls, points: Any, ds: float) -> Path:
        """The polyline through `points` ([[X, Y], ...]), resampled every <= ds metres."""
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or not np.isfinite(pts).all():
            raise ValueError("points must be at least two [X, Y] pairs of numbers")
        seg = np.diff(pts, axis=0)
        lengths = np.hypot(*seg.T)
        if np.any(lengths <= 0):
            raise ValueError("two consecutive points are equal")
        dense, heads = [pts[:1]], [math.atan2(seg[0, 1], seg[0, 0])]
        for p0, d, length in zip(pts[:-1], seg, lengths):
            k = max(1, math.ceil(length / ds))
            dense.append(p0 + d * (np.arange(1, k + 1) / k)[:, None])
            heads += [math.atan2(d[1], d[0])] * k
        return cls(np.concatenate(dense), np.array(heads))

    @classmethod
    def along_road(cls, road: Any, lateral: Any, ds: float) -> Path:
        """The curve at lateral position y(s) (a PCHIP through `lateral` = [[s, y], ...]) left of a road (a Track)."""
        from scipy.interpolate import PchipInterpolator

        pts = np.asarray(lateral, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or not np.isfinite(pts).all():
            raise ValueError("lateral must be at least two [s, y] pairs of numbers")
        if np.any(np.diff(pts[:, 0]) <= 0) or pts[0, 0] < 0 or pts[-1, 0] > road.length + 1e-9:
            raise ValueError(f"lateral progress values must increase within the road (0 .. {road.length:g} m)")
        y = PchipInterpolator(pts[:, 0], pts[:, 1])
        s = np.linspace(pts[0, 0], pts[-1, 0], max(2, math.ceil((pts[-1, 0] - pts[0, 0]) / ds) + 1))
        x0, y0, psi0 = road.centerline(s)
        kappa = np.asarray(road.curvature(s), dtype=float)
        offset, slope = y(s), y(s, 1)
        points = np.column_stack([x0 - offset * np.sin(psi0), y0 + offset * np.cos(psi0)])
        return cls(points, psi0 + np.arctan2(slope, 1.0 - kappa * offset))

    # ---------------------------------------------------------------------------------------------- geometry

    def heading(self, s: float) -> float:
        """Heading at progress s (interpolated; constant before the start and past the end)."""
        grid, psi = self._s, self._psi
        if s <= 0.0:
            return psi[0]
        if s >= self.length:
            return psi[-1]
        j = bisect_right(grid, s) - 1
        return psi[j] + (psi[j + 1] - psi[j]) * (s - grid[j]) / (grid[j + 1] - grid[j])

    def mean_curvature(self, s: float, width: float) -> float:
        """Curvature averaged over [s - width/2, s + width/2]: the heading change over it (at least one point
        spacing wide)."""
        width = max(width, 2.0 * self.length / max(len(self._s) - 1, 1))
        return (self.heading(s + 0.5 * width) - self.heading(s - 0.5 * width)) / width

    def project(self, X: float, Y: float, psi: float, s_guess: float | None = None,
                window: float = PATH_WINDOW) -> tuple[float, float, float]:
        """(s, e_y, e_psi) of a pose: the nearest point of the path (within `window` of s_guess when given)."""
        pts, s = self.points, self.s
        lo, hi = 0, len(s) - 1
        if s_guess is not None:  # the segments within `window` of the guess (at least the last one)
            lo = min(max(0, int(np.searchsorted(s, s_guess - window)) - 1), len(s) - 2)
            hi = max(min(len(s) - 1, int(np.searchsorted(s, s_guess + window)) + 1), lo + 1)
        a, d = pts[lo:hi], pts[lo + 1:hi + 1] - pts[lo:hi]
        rel = np.array([X, Y]) - a
        u = np.clip(np.einsum("ij,ij->i", rel, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
        gap = rel - u[:, None] * d
        i = int(np.argmin(np.einsum("ij,ij->i", gap, gap)))
        progress = float(s[lo + i] + u[i] * (s[lo + i + 1] - s[lo + i]))
        if progress >= self.length - 1e-12:  # past the end: the straight continuation
            progress += float(np.dot(rel[i] - d[i], d[i]) / np.linalg.norm(d[i]))
        heading = self.heading(progress)
        along = np.array([math.cos(heading), math.sin(heading)])
        offset = np.array([X, Y]) - self.point(progress)
        e_y = float(along[0] * offset[1] - along[1] * offset[0])
        e_psi = (psi - heading + math.pi) % (2.0 * math.pi) - math.pi
        return progress, e_y, e_psi

    def point(self, s: float) -> np.ndarray:
        """The path point at progress s (past the end: on the straight continuation)."""
        if s >= self.length:
            return self.points[-1] + (s - self.length) * np.array([math.cos(self._psi[-1]), math.sin(self._psi[-1])])
        return np.array([np.interp(s, self.s, self.points[:, 0]), np.interp(s, self.s, self.points[:, 1])])

    def lateral_errors(self, X: np.ndarray, Y: np.ndarray, psi: np.ndarray) -> np.ndarray:
        """e_y along a trace of poses, each projected near the progress before it."""
        out, guess = np.empty(len(X)), 0.0
        for k, pose in enumerate(zip(X.tolist(), Y.tolist(), psi.tolist())):
            guess, out[k], _ = self.project(*pose, s_guess=guess)
        return out

    def csv(self) -> str:
        """The path's points, for the report's XY plot (`path.csv`)."""
        rows = self.points[:: max(1, len(self.points) // 2000)]
        return "X,Y\n" + "\n".join(f"{x:.5f},{y:.5f}" for x, y in rows) + "\n"


@dataclass
class PathSettings(FollowingSettings):
    """Settings of the `path` reference source (`reference: {type: path, ...}`)."""

    points: list[tuple[float, float]] | None = None
    """A polyline [[X, Y], ...] in the world frame [m] (or give `lateral`)."""
    lateral: list[tuple[float, float]] | None = None
    """Lateral position along the road: [[s, y], ...] [m], y left of the road centre line (or give `points`)."""
    road: Mapping[str, Any] | None = None
    """The road of `lateral`: a track mapping {segments: [[length, curvature], ...]} (a half width is optional);
    default: a straight along +X from the origin as long as the last `lateral` point."""
    speed: Any = 1.0
    """Reference speed [m/s]: a number or any manoeuvre signal of time (`type: step`, `ramp`, ...)."""
    ds: float = 0.01
    """Spacing of the path's points [m]."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if (self.points is None) == (self.lateral is None):
            raise ValueError("give the path as points: [[X, Y], ...] or as lateral: [[s, y], ...], not both")
        if self.road is not None and self.lateral is None:
            raise ValueError("road goes with lateral (a polyline of points needs no road)")
        if not self.ds > 0:
            raise ValueError(f"ds must be > 0, got {self.ds!r}")


class PathReference:
    """A reference source that follows a `Path` at the speed of a signal of time (see the module docstring)."""

    metric_names: tuple[str, ...] = ("max_lateral_error", "rmse_lateral_error")

    def __init__(self, path: Path, speed: Signal, settings: FollowingSettings, step: float,
                 vehicle: Vehicle | None = None, slip_terms: tuple[float, float, float] = SLIP_TERMS):
        """`vehicle`: its size scales the gains, its yaw-rate bound clips the references (default BARC's);
        `slip_terms`: its sideslip (`following.vehicle_slip_terms`)."""
        self.path, self.speed, self.settings, self.step = path, speed, settings, step
        self._law = law_vector(settings, vehicle or Vehicle(), slip_terms)
        self.info: dict[str, float] = {}

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None:
        self._s = 0.0
        self.info = {"s": math.nan, "ey": math.nan, "epsi": math.nan}

    def make_step(self, t: float, plant: Mapping[str, float], n: int) -> np.ndarray:
        X, Y, psi = plant["X"], plant["Y"], plant["psi"]
        if not (math.isfinite(X) and math.isfinite(Y) and math.isfinite(psi)):
            raise SimulationError(f"a path reference needs the plant's pose X, Y, psi (this plant gives X={X}, "
                                  f"Y={Y}, psi={psi})")
        h, path = self.step, self.path
        window = search_window(abs(plant.get("vx", 0.0)) * h, PATH_WINDOW)
        s, e_y, e_psi = path.project(X, Y, psi, s_guess=self._s, window=window)
        speeds = self.speed(t + h * np.arange(n)).tolist()
        kappa, driven = [], 0.0
        for v in speeds:
            kappa.append(path.mean_curvature(s + h * driven, self.settings.smoothing_time * v))
            driven += v
        self._s = s
        self.info = {"s": s, "ey": e_y, "epsi": e_psi}
        return np.column_stack([speeds, follow(speeds, kappa, e_y, e_psi, h, self._law)])

    def metrics(self, trace: Any, evaluate_from: float = 0.0) -> dict[str, Any]:
        """Largest and RMS lateral error of the true pose to the path (from `evaluate_from` on)."""
        rows = np.asarray(trace["time"]) >= evaluate_from - 1e-9
        pose = [np.asarray(trace[k], dtype=float)[rows] for k in ("X", "Y", "psi")]
        if not len(pose[0]) or not all(np.isfinite(p).all() for p in pose):
            return {"max_lateral_error": math.nan, "rmse_lateral_error": math.nan}
        e_y = self.path.lateral_errors(*pose)
        return {"max_lateral_error": float(np.max(np.abs(e_y))), "rmse_lateral_error": float(np.sqrt(np.mean(e_y**2)))}

    def files(self, trace: Any) -> dict[str, str]:
        """Result files of a run the report draws: the path (`path.csv`)."""
        return {"path.csv": self.path.csv()}


def build_path(cfg: PathSettings, context: BlockContext, where: str = "reference") -> Path:
    """The `Path` of the settings (input errors at their keys)."""
    from testbench.reference.racing import load_track

    try:
        if cfg.points is not None:
            return Path.polyline(cfg.points, cfg.ds)
        last = max(p[0] for p in cfg.lateral) if cfg.lateral else 0.0
        road_spec = cfg.road if cfg.road is not None else {"segments": [[max(last, cfg.ds), 0.0]]}
        road = load_track({"half_width": 1.0, **road_spec}, context, f"{where}.road")
        return Path.along_road(road, cfg.lateral, cfg.ds)
    except (TypeError, ValueError) as exc:
        raise InputError(f"bad path: {exc}", key=f"{where}.{'points' if cfg.points is not None else 'lateral'}") \
            from None


def path_reference(settings: Mapping[str, Any], context: BlockContext) -> PathReference:
    """`reference: {type: path, lateral: [[0, 0], [5, 0], [7, 1], ...], speed: 1.5}` (or `points:`)."""
    cfg = settings_from(PathSettings, settings, "reference")
    speed = make_signal(cfg.speed, context, context.rng("reference"), context.duration, "reference.speed")
    return PathReference(build_path(cfg, context), speed, cfg, context.step, context.vehicle,
                         context_slip_terms(context))
