"""The path-following law of the reference sources that drive along a path: the racing planner (a track), the
`path` reference (a polyline, or a lateral position along a straight or curved road) and ISO 3888-2.

Given the car's lateral error e_y (left of the path positive) and heading error e_psi to the path, and for each
preview row i its reference speed v_i and the path curvature kappa_i there (averaged over the distance driven
in `smoothing_time`: a curvature step becomes a ramp the steering can follow), the yaw-rate reference is

    omega_ref_i = kappa_i v_i - v_i (k_ey e_y + k_epsi sin(e_psi + beta_i)),   clipped to the vehicle's |omega| bound,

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
from typing import Any

import numpy as np

from testbench.model.linearize import steady_states
from testbench.plant.barc import BarcParameters
from testbench.reference.preview import follow_rows, sideslip
from testbench.vehicle import BARC, Vehicle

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

    k_ey: float | None = None
    """Path-following gain on the lateral error [1/m^2]; None: 1 for BARC, over the square of the vehicle's
    length in BARC's (`Vehicle.size_ratio`): the same response in lengths of the car."""
    k_epsi: float | None = None
    """Path-following gain on the heading error [1/m]; None: 2 for BARC (2 * sqrt(k_ey): critically damped),
    over the vehicle's size ratio."""
    smoothing_time: float = 0.3
    """The yaw-rate feed-forward uses the curvature averaged over the distance driven in this time [s], centred:
    a step in curvature becomes a ramp, as the steering needs time (|delta| 0.17 -> -0.17 rad at 0.05 rad per
    step takes 0.23 s). 0 uses the exact piecewise constant curvature."""
    sideslip: bool = True
    """Path following on the course angle psi + beta with the model's steady-state sideslip beta (see above);
    false: on the heading alone (the car then drives k_epsi / k_ey * beta inside the corners)."""

    def __post_init__(self) -> None:
        for name in ("smoothing_time", "k_ey", "k_epsi"):
            if getattr(self, name) is not None and not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")

    def gains(self, vehicle: Vehicle) -> tuple[float, float]:
        """(k_ey, k_epsi) for this vehicle: the settings' own, else BARC's scaled by its size."""
        ratio = vehicle.size_ratio
        return (self.k_ey if self.k_ey is not None else 1.0 / ratio**2,
                self.k_epsi if self.k_epsi is not None else 2.0 / ratio)


def follow(speeds: Sequence[float], curvatures: Sequence[float], e_y: float, e_psi: float, h: float,
           law: np.ndarray) -> list[float]:
    """The yaw-rate references omega_ref_i of the preview rows (speeds v_i, curvatures kappa_i, rows h apart) from
    the errors at row 0, predicted along the preview (`law`: `law_vector`; see the module docstring; compiled:
    `preview.follow_rows`)."""
    out = np.empty(len(speeds))
    follow_rows(np.asarray(speeds, dtype=float), np.asarray(curvatures, dtype=float), e_y, e_psi, h, law, out)
    return out.tolist()


def law_vector(law: FollowingSettings, vehicle: Vehicle, slip_terms: tuple[float, float, float] = SLIP_TERMS
               ) -> np.ndarray:
    """The law's gains for the vehicle, whether it uses the sideslip, the vehicle's yaw-rate bound the references
    are clipped to [rad/s] and the car's sideslip terms (`vehicle_slip_terms`), as `preview.follow_rows` takes
    them."""
    return np.array([*law.gains(vehicle), float(law.sideslip), vehicle.yaw_rate, *slip_terms])


def vehicle_slip_terms(vehicle: Vehicle, model: Any | None) -> tuple[float, float, float]:
    """The sideslip terms (a, b, 1) of beta = kappa (a - b v^2) for the run's car: BARC's single-track values for a
    car of BARC's body (whatever its envelope); for another car fitted by least squares to the steady states of its
    learned model (`model`, the scenario's `model:`) over the envelope's speeds; none (0, 0, 1: no sideslip)
    without a model."""
    if _barc_body(vehicle):
        return SLIP_TERMS
    fit = _steady_fit(vehicle, model)
    return (0.0, 0.0, 1.0) if fit is None else (fit[0], fit[1], 1.0)


def steer_per_curvature(vehicle: Vehicle, model: Any | None, v: float) -> float:
    """delta / kappa of the car turning steadily at speed v [rad m]: l + K v^2 (wheelbase and understeer
    gradient) fitted to the steady states of the model (`model`; for a car of BARC's body without one, BARC's
    physics model), else the kinematic l = 0.6 * the vehicle's length."""
    if model is None and _barc_body(vehicle):
        from testbench.model.physics import PhysicsModel

        model = PhysicsModel()
    fit = _steady_fit(vehicle, model)
    return 0.6 * vehicle.length if fit is None else max(fit[2] + fit[3] * v * v, 1e-6)


def _barc_body(vehicle: Vehicle) -> bool:
    """A car of BARC's width and length: BARC, maybe with another envelope (the envelope says nothing of the tyres)."""
    return (vehicle.width, vehicle.length) == (BARC.width, BARC.length)


def _steady_fit(vehicle: Vehicle, model: Any | None) -> tuple[float, float, float, float] | None:
    """Least-squares fits over the model's steady states at small steering across the envelope's speeds:
    vy / omega = a - b v^2 (the sideslip over the curvature) and delta / kappa = l + K v^2; None without a model or
    with too few steady states."""
    if model is None:
        return None
    speeds = np.linspace(vehicle.speed[0], vehicle.speed[1], 12)
    steer = 0.1 * vehicle.steer
    zeta = steady_states(model, np.repeat(speeds, 2), np.tile([-steer, steer], len(speeds)))
    vx, vy, omega, delta = zeta[:, 0], zeta[:, 1], zeta[:, 2], zeta[:, 3]
    keep = np.isfinite(vy) & (np.abs(omega) > 1e-6)
    if keep.sum() < 3:
        return None
    basis = np.column_stack([np.ones(keep.sum()), vx[keep] ** 2])
    (a, minus_b), *_ = np.linalg.lstsq(basis, vy[keep] / omega[keep], rcond=None)
    (length, gradient), *_ = np.linalg.lstsq(basis, delta[keep] * vx[keep] / omega[keep], rcond=None)
    return float(a), float(-minus_b), float(length), float(gradient)


def context_model(context: Any) -> Any | None:
    """The learned model a run's scenario names (`model:`), None without one."""
    return context.model_at_step() if context.model_path is not None else None


def context_slip_terms(context: Any) -> tuple[float, float, float]:
    """`vehicle_slip_terms` of a run: its vehicle and the model its scenario names (`model:`; none: no model)."""
    return vehicle_slip_terms(context.vehicle, context_model(context))
