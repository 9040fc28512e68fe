"""The path-following law of the reference sources that drive along a path: the racing planner (a track), the
`path` reference (a polyline, or a lateral position along a straight or curved road) and ISO 3888-2.

Given the car's lateral error e_y (left of the path positive) and heading error e_psi to the path, and for each
preview row i its reference speed v_i and the path curvature kappa_i there (averaged over the distance driven
in `smoothing_time`: a curvature step becomes a ramp the steering can follow), the yaw-rate reference is

    omega_ref_i = kappa_i v_i - v_i (k_ey e_y + k_epsi sin(e_psi + beta_i)),   clipped to |omega| <= 1.96 rad/s,

the feed-forward kappa v plus a correction. The car moves along its course psi + beta, not its heading psi:
e_y' = v sin(e_psi + beta) (vy = v tan beta), e_psi' = omega - kappa v. beta is not measured; the law uses the
steady-state sideslip of the car on the current curvature (`steady_sideslip`: without it the car settles
k_epsi / k_ey * beta inside every corner). Linearized and per metre driven the errors obey
e_y'' + k_epsi e_y' + k_ey e_y = 0: a speed-independent spatial response (natural wavenumber sqrt(k_ey) 1/m,
damping k_epsi / (2 sqrt(k_ey))). Along the preview the errors are predicted with these kinematics, so the
correction decays the way the closed loop would make it decay.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from testbench.plant.barc import BarcParameters
from testbench.reference.preview import follow_rows, sideslip

_CAR = BarcParameters()


def steady_sideslip(v: float, kappa: float, p: BarcParameters = _CAR) -> float:
    """Steady-state sideslip angle (vy / vx) of the car driving a circle of curvature kappa at speed v.

    Linear single-track model with the tyres' cornering stiffness b*c*d: beta = kappa*(lr - m*lf*v^2/(C*(lf+lr))).
    On the shipped tracks' 1.43 m radius it is within 0.002 rad of the reference plant's nonlinear steady state
    up to 2 m/s and 0.011 rad above it at 2.7 m/s (where the sideslip itself is small)."""
    return sideslip(v, kappa, *(SLIP_TERMS if p is _CAR else _slip_terms(p)))


def _slip_terms(p: BarcParameters) -> tuple[float, float, float]:
    """The constant factors of `steady_sideslip`: lr, m*lf, b*c*d*(lf+lr) (the same operations, in order)."""
    return p.lr, p.m * p.lf, p.b * p.c * p.d * (p.lf + p.lr)


SLIP_TERMS = _slip_terms(_CAR)


@dataclass
class FollowingSettings:
    """The gains of the path-following law, shared by the reference sources that follow a path."""

    k_ey: float = 1.0
    """Path-following gain on the lateral error [1/m^2]."""
    k_epsi: float = 2.0
    """Path-following gain on the heading error [1/m] (2 * sqrt(k_ey): critically damped)."""
    smoothing_time: float = 0.3
    """The yaw-rate feed-forward uses the curvature averaged over the distance driven in this time [s], centred:
    a step in curvature becomes a ramp, as the steering needs time (|delta| 0.17 -> -0.17 rad at 0.05 rad per
    step takes 0.23 s). 0 uses the exact piecewise constant curvature."""
    sideslip: bool = True
    """Path following on the course angle psi + beta with the model's steady-state sideslip beta (see above);
    false: on the heading alone (the car then drives k_epsi / k_ey * beta inside the corners)."""

    def __post_init__(self) -> None:
        for name in ("smoothing_time", "k_ey", "k_epsi"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")


def follow(speeds: Sequence[float], curvatures: Sequence[float], e_y: float, e_psi: float, h: float,
           law: FollowingSettings, omega_max: float) -> list[float]:
    """The yaw-rate references omega_ref_i of the preview rows (speeds v_i, curvatures kappa_i, rows h apart) from
    the errors at row 0, predicted along the preview, clipped to +-omega_max (the vehicle's yaw-rate bound; see the
    module docstring; compiled: `preview.follow_rows`)."""
    out = np.empty(len(speeds))
    follow_rows(np.asarray(speeds, dtype=float), np.asarray(curvatures, dtype=float), e_y, e_psi, h,
                law_vector(law, omega_max), out)
    return out.tolist()


def law_vector(law: FollowingSettings, omega_max: float) -> np.ndarray:
    """The law's settings, the yaw-rate bound its references are clipped to [rad/s] and the car's sideslip terms
    as `preview.follow_rows` takes them."""
    return np.array([law.k_ey, law.k_epsi, float(law.sideslip), omega_max, *SLIP_TERMS])
