"""TS-MHE: the paper's moving horizon estimator of x = [vx, vy, omega] from measured y = [vx, omega] (docs/model.md).

At step k the window holds the last n <= N samples i = j..k (j = k - n + 1): measurements y_i and the inputs
u_j..u_{k-1} applied between them. The estimator solves the quadratic program

    min   |x_j - xbar|^2_W  +  sum_{i=j}^{k-1} |w_i|^2_Q  +  sum_{i=j}^{k} |y_i - H x_i|^2_R
    s.t.  x_{i+1} = A_i x_i + B_i u_i + C_i + w_i,      X_MIN <= x_i <= X_MAX  (the region X_d),

and returns x_k. The decision variables are the window's states X = [x_j, ..., x_k] (3n, 30 for N = 10; sparse
form, w_i = x_{i+1} - A_i x_i - B_i u_i - C_i eliminated): the Hessian is block tridiagonal and X_d is a box.

- Model: (A_i, B_i, C_i) = model.matrices([xhat_i, u_i]), the TS model blended at the estimate returned at step i
  and the applied input. Each transition is built once, when u_i arrives, and cached for the whole window, so a
  step costs one `matrices` call.
- Weights (`weights`): `paper`, the paper's Q (on w) and R (on s = y - H x): cost weights, not covariances;
  `covariance`, the inverse noise covariances Q = diag(q_std)^-2 (the process noise: by default `q_scale` times
  the TS model's one-step RMS error on its test data, from the model file) and R = diag(r_std)^-2 (the
  measurement noise: the paper's by default), which makes the window's estimate the maximum-likelihood one.
- Disturbance (`disturbance`): a constant d on the vx and omega transitions, x_{i+1} = A_i x_i + B_i u_i + C_i +
  E d + w_i, estimated with the window's states (its prior: the last window's d with `disturbance_weight` times
  Q). It takes up a constant model error (rolling resistance, mass, another plant) that would otherwise bias the
  estimate; d enters the QP as two more unknowns, eliminated by their Schur complement (a rank-2 update of the
  window's Hessian), so the solver paths stay the same.
- Arrival cost (the paper has none): a prior on the window's first state. When the window slides from j to j + 1
  the prior becomes the last solution's estimate of x_{j+1} (smoothing prior), and its covariance takes one EKF
  step through the sample that leaves the window, P <- A_j (P - P H' (H P H' + Rn)^-1 H P) A_j' + Qn, with the
  noise covariances implied by the weights, Qn = Q^-1 and Rn = R^-1; the weight is W = P^-1. The covariance starts
  at `P0` (same units) around the x0 given to `reset`. Scaling Q, R, P0 together leaves the estimate unchanged.
  It is carried as W, in information form: the measurement update is (W + H' R H)^-1 (the same matrix), and the
  3x3 inverses are closed-form.
- X_d: hard bounds on every window state by default. They can never make the QP infeasible, because the process
  noises w are free (any trajectory inside X_d is reachable); `soft_penalty` makes them soft instead.
- Speed: the window's samples live in one buffer (one copy slides them all); the block-tridiagonal Hessian is
  written in one compiled pass (`testbench.estimator.window`, as is the arrival weight's update). When the
  unconstrained minimizer (one banded Cholesky solve, `testbench.linalg`) already lies in X_d it is the
  solution; only otherwise the box-constrained QP goes to the qpsolvers back-end, warm started from the last
  trajectory.
- Failures never raise: a non-finite or impossible measurement (far outside X_d), a non-finite input or model
  output, or a solver failure make the step fall back to `model.predict(xhat_{k-1}, u_{k-1})` (the prior before any
  estimate), counted in `info["mhe_failed"]`. A rejected measurement stays out of later windows. The estimate is
  always finite and inside X_d (clipped as a last resort, counted in `info["mhe_clipped"]`).
"""
from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal, overload

import numpy as np
import qpsolvers

from testbench.blocks import BlockContext, settings_from
from testbench.columns import InfoColumn
from testbench.envelope import BOUND_TOL, PAPER_NOISE_VARIANCE
from testbench.estimator.window import inside, normal_equations, slide_weight
from testbench.linalg import cholesky_solve
from testbench.model.base import PredictionModel
from testbench.vehicle import BARC, Vehicle

MEASURED = (0, 2)
"""Indices of the measured states (vx, omega) in x: H = I[MEASURED]."""
"""MEASURED = (0, 2) as a slice: basic indexing (a view) of the measured entries of x and of P's columns."""
MODELS = ("ts", "physics")
WEIGHTS = ("paper", "covariance")
DEFAULT_Q_STD = (1e-3, 1e-3, 3e-3)
PAPER_Q = (0.125, 0.25, 0.125)
"""The paper's process-noise weights on [vx, vy, omega] for BARC (0.5 * diag(0.25, 0.5, 0.25))."""
PAPER_R = (0.25, 0.25)
"""The paper's measurement weights on [vx, omega] for BARC (0.5 * diag(0.5, 0.5))."""
PAPER_P0 = (10.0, 10.0, 10.0)
"""The arrival covariance of the first window for BARC."""
"""Process noise std per step of a model that records none (the EKF's default)."""


@overload
def float_tuple(value: Any, n: Literal[1], name: str, low: float | None = 0.0, strict: bool = True) -> tuple[float]:
    ...


@overload
def float_tuple(value: Any, n: Literal[2], name: str, low: float | None = 0.0,
                strict: bool = True) -> tuple[float, float]:
    ...


@overload
def float_tuple(value: Any, n: Literal[3], name: str, low: float | None = 0.0,
                strict: bool = True) -> tuple[float, float, float]:
    ...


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
    return context.model_at_step()


def measured_box(vehicle: Vehicle) -> tuple[float, float, float, float]:
    """The vehicle's X_d on the measured states: (vx low, omega low, vx high, omega high), made once per block
    (`plausible` runs every step)."""
    (lo0, lo1), (hi0, hi1) = vehicle.x_min[list(MEASURED)].tolist(), vehicle.x_max[list(MEASURED)].tolist()
    return lo0, lo1, hi0, hi1


def plausible(y: np.ndarray, margin: float, box: tuple[float, float, float, float]) -> bool:
    """Whether a measurement [vx, omega] is finite and within `box` (`measured_box`) widened by `margin` times
    its width."""
    lo0, lo1, hi0, hi1 = box
    y0, y1 = np.asarray(y, dtype=float).reshape(2).tolist()
    # NaN fails every comparison and +-inf is outside: the range test also rejects non-finite values
    return (lo0 - margin * (hi0 - lo0) <= y0 <= hi0 + margin * (hi0 - lo0)
            and lo1 - margin * (hi1 - lo1) <= y1 <= hi1 + margin * (hi1 - lo1))


def initial_state(x0: np.ndarray, vehicle: Vehicle) -> np.ndarray:
    """A block's starting estimate: x0 inside the vehicle's X_d, unknown (non-finite) entries at its middle."""
    x0 = np.asarray(x0, dtype=float).reshape(3)
    return np.clip(np.where(np.isfinite(x0), x0, middle(vehicle)), vehicle.x_min, vehicle.x_max)


def middle(vehicle: Vehicle) -> np.ndarray:
    """The middle of the vehicle's X_d (the estimate of a state nothing is known of)."""
    return 0.5 * (vehicle.x_min + vehicle.x_max)


@dataclass
class MHESettings:
    """Settings of the TS-MHE block (defaults: the paper's tuning, docs/model.md)."""

    horizon: int = 10
    """Number of measurements in the window (N); N - 1 transitions."""
    Q: tuple[float, float, float] | None = None
    """Cost weight of the process noise w on [vx, vy, omega]; None: the paper's `PAPER_Q` normalised by the
    vehicle's envelope (`Vehicle.state_weights`: exactly `PAPER_Q` for BARC)."""
    R: tuple[float, float] | None = None
    """Cost weight of the measurement residual s on [vx, omega]; None: the paper's `PAPER_R` normalised alike."""
    P0: tuple[float, float, float] | None = None
    """Initial arrival covariance (diagonal) of x0, in the units of Qn = Q^-1 and Rn = R^-1; None: `PAPER_P0`
    normalised alike (as a covariance: it grows with the square of the range)."""
    weights: str = "paper"
    """`paper`: Q and R above; `covariance`: Q = diag(q_std)^-2, R = diag(r_std)^-2 (Q and R are not used)."""
    q_std: tuple[float, float, float] | None = None
    """`covariance`: process noise std per step on [vx, vy, omega]; None: `q_scale` times the TS model's recorded
    one-step RMS error on its test data (`provenance.accuracy.process_noise_std`), else (1e-3, 1e-3, 3e-3)."""
    q_scale: float = 3.0
    """`covariance` without `q_std`: the model's test-set error is an average over the envelope; in closed loop
    its one-step error measured 1.4 to 1.9 times that in mpc_tracking and 3 to 8 times in paper_racing at the
    limits (docs/model.md), so the process noise is taken this many times larger."""
    r_std: tuple[float, float] = (PAPER_NOISE_VARIANCE["vx"] ** 0.5, PAPER_NOISE_VARIANCE["omega"] ** 0.5)
    """`covariance`: measurement noise std on [vx, omega] (default: the paper's noise)."""
    disturbance: bool = False
    """Estimate a constant disturbance on the vx and omega transitions with the window (module docstring)."""
    disturbance_weight: float = 10.0
    """Weight of the disturbance's prior (the last window's estimate) relative to Q: with the N - 1 = 9
    transitions of the window it moves about 9 / (9 + 10) of the way to the window's evidence per step."""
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
        if self.Q is not None:
            self.Q = float_tuple(self.Q, 3, "Q")
        if self.R is not None:
            self.R = float_tuple(self.R, 2, "R")
        if self.P0 is not None:
            self.P0 = float_tuple(self.P0, 3, "P0")
        if self.soft_penalty is not None:
            self.soft_penalty = float_tuple(self.soft_penalty, 1, "soft_penalty")[0]
        if self.solver not in qpsolvers.available_solvers:
            raise ValueError(f"solver {self.solver!r} is not available; available: {qpsolvers.available_solvers}")
        self.reject_margin = float_tuple(self.reject_margin, 1, "reject_margin", strict=False)[0]
        check_model_name(self.model)
        if self.weights not in WEIGHTS:
            raise ValueError(f"weights must be one of {WEIGHTS}, got {self.weights!r}")
        if self.q_std is not None:
            self.q_std = float_tuple(self.q_std, 3, "q_std")
        self.r_std = float_tuple(self.r_std, 2, "r_std")
        self.disturbance_weight = float_tuple(self.disturbance_weight, 1, "disturbance_weight")[0]
        self.q_scale = float_tuple(self.q_scale, 1, "q_scale")[0]


class TSMHE:
    """Moving horizon estimator on a `PredictionModel` (the TS model in the paper); see the module docstring.

    `info` after each step: `mhe_failed` (1 if the step fell back to the model), `mhe_clipped` (1 if the estimate
    had to be clipped into X_d), `mhe_qp_us` (wall time of building and solving the QP, microseconds).
    """

    info_columns = {
        "mhe_failed": InfoColumn("failure", "the step fell back to the model's prediction (solver failure)",
                                 metric="mhe_failures", label="MHE", color="#8250df"),
        "mhe_clipped": InfoColumn("diagnostic", "the estimate was clipped into X_d"),
        "mhe_qp_us": InfoColumn("diagnostic", "wall time of building and solving the step's QP", unit="µs"),
    }

    def __init__(self, model: PredictionModel, settings: MHESettings | None = None, vehicle: Vehicle | None = None):
        """`vehicle`: the region X_d the estimate stays in (default BARC's envelope)."""
        self.model = model
        self.settings = s = settings or MHESettings()
        self.vehicle = v = vehicle or Vehicle()
        self.min_speed = float(v.speed[0])
        """Lowest speed of the envelope [m/s]: below it the loop is handed over (estimator/kinematic.py)."""
        self._x_lo, self._x_hi = v.x_min.tolist(), v.x_max.tolist()
        self._measured_box = measured_box(v)
        n = s.horizon
        self._q, self._r = self.weights(model, s, v)
        self._p0 = np.asarray(s.P0 if s.P0 is not None else v.state_scaled(PAPER_P0, 2))
        self._qd = self._q[list(MEASURED)]  # E' Q E: the weights of the disturbed rows
        self._qn = np.diag(1.0 / self._q)
        self._lo, self._hi = np.tile(v.x_min, n), np.tile(v.x_max, n)
        self._lo_tol, self._hi_tol = self._lo - BOUND_TOL, self._hi + BOUND_TOL
        self._hess = [np.zeros((3 * i, 3 * i)) for i in range(n + 1)]  # per window length
        self._rhs = np.zeros(3 * n)
        self._factor = np.zeros((3 * n, 3 * n))
        self.info: dict[str, float] = {}
        self.reset(0, middle(v), np.zeros(2))

    @staticmethod
    def weights(model: PredictionModel, s: MHESettings, vehicle: Vehicle = BARC) -> tuple[np.ndarray, np.ndarray]:
        """The diagonal weights (Q (3,), R (2,)) the settings give for this model and vehicle (see
        `MHESettings.weights`)."""
        if s.weights == "paper":
            return (np.asarray(s.Q if s.Q is not None else vehicle.state_weights(PAPER_Q)),
                    np.asarray(s.R if s.R is not None else vehicle.state_scaled(PAPER_R, -2, MEASURED)))
        recorded = getattr(model, "provenance", {}).get("accuracy", {}).get("process_noise_std")
        q_std: tuple[float, ...] = (s.q_std if s.q_std is not None
                                    else tuple(s.q_scale * recorded[k] for k in ("vx", "vy", "omega")) if recorded
                                    else vehicle.state_scaled(DEFAULT_Q_STD, 1))
        return 1.0 / np.square(q_std), 1.0 / np.square(s.r_std)

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None:
        """Empty the window; x0 is the prior of the first state (weight P0^-1), u0 the input before t_0."""
        n = self.settings.horizon
        self._count = 0  # samples in the window
        # one row per sample i: its measurement weights R (0 for a rejected sample) and R y, the last window
        # trajectory x_i (warm start, smoothing prior), and the transition to sample i + 1: A_i and c_i = B_i u_i + C_i
        self._samples = buf = np.zeros((n, 19))
        self._rw, self._ry, self._xs = buf[:, 0:2], buf[:, 2:4], buf[:, 4:7]
        self._a, self._c = buf[:, 7:16].reshape(n, 3, 3), buf[:, 16:19]
        self._prior = initial_state(x0, self.vehicle)
        self._w0 = np.diag(1.0 / self._p0)  # arrival weight W = P^-1
        self._x = self._prior.copy()
        u0 = np.asarray(u0, dtype=float).reshape(2)
        self._u = np.where(np.isfinite(u0), u0, 0.0)
        self._d = [0.0, 0.0]  # the disturbance on vx and omega (`disturbance`)
        self.info = {"mhe_failed": 0.0, "mhe_clipped": 0.0, "mhe_qp_us": 0.0}
        if self.settings.disturbance:
            self.info.update(mhe_d_vx=0.0, mhe_d_omega=0.0)

    def make_step(self, y: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """y_k = [vx_meas, omega_meas], u_prev = u_{k-1} -> xhat_k = [vx, vy, omega]."""
        y = np.asarray(y, dtype=float).reshape(2)
        u = np.asarray(u_prev, dtype=float).reshape(2)
        failed = not (math.isfinite(u[0]) and math.isfinite(u[1]))
        if failed:
            u = self._u  # hold the last finite input
        self._u = u
        if self._count > 0:
            a, b, c = self.model.matrices(np.concatenate([self._x, u]))
            if self._count == self.settings.horizon:
                self._slide()
            i = self._count - 1
            self._a[i] = a
            np.matmul(b, u, out=self._c[i])
            self._c[i] += c
        n = self._count
        ok = plausible(y, self.settings.reject_margin, self._measured_box)
        if ok:
            self._rw[n], self._ry[n] = self._r, self._r * y
        else:  # a rejected sample gets weight 0 (and no NaN)
            self._rw[n], self._ry[n] = 0.0, 0.0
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
        # into X_d (plain floats: three numbers); beyond the round-off tolerance it counts as clipped
        (v0, v1, v2), (lo0, lo1, lo2), (hi0, hi1, hi2) = x.tolist(), self._x_lo, self._x_hi
        clipped = not (lo0 - BOUND_TOL <= v0 <= hi0 + BOUND_TOL and lo1 - BOUND_TOL <= v1 <= hi1 + BOUND_TOL
                       and lo2 - BOUND_TOL <= v2 <= hi2 + BOUND_TOL)
        self._x = np.array([min(max(v0, lo0), hi0), min(max(v1, lo1), hi1), min(max(v2, lo2), hi2)])
        self.info = {"mhe_failed": float(failed), "mhe_clipped": float(clipped), "mhe_qp_us": qp_us}
        if self.settings.disturbance:
            self.info.update(mhe_d_vx=self._d[0], mhe_d_omega=self._d[1])
        return self._x.copy()

    def _slide(self) -> None:
        """Drop the oldest sample: move the prior to the last estimate of x_{j+1}, one EKF step on its covariance."""
        slide_weight(self._w0, self._rw[0], self._a[0], self._qn, self._w0)
        self._prior = self._xs[1].copy()
        self._samples[:-1] = self._samples[1:]
        self._count -= 1

    def _solve(self, n: int) -> np.ndarray | None:
        """The window's state trajectory (n, 3) minimizing the MHE cost, or None if the solver failed."""
        # residuals r = L X - d: r_0 = x_j - xbar (weight W), r_{i+1} = x_{i+1} - A_i x_i - c_i = w_i (weight Q),
        # plus the measurements. The cost is X' hess X - 2 rhs' X + const, hess = L' W L + H' R H (block
        # tridiagonal: diagonal blocks D_i, off-diagonal blocks -Q A_i), rhs = L' W d + H' R y; qpsolvers' form is
        # 1/2 x' P x + q' x with (P, q) = (hess, -rhs).
        k, m = n - 1, 3 * n
        hess, rhs_flat = self._hess[n], self._rhs[:m]
        if not normal_equations(self._w0, self._prior, self._a, self._c, self._q, self._rw[:n], self._ry[:n],
                                hess, rhs_flat):
            return None  # never hand non-finite data to a solver
        border = self._disturbance_terms(n) if self.settings.disturbance and k else None
        if border is not None:  # eliminate d: hess - B Hdd^-1 B', rhs - B Hdd^-1 r_d (Hdd is diagonal)
            b_d, h_dd, r_d = border
            hess = hess - (b_d / h_dd) @ b_d.T
            rhs_flat = rhs_flat - b_d @ (r_d / h_dd)
        traj = np.empty(m)
        if not cholesky_solve(hess, rhs_flat, 5 if border is None else m - 1, self._factor[:m, :m], traj):
            return None  # block tridiagonal (3 x 3 blocks: 5 entries off the diagonal) unless d couples them all
        if not inside(traj, self._lo_tol[:m], self._hi_tol[:m]):  # inside the (finite) box: finite
            solved = self._solve_constrained(n, hess, -rhs_flat, self._lo[:m], self._hi[:m])
            if solved is None or not math.isfinite(sum(solved.tolist())):
                return None
            traj = solved
        if border is not None:
            self._d = ((r_d - b_d.T @ traj) / h_dd).tolist()
        return traj.reshape(n, 3)

    def _disturbance_terms(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The disturbance's rows of the window's normal equations: B (3n, 2) coupling it to the states, the
        diagonal of its own block Hdd (2,) and its right-hand side r_d (2,). For the transition residual
        r_i = x_{i+1} - A_i x_i - c_i - E d (weight Q): B[x_i] += A_i' Q E, B[x_{i+1}] -= Q E, Hdd = (n - 1) E'QE
        + W_d, r_d = -sum_i E'Q c_i + W_d dbar, with the prior W_d = disturbance_weight E'QE around the last d."""
        k, qd = n - 1, self._qd
        b_d = np.zeros((n, 3, 2))
        b_d[:k] = self._a[:k, list(MEASURED), :].transpose(0, 2, 1) * qd
        b_d[1:, 0, 0] -= qd[0]
        b_d[1:, 2, 1] -= qd[1]
        prior = self.settings.disturbance_weight * qd
        h_dd = k * qd + prior
        r_d = -qd * self._c[:k, list(MEASURED)].sum(axis=0) + prior * np.asarray(self._d)
        return b_d.reshape(3 * n, 2), h_dd, r_d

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


def make_ts_mhe(settings: Mapping[str, Any], context: BlockContext) -> TSMHE:
    """Factory: `ts-mhe` on the scenario's TS model (or `model: physics`), settings as in `MHESettings`."""
    s = settings_from(MHESettings, settings, "estimator")
    return TSMHE(estimator_model(s.model, context), s, context.vehicle)
