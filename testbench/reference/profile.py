"""The racing velocity profile: the fastest speed along a track within the car's limits (forward-backward pass).

Limits at every grid point: cornering v <= sqrt(a_lat_max / |kappa|), yaw rate v <= omega_max / |kappa|,
v <= v_max; between points the speed may rise at most at the drive limit (v_{i+1}^2 - v_i^2 <= 2 a_drive ds)
and fall at most at the braking limit (v_i^2 - v_{i+1}^2 <= 2 a_brake ds). The passes are the closed form of
the recursions on w = v^2, w_i = min_j (w_lim_j + 2 a |s_i - s_j|): a running minimum (np.minimum.accumulate).
On a closed track the grid is rotated to start where the limit is lowest: there the periodic profile equals the
limit, so one forward and one backward pass over one lap give the exact periodic profile.

With `friction: ellipse` (or a speed-dependent `drive_curve`) the longitudinal limits are those of a g-g-v
diagram: at speed v on curvature kappa the car may accelerate by a_drive(v) sqrt(1 - (v^2 kappa / a_lat_max)^2)
and brake by a_brake sqrt(1 - ...) (a friction ellipse: braking or driving uses the grip that cornering leaves),
a_drive(v) from the drive curve. The passes are then step by step (the explicit recursion on w = v^2, each step
at the limits of its start), the backward one over the forward one's result.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field

import numpy as np

from testbench.reference.track import Track
from testbench.plant.barc import BarcParameters
from testbench.vehicle import BARC, Vehicle

_CAR = BarcParameters()
PEAK_LATERAL_ACCEL = 2.0 * _CAR.d / _CAR.m
"""Both axles at their peak tyre force 2*d over the mass m: 7.84 m/s^2 (what the tyres can support at all)."""
DRIVE_LIMIT = BARC.accel[1] - _CAR.mu * _CAR.g
"""Largest net acceleration of the car [m/s^2]: the input bound a <= 4 minus the rolling resistance mu*g."""
BRAKE_LIMIT = -BARC.accel[0] + _CAR.mu * _CAR.g
"""Largest net deceleration of the car [m/s^2]: the input bound a >= -1 plus the rolling resistance mu*g."""


@dataclass
class VelocityProfile:
    """Settings of the racing velocity profile; `build(track)` computes it.

    Defaults: on the shipped tracks (radius 1.43 m) the cornering limit (3.0 m/s) does not bind; the yaw-rate
    margin does (corners at 0.85 * 1.96 / 0.698 = 2.39 m/s), keeping 0.3 rad/s of the |omega| <= 1.96 envelope
    free for the path-following correction; straights at 0.95 * 2.7 = 2.57 m/s. Checked on the reference plant:
    steady cornering at 2.7 m/s on that radius needs delta = 0.176 rad with |vy| = 0.02 m/s, inside the envelope.
    """

    a_lat_max: float = 0.8 * PEAK_LATERAL_ACCEL
    """Lateral acceleration limit [m/s^2]: 0.8 of the tyres' peak (6.27 m/s^2)."""
    v_max: float = BARC.speed[1]
    """Speed limit [m/s]: the top of the TS model's envelope."""
    speed_margin: float = 0.95
    """Fraction of v_max the profile may use."""
    omega_max: float = BARC.yaw_rate
    """Yaw-rate limit [rad/s]: the envelope bound."""
    yaw_margin: float = 0.85
    """Fraction of omega_max the profile's kappa*v may use (the rest is headroom for path following)."""
    accel_factor: float = 0.5
    """Fraction of the drive (`drive_limit`) and braking (`brake_limit`) limits used."""
    drive_limit: float = DRIVE_LIMIT
    """Largest net acceleration of the car [m/s^2] before `accel_factor`: the upper acceleration bound less the
    rolling resistance mu*g (BARC's 4 - 0.981; in a scenario, its `vehicle:` envelope's, `envelope`)."""
    brake_limit: float = BRAKE_LIMIT
    """Largest net deceleration [m/s^2] before `accel_factor`: minus the lower acceleration bound plus mu*g (BARC:
    1 + 0.981)."""
    ds: float = 0.01
    """Grid spacing [m] (segment ends are grid points too)."""
    friction: str = "separate"
    """`separate`: the longitudinal limits hold whatever the lateral acceleration; `ellipse`: combined with it
    in a friction ellipse (module docstring)."""
    drive_curve: list[tuple[float, float]] | None = None
    """The drive limit against speed, [[v m/s, a m/s^2], ...] (ascending v, linear between, held beyond), in place
    of the constant `drive_limit` (`accel_factor` applies to it too); None: constant."""

    def __post_init__(self) -> None:
        if self.friction not in ("separate", "ellipse"):
            raise ValueError(f"profile friction must be 'separate' or 'ellipse', got {self.friction!r}")
        if self.drive_curve is not None:
            curve = np.asarray(self.drive_curve, dtype=float)
            if (curve.ndim != 2 or curve.shape[1] != 2 or len(curve) < 1 or not np.all(np.isfinite(curve))
                    or np.any(np.diff(curve[:, 0]) <= 0) or np.any(curve[:, 1] < 0)):
                raise ValueError("profile drive_curve must be [[v, a], ...] with ascending v and a >= 0, got "
                                 f"{self.drive_curve!r}")
        for name in ("a_lat_max", "v_max", "omega_max", "ds", "drive_limit", "brake_limit"):
            if not getattr(self, name) > 0:
                raise ValueError(f"profile {name} must be positive, got {getattr(self, name)!r}")
        for name in ("speed_margin", "yaw_margin", "accel_factor"):
            if not 0 < getattr(self, name) <= 1:
                raise ValueError(f"profile {name} must be in (0, 1], got {getattr(self, name)!r}")

    @property
    def a_drive(self) -> float:
        """Largest acceleration along the profile [m/s^2]: accel_factor * drive_limit."""
        return self.accel_factor * self.drive_limit

    @property
    def a_brake(self) -> float:
        """Largest deceleration along the profile [m/s^2]: accel_factor * brake_limit."""
        return self.accel_factor * self.brake_limit

    def limit(self, kappa: np.ndarray) -> np.ndarray:
        """The pointwise speed limit [m/s] at curvature(s) kappa."""
        k = np.maximum(np.abs(kappa), 1e-12)
        return np.minimum.reduce([np.sqrt(self.a_lat_max / k), self.yaw_margin * self.omega_max / k,
                                  np.full_like(k, self.speed_margin * self.v_max)])

    def build(self, track: Track) -> Profile:
        """The profile on `track`: periodic on a closed track; on an open one from and to the pointwise limit."""
        n = max(2, int(np.ceil(track.length / self.ds)))
        s = np.union1d(np.linspace(0.0, track.length, n + 1), np.append(track.starts, track.length))
        # at a segment end the tighter of the two segments' limits applies
        kappa = np.maximum(np.abs(track.curvature(s)), np.abs(track.curvature(s - 1e-9)))
        return self.build_on(s, kappa, track.closed)

    def build_on(self, s: np.ndarray, kappa: np.ndarray, closed: bool) -> Profile:
        """The profile on any path given by its curvature kappa at progress s (s[0] = 0, s[-1] = its length; on a
        closed path s[-1] is s[0] one lap later)."""
        s, w_lim = np.asarray(s, dtype=float), self.limit(np.asarray(kappa, dtype=float)) ** 2
        if closed:  # start both passes at the lowest limit
            first = int(np.argmin(w_lim[:-1]))
            order = np.r_[first:len(s) - 1, 0:first + 1]
            dist = np.concatenate([[0.0], np.cumsum(np.diff(s)[np.r_[first:len(s) - 1, 0:first]])])
            w = self._passes(dist, w_lim[order], np.asarray(kappa, float)[order])
            v = np.empty(len(s))
            v[order] = np.sqrt(w)
            v[-1] = v[0]
        else:
            v = np.sqrt(self._passes(s, w_lim, np.asarray(kappa, float)))
        return Profile(s=s, v=v, length=float(s[-1]), closed=closed)


    def _passes(self, dist: np.ndarray, w_lim: np.ndarray, kappa: np.ndarray) -> np.ndarray:
        """Squared speeds of the passes over progress `dist` (closed form, or step by step on a g-g-v diagram)."""
        if self.friction == "separate" and self.drive_curve is None:
            return _passes(dist, w_lim, self.a_drive, self.a_brake)
        curve = np.asarray(self.drive_curve if self.drive_curve is not None else [[0.0, self.drive_limit]], float)
        ellipse = self.friction == "ellipse"
        return _ggv_passes(np.diff(dist).tolist(), w_lim.tolist(), np.abs(kappa).tolist(), curve[:, 0].tolist(),
                           (self.accel_factor * curve[:, 1]).tolist(), self.a_brake, self.a_lat_max if ellipse
                           else math.inf)


def envelope(vehicle: Vehicle) -> dict[str, float]:
    """The profile's limits from a vehicle envelope (a scenario's `vehicle:`): its top speed, yaw-rate bound and
    acceleration bounds (less and plus the rolling resistance mu*g); BARC's give the defaults."""
    return {"v_max": vehicle.speed[1], "omega_max": vehicle.yaw_rate,
            "drive_limit": vehicle.accel[1] - _CAR.mu * _CAR.g, "brake_limit": -vehicle.accel[0] + _CAR.mu * _CAR.g}


def _ggv_passes(steps: list[float], w_lim: list[float], kappa: list[float], v_curve: list[float],
                a_curve: list[float], a_brake: float, a_lat: float) -> np.ndarray:
    """The forward pass at the drive limit a(v) and the backward pass at the braking limit, each scaled by the grip
    the lateral acceleration v^2 kappa leaves of a_lat (a friction ellipse; a_lat = inf: none)."""
    def grip(w: float, k: float) -> float:
        ratio = w * k / a_lat
        return math.sqrt(1.0 - ratio * ratio) if ratio < 1.0 else 0.0

    w = list(w_lim)
    for i, ds in enumerate(steps):
        drive = float(np.interp(math.sqrt(w[i]), v_curve, a_curve))
        w[i + 1] = min(w[i + 1], w[i] + 2.0 * drive * grip(w[i], kappa[i]) * ds)
    for i in range(len(steps) - 1, -1, -1):
        w[i] = min(w[i], w[i + 1] + 2.0 * a_brake * grip(w[i + 1], kappa[i + 1]) * steps[i])
    return np.asarray(w)


def _passes(dist: np.ndarray, w_lim: np.ndarray, a_drive: float, a_brake: float) -> np.ndarray:
    """Squared speeds of the forward (drive) and backward (brake) passes over progress `dist`, combined."""
    forward = 2 * a_drive * dist + np.minimum.accumulate(w_lim - 2 * a_drive * dist)
    backward = (np.minimum.accumulate((w_lim + 2 * a_brake * dist)[::-1]) - 2 * a_brake * dist[::-1])[::-1]
    return np.minimum(forward, backward)  # both include the pointwise limit (the j = i term)


@dataclass(frozen=True, eq=False)
class Profile:
    """A computed velocity profile: speeds v [m/s] at grid progress s [m]; `profile(s)` interpolates."""

    s: np.ndarray
    v: np.ndarray
    length: float
    closed: bool
    _grid: tuple[list[float], list[float]] = field(init=False, repr=False)
    """s and v as lists, for the plain-float path of one point."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "_grid", (np.asarray(self.s, float).tolist(), np.asarray(self.v, float).tolist()))

    def __call__(self, s: np.ndarray | float) -> np.ndarray | float:
        """Speed at progress s (periodic on a closed track)."""
        if isinstance(s, (float, int)):
            return self._at(s)
        s = np.mod(s, self.length) if self.closed else np.clip(s, 0.0, self.length)
        out = np.interp(s, self.s, self.v)
        return float(out) if np.ndim(out) == 0 else out

    def _at(self, s: float) -> float:
        """`__call__` of one float: np.interp's formula (exact grid hits, slope times offset) in plain floats."""
        s = s % self.length if self.closed else min(max(s, 0.0), self.length)
        grid, v = self._grid
        if not s < grid[-1]:
            return v[-1] if s >= grid[-1] else math.nan  # past the end, or NaN
        if s <= grid[0]:
            return v[0]
        j = bisect_right(grid, s) - 1
        if grid[j] == s:
            return v[j]
        return (v[j + 1] - v[j]) / (grid[j + 1] - grid[j]) * (s - grid[j]) + v[j]

    @property
    def lap_time(self) -> float:
        """Time to drive the whole track at the profile speed [s]: the integral of ds / v (trapezoidal rule)."""
        return float(np.trapezoid(1.0 / self.v, self.s))
