"""TS-MHE: the paper's moving horizon estimator of x = [vx, vy, omega] from measured y = [vx, omega] (SPEC.md 5).

At step k the window holds the last n <= N samples i = j..k (j = k - n + 1): measurements y_i and the inputs
u_j..u_{k-1} applied between them. The estimator solves the quadratic program

    min   |x_j - xbar|^2_W  +  sum_{i=j}^{k-1} |w_i|^2_Q  +  sum_{i=j}^{k} |y_i - H x_i|^2_R
    s.t.  x_{i+1} = A_i x_i + B_i u_i + C_i + w_i,      X_MIN <= x_i <= X_MAX  (the region X_d),

and returns x_k. The decision variables are the window's states X = [x_j, ..., x_k] (3n, 30 for N = 10; sparse
form, w_i = x_{i+1} - A_i x_i - B_i u_i - C_i eliminated): the Hessian is block tridiagonal and X_d is a box.

- Model: (A_i, B_i, C_i) = model.matrices([xhat_i, u_i]), the TS model blended at the estimate returned at step i
  and the applied input. Each transition is built once, when u_i arrives, and cached for the whole window, so a
  step costs one `matrices` call.
- Weights: the paper's Q (on w) and R (on s = y - H x) are cost weights, not covariances.
- Arrival cost (the paper has none): a prior on the window's first state. When the window slides from j to j + 1
  the prior becomes the last solution's estimate of x_{j+1} (smoothing prior), and its covariance takes one EKF
  step through the sample that leaves the window, P <- A_j (P - P H' (H P H' + Rn)^-1 H P) A_j' + Qn, with the
  noise covariances implied by the weights, Qn = Q^-1 and Rn = R^-1; the weight is W = P^-1. The covariance starts
  at `P0` (same units) around the x0 given to `reset`. Scaling Q, R, P0 together leaves the estimate unchanged.
- X_d: hard bounds on every window state by default. They can never make the QP infeasible, because the process
  noises w are free (any trajectory inside X_d is reachable); `soft_penalty` makes them soft instead.
- Speed: when the unconstrained minimizer (one linear solve) already lies in X_d it is the solution; only
  otherwise the box-constrained QP goes to the qpsolvers back-end, warm started from the last trajectory.
- Failures never raise: a non-finite or impossible measurement (far outside X_d), a non-finite input or model
  output, or a solver failure make the step fall back to `model.predict(xhat_{k-1}, u_{k-1})` (the prior before any
  estimate), counted in `info["mhe_failed"]`. A rejected measurement stays out of later windows. The estimate is
  always finite and inside X_d (clipped as a last resort, counted in `info["mhe_clipped"]`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import qpsolvers

from testbench.blocks import BlockContext, register, settings_from
from testbench.envelope import BOUND_TOL, X_MAX, X_MIN
from testbench.errors import InputError
from testbench.model.base import PredictionModel

MEASURED = (0, 2)
"""Indices of the measured states (vx, omega) in x: H = I[MEASURED]."""
MODELS = ("ts", "physics")
_X_MID = 0.5 * (X_MIN + X_MAX)


def float_tuple(value: Any, n: int, name: str, low: float | None = 0.0, strict: bool = True) -> tuple[float, ...]:
    """A settings vector as n finite floats (YAML gives lists; one number is repeated), each > low (>= low if
    not strict; no bound if low is None). Raises ValueError, which `settings_from` turns into an InputError."""
    try:
        out = tuple(float(v) for v in np.broadcast_to(np.asarray(value, dtype=float), (n,)))
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n} numbers, got {value!r}") from None
    bad = not all(np.isfinite(out)) or (low is not None and (min(out) <= low if strict else min(out) < low))
    if bad:
        bound = "" if low is None else f" {'>' if strict else '>='} {low:g}"
        raise ValueError(f"{name} must be {n} finite numbers{bound}, got {value!r}")
    return out


def check_model_name(model: str) -> None:
    """The `model` setting of the estimator blocks: "ts" or "physics"."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")


def estimator_model(name: str, context: BlockContext) -> PredictionModel:
    """The prediction model an estimator factory asked for: the scenario's TS model or the physics model."""
    if name == "physics":
        from testbench.model.physics import PhysicsModel

        return PhysicsModel(step=context.step)
    model = context.model()
    if abs(model.step - context.step) > 1e-9:
        raise InputError(f"the TS model is discrete at {model.step} s, the loop step is {context.step} s",
                         key="estimator.model")
    return model


def plausible(y: np.ndarray, margin: float) -> bool:
    """Whether a measurement [vx, omega] is finite and within X_d widened by `margin` times its width."""
    lo, hi = X_MIN[list(MEASURED)], X_MAX[list(MEASURED)]
    pad = margin * (hi - lo)
    return bool(np.all(np.isfinite(y)) and np.all(y >= lo - pad) and np.all(y <= hi + pad))


def initial_state(x0: np.ndarray) -> np.ndarray:
    """A block's starting estimate: x0 inside X_d, unknown (non-finite) entries at the middle of X_d."""
    x0 = np.asarray(x0, dtype=float).reshape(3)
    return np.clip(np.where(np.isfinite(x0), x0, _X_MID), X_MIN, X_MAX)


@dataclass
class MHESettings:
    """Settings of the TS-MHE block (defaults: the paper's tuning, SPEC.md section 5)."""

    horizon: int = 10
    """Number of measurements in the window (N); N - 1 transitions."""
    Q: tuple[float, float, float] = (0.125, 0.25, 0.125)
    """Cost weight of the process noise w on [vx, vy, omega] (paper: 0.5*diag(0.25, 0.5, 0.25))."""
    R: tuple[float, float] = (0.25, 0.25)
    """Cost weight of the measurement residual s on [vx, omega] (paper: 0.5*diag(0.5, 0.5))."""
    P0: tuple[float, float, float] = (10.0, 10.0, 10.0)
    """Initial arrival covariance (diagonal) of x0, in the units of Qn = Q^-1 and Rn = R^-1."""
    soft_penalty: float | None = None
    """None: X_d is a hard constraint. A number rho: soft, with one slack e >= 0 per state shared by the window
    and the cost rho*(|e|^2 + sum(e)); the returned estimate is still clipped into X_d."""
    solver: str = "daqp"
    """qpsolvers back-end for the steps where X_d is active (any name in qpsolvers.available_solvers)."""
    reject_margin: float = 0.25
    """A measurement farther outside X_d than this fraction of the X_d width is impossible and rejected."""
    model: str = "ts"
    """Prediction model: "ts" (the scenario's learned TS model) or "physics" (PhysicsModel)."""

    def __post_init__(self) -> None:
        if int(self.horizon) != self.horizon or self.horizon < 2:
            raise ValueError(f"horizon must be an integer >= 2, got {self.horizon!r}")
        self.horizon = int(self.horizon)
        self.Q = float_tuple(self.Q, 3, "Q")
        self.R = float_tuple(self.R, 2, "R")
        self.P0 = float_tuple(self.P0, 3, "P0")
        if self.soft_penalty is not None:
            self.soft_penalty = float_tuple(self.soft_penalty, 1, "soft_penalty")[0]
        if self.solver not in qpsolvers.available_solvers:
            raise ValueError(f"solver {self.solver!r} is not available; available: {qpsolvers.available_solvers}")
        self.reject_margin = float_tuple(self.reject_margin, 1, "reject_margin", strict=False)[0]
        check_model_name(self.model)


class TSMHE:
    """Moving horizon estimator on a `PredictionModel` (the TS model in the paper); see the module docstring.

    `info` after each step: `mhe_failed` (1 if the step fell back to the model), `mhe_clipped` (1 if the estimate
    had to be clipped into X_d), `mhe_qp_us` (wall time of building and solving the QP, microseconds).
    """

    def __init__(self, model: PredictionModel, settings: MHESettings | None = None):
        self.model = model
        self.settings = s = settings or MHESettings()
        n = s.horizon
        self._q_diag = np.tile(s.Q, n - 1)
        self._r = np.asarray(s.R)
        self._qn = np.diag(1.0 / np.asarray(s.Q))
        self._rn = np.diag(1.0 / self._r)
        self._lo, self._hi = np.tile(X_MIN, n), np.tile(X_MAX, n)
        self._q_col = np.concatenate([np.zeros(3), self._q_diag])  # weights of the rows of L X - d
        blk, r, c = np.meshgrid(np.arange(n - 1), np.arange(3), np.arange(3), indexing="ij")
        self._sub_rows, self._sub_cols = (3 * (blk + 1) + r).ravel(), (3 * blk + c).ravel()  # blocks (i+1, i)
        self._meas = (3 * np.arange(n)[:, None] + np.array(MEASURED)).ravel()  # measured entries of X
        self.info: dict[str, float] = {}
        self.reset(0, _X_MID, np.zeros(2))

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None:
        """Empty the window; x0 is the prior of the first state (weight P0^-1), u0 the input before t_0."""
        n = self.settings.horizon
        self._count = 0  # samples in the window
        self._y = np.zeros((n, 2))
        self._y_ok = np.zeros(n, dtype=bool)
        self._a = np.zeros((n - 1, 3, 3))
        self._c = np.zeros((n - 1, 3))  # B_i u_i + C_i
        self._xs = np.zeros((n, 3))  # last window trajectory (warm start, smoothing prior)
        self._prior = initial_state(x0)
        self._cov = np.diag(self.settings.P0)
        self._x = self._prior.copy()
        u0 = np.asarray(u0, dtype=float).reshape(2)
        self._u = np.where(np.isfinite(u0), u0, 0.0)
        self.info = {"mhe_failed": 0.0, "mhe_clipped": 0.0, "mhe_qp_us": 0.0}

    def make_step(self, y: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """y_k = [vx_meas, omega_meas], u_prev = u_{k-1} -> xhat_k = [vx, vy, omega]."""
        y = np.asarray(y, dtype=float).reshape(2)
        u = np.asarray(u_prev, dtype=float).reshape(2)
        failed = not np.all(np.isfinite(u))
        if failed:
            u = self._u  # hold the last finite input
        self._u = u
        if self._count > 0:
            a, b, c = self.model.matrices(np.concatenate([self._x, u]))
            if self._count == self.settings.horizon:
                self._slide()
            i = self._count - 1
            self._a[i], self._c[i] = a, b @ u + c
        n = self._count
        ok = plausible(y, self.settings.reject_margin)
        self._y[n], self._y_ok[n] = (y if ok else 0.0), ok  # a rejected sample gets weight 0 (and no NaN)
        self._count = n = n + 1
        failed |= not ok

        qp_us = 0.0
        traj = None
        if not failed:
            start = time.perf_counter()
            traj = self._solve(n)
            qp_us = 1e6 * (time.perf_counter() - start)
        if traj is None:
            failed = True
            x = self.model.predict(self._x, u) if n > 1 else self._prior
            x = np.where(np.isfinite(x), x, self._x)
            self._xs[n - 1] = x
        else:
            self._xs[:n] = traj
            x = traj[-1]
        clipped = bool(np.any(x < X_MIN - BOUND_TOL) or np.any(x > X_MAX + BOUND_TOL))
        self._x = np.clip(x, X_MIN, X_MAX)
        self.info = {"mhe_failed": float(failed), "mhe_clipped": float(clipped), "mhe_qp_us": qp_us}
        return self._x.copy()

    def _slide(self) -> None:
        """Drop the oldest sample: move the prior to the last estimate of x_{j+1}, one EKF step on its covariance."""
        p = self._cov
        if self._y_ok[0]:
            ph = p[:, MEASURED]
            p = p - ph @ np.linalg.solve(ph[MEASURED, :] + self._rn, ph.T)
        p = self._a[0] @ p @ self._a[0].T + self._qn
        self._cov = 0.5 * (p + p.T)
        self._prior = self._xs[1].copy()
        for arr in (self._y, self._y_ok, self._a, self._c, self._xs):
            arr[:-1] = arr[1:]
        self._count -= 1

    def _solve(self, n: int) -> np.ndarray | None:
        """The window's state trajectory (n, 3) minimizing the MHE cost, or None if the solver failed."""
        m = 3 * n
        # residuals r = L X - d: r_0 = x_j - xbar (weight W), r_{i+1} = x_{i+1} - A_i x_i - c_i = w_i (weight Q);
        # the cost is X' hess X + 2 grad' X + const, i.e. twice qpsolvers' 1/2 x' P x + q' x with (P, q) = (hess, grad)
        lmat = np.eye(m)
        lmat[self._sub_rows[:9 * (n - 1)], self._sub_cols[:9 * (n - 1)]] = -self._a[:n - 1].ravel()
        w0 = np.linalg.inv(self._cov)
        wl = self._q_col[:m, None] * lmat
        wl[:3, :3] = w0
        hess = lmat.T @ wl
        wd = self._q_col[:m] * np.concatenate([self._prior, self._c[:n - 1].ravel()])
        wd[:3] = w0 @ self._prior
        grad = -(lmat.T @ wd)
        meas = self._meas[:2 * n]
        rw = (self._r[None, :] * self._y_ok[:n, None]).ravel()
        hess[meas, meas] += rw
        grad[meas] -= rw * self._y[:n].ravel()
        if not (np.all(np.isfinite(hess)) and np.all(np.isfinite(grad))):
            return None  # never hand non-finite data to a solver
        try:
            traj = np.linalg.solve(hess, -grad)
        except np.linalg.LinAlgError:
            return None
        lo, hi = self._lo[:m], self._hi[:m]
        if not (np.all(traj >= lo - BOUND_TOL) and np.all(traj <= hi + BOUND_TOL)):
            traj = self._solve_constrained(n, hess, grad, lo, hi)
        return traj.reshape(n, 3) if traj is not None and np.all(np.isfinite(traj)) else None

    def _solve_constrained(self, n: int, hess: np.ndarray, grad: np.ndarray, lo: np.ndarray,
                           hi: np.ndarray) -> np.ndarray | None:
        """The QP with X_d (hard bounds, or soft with 3 slacks) through qpsolvers, warm started."""
        init = self._xs[:n].copy()
        if n > 1:
            init[-1] = self._a[n - 2] @ init[-2] + self._c[n - 2]  # the newest state has no estimate yet
        init = np.clip(init.ravel(), lo, hi)
        rho = self.settings.soft_penalty
        try:
            if rho is None:
                x = qpsolvers.solve_qp(hess, grad, lb=lo, ub=hi, solver=self.settings.solver, initvals=init)
            else:
                m = 3 * n
                slack = np.tile(np.eye(3), (n, 1))
                x = qpsolvers.solve_qp(
                    np.block([[hess, np.zeros((m, 3))], [np.zeros((3, m)), rho * np.eye(3)]]),
                    np.concatenate([grad, np.full(3, 0.5 * rho)]),  # (hess, grad) are half the cost's
                    np.block([[np.eye(m), -slack], [-np.eye(m), -slack]]), np.concatenate([hi, -lo]),
                    lb=np.concatenate([np.full(m, -np.inf), np.zeros(3)]), solver=self.settings.solver,
                    initvals=np.concatenate([init, np.zeros(3)]))
        except Exception:  # noqa: BLE001 - any back-end error is a counted solver failure, never a crash
            return None
        return None if x is None else x[:3 * n]


@register("estimator", "ts-mhe")
def make_ts_mhe(settings: Mapping[str, Any], context: BlockContext) -> TSMHE:
    """Factory: `ts-mhe` on the scenario's TS model (or `model: physics`), settings as in `MHESettings`."""
    s = settings_from(MHESettings, settings, "estimator")
    return TSMHE(estimator_model(s.model, context), s)
