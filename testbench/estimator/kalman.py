"""EKF and UKF estimators of x = [vx, vy, omega] from measured y = [vx, omega], on filterpy.

Both run on a `PredictionModel` (the scenario's TS model, or the physics model): step k predicts from xhat_{k-1}
with u_{k-1} (no prediction at the first step: x0 from `reset` is the prior at t_0), then updates with y_k and the
linear measurement H = [[1, 0, 0], [0, 0, 1]].

- `ekf`: `filterpy.kalman.ExtendedKalmanFilter`; the process model is `model.predict` and its Jacobian
  `model.jacobian(x, u)` (exact for the TS model, weight derivatives included).
- `ukf`: `filterpy.kalman.UnscentedKalmanFilter` with `MerweScaledSigmaPoints`; the sigma points go through
  `model.predict` in one batched call, their vx floored at the vehicle's lowest speed (the tyre model is singular at vx = 0).

Like the TS-MHE, a step never raises: a rejected measurement (non-finite, or farther outside X_d than
`reject_margin`) skips the update, a numerical failure restarts the covariance at P0 around the model
prediction; both are counted in `info["kf_failed"]`. The estimate (and the filter's state) is kept inside X_d,
clipped and counted in `info["kf_clipped"]`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter

from testbench.blocks import BlockContext, settings_from
from testbench.columns import InfoColumn
from testbench.envelope import BOUND_TOL, PAPER_NOISE_VARIANCE
from testbench.estimator.mhe import (
    DEFAULT_Q_STD,
    MEASURED,
    check_model_name,
    estimator_model,
    float_tuple,
    initial_state,
    measured_box,
    middle,
    plausible,
)
from testbench.model.base import PredictionModel
from testbench.vehicle import Vehicle

_H = np.eye(3)[list(MEASURED)]
DEFAULT_P0_STD = (0.05, 0.05, 0.05)
"""The initial covariance (std) for BARC."""


@dataclass
class KalmanSettings:
    """Settings of the `ekf` and `ukf` blocks (noise as standard deviations per step)."""

    q_std: tuple[float, float, float] | None = None
    """Process noise std on [vx, vy, omega] per step: the model error the filter allows for; None: `DEFAULT_Q_STD`
    in proportion to the vehicle's envelope (`Vehicle.state_scaled`: exactly it for BARC)."""
    r_std: tuple[float, float] = (PAPER_NOISE_VARIANCE["vx"] ** 0.5, PAPER_NOISE_VARIANCE["omega"] ** 0.5)
    """Measurement noise std on [vx, omega] (default: the paper's noise, 1e-3 m/s and 2e-4 rad/s)."""
    p0_std: tuple[float, float, float] | None = None
    """Initial covariance (std) around the x0 given to `reset`; None: `DEFAULT_P0_STD` in proportion to the
    vehicle's envelope."""
    alpha: float = 0.5
    """UKF sigma-point spread (MerweScaledSigmaPoints alpha); `ukf` only."""
    beta: float = 2.0
    """UKF prior-distribution parameter (2 is optimal for Gaussians); `ukf` only."""
    kappa: float = 0.0
    """UKF secondary scaling parameter; `ukf` only."""
    reject_margin: float = 0.25
    """A measurement farther outside X_d than this fraction of the X_d width is impossible and rejected."""
    model: str = "ts"
    """Prediction model: "ts" (the scenario's learned TS model) or "physics" (PhysicsModel)."""

    def __post_init__(self) -> None:
        if self.q_std is not None:
            self.q_std = float_tuple(self.q_std, 3, "q_std")
        self.r_std = float_tuple(self.r_std, 2, "r_std")
        if self.p0_std is not None:
            self.p0_std = float_tuple(self.p0_std, 3, "p0_std")
        self.alpha = float_tuple(self.alpha, 1, "alpha")[0]
        self.beta = float_tuple(self.beta, 1, "beta", low=None)[0]
        self.kappa = float_tuple(self.kappa, 1, "kappa", low=-3.0)[0]  # n + kappa > 0 for the 3 states
        self.reject_margin = float_tuple(self.reject_margin, 1, "reject_margin", strict=False)[0]
        check_model_name(self.model)


class _ModelEKF(ExtendedKalmanFilter):
    """filterpy's EKF with the nonlinear model step as prediction and its Jacobian as F."""

    def __init__(self, model: PredictionModel):
        super().__init__(dim_x=3, dim_z=2)
        self.model = model

    x: np.ndarray
    F: np.ndarray

    def predict_x(self, u: Any = 0) -> None:  # filterpy's signature; the bench always passes u (2,)
        self.F = self.model.jacobian(self.x, u)[0]
        self.x = self.model.predict(self.x, u)


class _ModelUKF(UnscentedKalmanFilter):
    """filterpy's UKF with all sigma points propagated in one batched `model.predict` call."""

    def __init__(self, model: PredictionModel, points: MerweScaledSigmaPoints, min_speed: float):
        self.model = model
        self.min_speed = min_speed
        super().__init__(dim_x=3, dim_z=2, dt=model.step, hx=_H.__matmul__, fx=self._fx, points=points)

    def _fx(self, sigmas: np.ndarray, dt: float, u: np.ndarray) -> np.ndarray:
        """The model step of the sigma points (n, 3), vx floored at the envelope's lowest speed (the tyre model is
        singular at 0)."""
        sigmas = sigmas.copy()
        sigmas[:, 0] = np.maximum(sigmas[:, 0], self.min_speed)
        return self.model.predict(sigmas, np.broadcast_to(u, (len(sigmas), 2)))

    def compute_process_sigmas(self, dt: float, fx: Any = None, **fx_args: Any) -> None:
        self.sigmas_f = (fx or self.fx)(self.points_fn.sigma_points(self.x, self.P), dt, **fx_args)


class KalmanEstimator:
    """EKF (`unscented=False`) or UKF on a prediction model, as an Estimator block; see the module docstring."""

    info_columns = {
        "kf_failed": InfoColumn("failure", "the step fell back (rejected measurement, numerical failure)",
                                metric="kf_failures", label="KF", color="#bc4c00"),
        "kf_clipped": InfoColumn("diagnostic", "the estimate was clipped into X_d"),
    }

    def __init__(self, model: PredictionModel, settings: KalmanSettings | None = None, unscented: bool = False,
                 vehicle: Vehicle | None = None):
        """`vehicle`: the region X_d the estimate stays in (default BARC's envelope)."""
        self.model = model
        self.settings = s = settings or KalmanSettings()
        self.vehicle = v = vehicle or Vehicle()
        self._lo, self._hi, self._measured_box = v.x_min, v.x_max, measured_box(v)
        self.min_speed = float(v.speed[0])
        """Lowest speed of the envelope [m/s]: below it the loop is handed over (estimator/kinematic.py)."""
        self.unscented = unscented
        self._q = np.diag(np.square(s.q_std if s.q_std is not None else v.state_scaled(DEFAULT_Q_STD, 1)))
        self._r = np.diag(np.square(s.r_std))
        self._p0 = np.diag(np.square(s.p0_std if s.p0_std is not None else v.state_scaled(DEFAULT_P0_STD, 1)))
        self.info: dict[str, float] = {}
        self.reset(0, middle(v), np.zeros(2))

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None:
        """Start a new filter at x0 with covariance P0."""
        s = self.settings
        if self.unscented:
            self._f = _ModelUKF(self.model, MerweScaledSigmaPoints(3, alpha=s.alpha, beta=s.beta, kappa=s.kappa),
                                self.min_speed)
        else:
            self._f = _ModelEKF(self.model)
        self._f.x, self._f.P, self._f.Q, self._f.R = initial_state(x0, self.vehicle), self._p0.copy(), self._q, self._r
        self._first = True
        u0 = np.asarray(u0, dtype=float).reshape(2)
        self._u = np.where(np.isfinite(u0), u0, 0.0)
        self.info = {"kf_failed": 0.0, "kf_clipped": 0.0}

    def make_step(self, y: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """y_k = [vx_meas, omega_meas], u_prev = u_{k-1} -> xhat_k = [vx, vy, omega]."""
        f = self._f
        y = np.asarray(y, dtype=float).reshape(2)
        u = np.asarray(u_prev, dtype=float).reshape(2)
        failed = not np.all(np.isfinite(u))
        if failed:
            u = self._u  # hold the last finite input
        self._u = u
        x_last = f.x.copy()
        try:
            if not self._first:
                f.predict(u=u)
            if plausible(y, self.settings.reject_margin, self._measured_box):
                if self.unscented:
                    f.update(y)
                else:
                    f.update(y, HJacobian=lambda _x: _H, Hx=_H.__matmul__)
            else:
                failed = True
            ok = bool(np.all(np.isfinite(f.x)) and np.all(np.isfinite(f.P)))
        except (np.linalg.LinAlgError, ValueError):
            ok = False
        if not ok:
            failed = True
            x = self.model.predict(x_last, u) if not self._first else x_last
            f.x, f.P = np.where(np.isfinite(x), x, x_last), self._p0.copy()
        self._first = False
        x = np.asarray(f.x, dtype=float)
        lo, hi = self._lo, self._hi
        clipped = bool(np.any(x < lo - BOUND_TOL) or np.any(x > hi + BOUND_TOL))
        f.x = np.clip(x, lo, hi)
        self.info = {"kf_failed": float(failed), "kf_clipped": float(clipped)}
        return f.x.copy()


def _factory(unscented: bool, settings: Mapping[str, Any], context: BlockContext) -> KalmanEstimator:
    s = settings_from(KalmanSettings, settings, "estimator")
    return KalmanEstimator(estimator_model(s.model, context), s, unscented=unscented, vehicle=context.vehicle)


def make_ekf(settings: Mapping[str, Any], context: BlockContext) -> KalmanEstimator:
    """Factory: `ekf` on the scenario's TS model (or `model: physics`), settings as in `KalmanSettings`."""
    return _factory(False, settings, context)


def make_ukf(settings: Mapping[str, Any], context: BlockContext) -> KalmanEstimator:
    """Factory: `ukf` on the scenario's TS model (or `model: physics`), settings as in `KalmanSettings`."""
    return _factory(True, settings, context)
