"""Quasi-LPV MPC for velocity tracking: the paper's TS-MPC (`ts-mpc`) and a physics LTV-MPC (`ltv-mpc`).

At every step k, from the estimate x_hat_k and the last input u_{k-1}, it solves one condensed QP over the
input changes du_0..du_{N-1} (hard input and rate bounds, a soft state envelope, a soft terminal box, and a soft
lateral bound when the reference gives `LATERAL_COLUMNS`; the bounds are the run's vehicle's,
`testbench.vehicle.Vehicle`), with stage models scheduled on the previous plan
(`linearize`: the TS model's blended matrices or their Taylor form). The problem, the scheduling, the terminal
ingredients and what happens when the terminal set is out of reach, the solvers, the failures and the `info`
columns are described in docs/model.md (sections "TS-MPC" and "Terminal ingredients"); `QPLayout` names where
each block of the QP sits.

Failures (solver status, non-finite data or solution, an exception, a solve slower than `time_limit_s`) never
raise: the controller applies the previous plan's next input while it lasts, then holds the last input, and
every output is clipped to the input and rate bounds.
"""
from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from testbench.blocks import BlockContext, settings_from
from testbench.columns import InfoColumn
from testbench.controller.condense import CondenseData, clip_rows, condense, free_minimizer, lateral_rollout
from testbench.controller.qplayout import QPLayout
from testbench.controller.terminal import SOURCES, TerminalIngredients, dare_terminal, stored_terminal
from testbench.controller.weights import PAPER_Q, PAPER_R, stage_weights  # noqa: F401 (PAPER_*: its API)
from testbench.envelope import BOUND_TOL
from testbench.model.base import PredictionModel
from testbench.model.linearize import LINEARIZATIONS, linearize, steady_states
from testbench.vehicle import Vehicle

log = logging.getLogger(__name__)

TERMINALS = (*SOURCES, "dare", "none")
NATIVE_SOLVERS = ("daqp", "osqp-native")
_INF = 1e30
"""Bound magnitude the solvers read as infinite."""
_L2_FRACTION = 1e-3
"""Slack L2 weight relative to the L1 weight `soft_penalty`."""
LATERAL_COLUMNS = ("ey", "epsi", "kappa", "ey_min", "ey_max")
"""The reference columns the lateral bound needs (`testbench.blocks.REFERENCE_COLUMNS`)."""
_D_MAX = (0.1, 0.2)
"""Largest disturbance magnitudes per step on vx [m/s] and omega [rad/s] (3 m/s^2 and 6 rad/s^2 of model error)."""
_OSQP_DEFAULTS = {"eps_abs": 1e-6, "eps_rel": 1e-6, "polishing": True, "verbose": False}
"""OSQP needs tight tolerances and polishing to respect the 0.05 rad rate bound to round-off."""
_NO_WARM_START = {"highs"}
"""qpsolvers back-ends that warn on (and ignore) an initial guess."""
_TIME_LIMIT_KEYS = {"daqp": "time_limit", "osqp": "time_limit", "osqp-native": "time_limit",
                    "clarabel": "time_limit", "highs": "time_limit", "scs": "time_limit_secs"}
"""Each solver's own time-limit setting [s] (others rely on the wall-clock check alone)."""


def _qpsolvers_names() -> tuple[str, ...]:
    import qpsolvers

    return tuple(qpsolvers.available_solvers)


@dataclass
class MPCSettings:
    """Tuning of the MPC (defaults: the paper's TS-MPC, docs/model.md)."""

    horizon: int = 6
    """Prediction horizon N (steps of the model, 1/30 s)."""
    Q: tuple[float, float, float] | None = None
    """Diagonal state weights on [vx, vy, omega]; None: the paper's `PAPER_Q` normalised by the vehicle's
    envelope (`Vehicle.state_weights`: exactly `PAPER_Q` for BARC)."""
    R: tuple[float, float] | None = None
    """Diagonal weights on the input changes [d delta, d a] per step; None: the paper's `PAPER_R` normalised by
    the vehicle's rate limits at the loop's step (`Vehicle.input_change_weights`: exactly `PAPER_R` for BARC at
    1/30 s)."""
    linearization: str = "blend"
    """Stage models from the prediction model: `blend` = model.matrices(zeta), the paper's quasi-LPV TS
    instantiation (for the physics model its Taylor linearization); `taylor` = the first-order expansion of
    model.predict at zeta (needs a batched model.jacobian, as TSModel has). They differ in the slopes where the
    rule weights carry part of an input's effect; identification keeps them consistent (docs/model.md)."""
    terminal: str = "sampled"
    """`sampled`: the model's stored LMI design over its local models at sampled steady states, for this
    `linearization`; `vertices`: the stored polytopic LMI design over the model's vertex systems (the paper's
    polytope; `blend` only); either falls back to `dare` (logged) when the model has no such design, as the
    physics model; `dare`: Riccati P and its set at the model's steady state at vx = 1.4 m/s, straight; `none`:
    P = Q, no set. `sampled` is the default: it tracks better (docs/model.md) because the vertex systems, the rule
    consequents at the corners of the scheduling box, force a terminal cost about 300 times larger in vx."""
    solver: str = "daqp"
    """`daqp` (direct call, warm-started active set), `osqp-native` (one persistent osqp.OSQP: set up once,
    updated and warm-started every step) or any qpsolvers name (`osqp`, `clarabel`, ...; via qpsolvers)."""
    solver_options: dict[str, Any] = field(default_factory=dict)
    """Extra keyword settings for the solver (override the built-in OSQP tolerances, for instance)."""
    soft_penalty: float = 1e3
    """L1 weight of the state-envelope and terminal-set slacks (exact penalty); the L2 weight is 1e-3 of it."""
    lateral: bool = True
    """Soft bound on the lateral error e_y, the paper's y_e constraint: when the reference gives the columns
    `LATERAL_COLUMNS` (the racing planner does), e_y and the heading error are predicted along the horizon with the
    linearized Frenet kinematics and ey_min_i - s <= e_y_i <= ey_max_i + s, i = 1..N, with one slack s (an exact
    penalty, as the envelope's). A reference without them leaves the QP as it is."""
    offset_free: bool = False
    """Offset-free tracking: estimate a constant disturbance d on the model's vx and omega rows from the one-step
    prediction error of the estimate, d <- d + L (x_hat_k - A_0 x_hat_{k-1} - B_0 u_{k-1} - C_0 - d), and predict
    with C + d: the tracking targets then hold on the plant, not on the model (model mismatch, rolling
    resistance, another plant)."""
    disturbance_gain: tuple[float, float] = (0.1, 0.1)
    """Observer gains L of the vx and omega disturbances per step, in (0, 1] (time constant about h / L)."""
    reschedule: int = 0
    """Extra re-linearize-and-re-solve passes (0 or 1) with the scheduling taken from the new plan."""
    time_limit_s: float | None = None
    """A solve that takes longer counts as failed (fallback); also passed to solvers that support a limit."""
    model_params: dict[str, float] = field(default_factory=dict)
    """ltv-mpc only: BARC parameter overrides of the physics prediction model (`BarcParameters.with_values`)."""

    def __post_init__(self) -> None:
        self.horizon = int(self.horizon)
        if self.horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {self.horizon}")
        if self.Q is not None:
            self.Q = cast("tuple[float, float, float]", tuple(float(q) for q in self.Q))  # the length: checked below
            if len(self.Q) != 3 or min(self.Q) <= 0.0:
                raise ValueError(f"Q needs 3 positive diagonal weights, got {self.Q}")
        if self.R is not None:
            self.R = cast("tuple[float, float]", tuple(float(r) for r in self.R))
            if len(self.R) != 2 or min(self.R) <= 0.0:
                raise ValueError(f"R needs 2 positive diagonal weights, got {self.R}")
        if self.linearization not in LINEARIZATIONS:
            raise ValueError(f"linearization must be one of {LINEARIZATIONS}, got {self.linearization!r}")
        if self.terminal not in TERMINALS:
            raise ValueError(f"terminal must be one of {TERMINALS}, got {self.terminal!r}")
        if self.terminal == "vertices" and self.linearization != "blend":
            raise ValueError("terminal 'vertices' (the polytopic design over the vertex systems) needs "
                             "linearization 'blend': the Taylor matrices are not blends of the vertices")
        if self.solver not in NATIVE_SOLVERS and self.solver not in _qpsolvers_names():
            raise ValueError(f"solver {self.solver!r} is not available; "
                             f"choose from {NATIVE_SOLVERS + _qpsolvers_names()}")
        if not self.soft_penalty > 0.0:
            raise ValueError(f"soft_penalty must be > 0, got {self.soft_penalty}")
        self.disturbance_gain = cast("tuple[float, float]", tuple(float(g) for g in self.disturbance_gain))
        if len(self.disturbance_gain) != 2 or not all(0.0 < g <= 1.0 for g in self.disturbance_gain):
            raise ValueError(f"disturbance_gain needs 2 gains in (0, 1], got {self.disturbance_gain}")
        if self.reschedule not in (0, 1):
            raise ValueError(f"reschedule must be 0 or 1, got {self.reschedule}")
        if self.time_limit_s is not None and not self.time_limit_s > 0.0:
            raise ValueError(f"time_limit_s must be > 0 (or null), got {self.time_limit_s}")
        if not isinstance(self.solver_options, Mapping) or not isinstance(self.model_params, Mapping):
            raise TypeError("solver_options and model_params must be mappings")


# ---- solver back-ends --------------------------------------------------------------------------------------
# All solve  min 0.5 z'Hz + f'z  s.t.  lower <= [I; G] z <= upper  (daqp's convention: the first n entries of
# lower/upper are simple bounds on z) and return z, or None when the solver reports anything but optimal.
class _Daqp:
    """daqp.solve called directly (no qpsolvers layer), warm-started from the shifted previous solution; first
    the unconstrained minimizer over the first `n_free` variables with the others (the slacks) at 0, which is
    the solution when it satisfies every bound (see the module docstring)."""

    def __init__(self, options: Mapping[str, Any], a_full: np.ndarray, n_free: int):
        import daqp

        self._solve = daqp.solve
        self._options = dict(options)
        self._a_full = a_full  # [I; G] (the MPC fills G in place)
        self._n_free = n_free
        self._factor, self._work = np.zeros((n_free, n_free)), np.zeros(n_free)

    def __call__(self, H, f, G, lower, upper, z0) -> np.ndarray | None:
        z = np.empty(len(f))
        if free_minimizer(H, f, self._n_free, self._a_full, lower, upper, self._factor, self._work, z):
            return z
        z, _, flag, _ = self._solve(H, f, G, upper, lower, primal_start=z0, **self._options)
        return z if flag == 1 else None


class _OsqpNative:
    """One persistent osqp.OSQP: sparsity fixed at set-up (the structural pattern), values updated each call."""

    def __init__(self, options: Mapping[str, Any], a_full: np.ndarray, p_mask: np.ndarray, a_mask: np.ndarray):
        import osqp
        import scipy.sparse as sp

        self._osqp, self._sp = osqp, sp
        self._options = {**_OSQP_DEFAULTS, **options}
        self._a_full = a_full  # [I; G], G a view the MPC fills in place
        self._p_mask_t, self._a_mask_t = np.triu(p_mask).T, a_mask.T
        self._solver: Any = None  # an osqp.OSQP, set up on the first call
        self._solved = osqp.SolverStatus.OSQP_SOLVED

    def _csc(self, dense: np.ndarray, mask_t: np.ndarray):
        cols, rows = np.nonzero(mask_t)
        indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=mask_t.shape[0]))])
        return self._sp.csc_matrix((dense.T[mask_t], rows, indptr), shape=mask_t.T.shape)

    def __call__(self, H, f, G, lower, upper, z0) -> np.ndarray | None:
        if self._solver is None:
            self._solver = self._osqp.OSQP()
            self._solver.setup(self._csc(H, self._p_mask_t), f, self._csc(self._a_full, self._a_mask_t),
                               lower, upper, **self._options)
        else:
            self._solver.update(q=f, l=lower, u=upper, Px=H.T[self._p_mask_t], Ax=self._a_full.T[self._a_mask_t])
            self._solver.warm_start(x=z0)
        res = self._solver.solve(raise_error=False)
        return res.x if res.info.status_val == self._solved else None


class _Qpsolvers:
    """Any qpsolvers back-end; the two-sided rows become one-sided rows G' z <= h (sparse for sparse solvers)."""

    def __init__(self, name: str, options: Mapping[str, Any], n: int, upper_rows: np.ndarray,
                 lower_rows: np.ndarray):
        import qpsolvers
        import scipy.sparse as sp

        self._solve = qpsolvers.solve_qp
        self._sparse = sp.csc_matrix if name in qpsolvers.sparse_solvers else None
        self._name, self._n = name, n
        self._options = {**(_OSQP_DEFAULTS if name == "osqp" else {}), **options}
        self._warm = name not in _NO_WARM_START
        self._upper_rows, self._lower_rows = upper_rows, lower_rows

    def __call__(self, H, f, G, lower, upper, z0) -> np.ndarray | None:
        n, bl, bu = self._n, lower[self._n:], upper[self._n:]
        g_one = np.vstack([G[self._upper_rows], -G[self._lower_rows]])
        h_one = np.concatenate([bu[self._upper_rows], -bl[self._lower_rows]])
        ub = np.where(upper[:n] >= _INF, np.inf, upper[:n])
        if self._sparse is not None:
            H, g_one = self._sparse(H), self._sparse(g_one)
        return self._solve(H, f, g_one, h_one, lb=lower[:n], ub=ub, solver=self._name,
                           initvals=z0 if self._warm else None, **self._options)


class MPC:
    """Condensed quasi-LPV MPC on any `PredictionModel` (see the module docstring for the exact problem)."""

    info_columns = {
        "mpc_failed": InfoColumn("failure", "the step's QP failed (the MPC fell back)",
                                 metric="mpc_failures", label="MPC", color="#cf222e"),
        "mpc_fallback": InfoColumn("diagnostic", "what a failed step applied: 1 the shifted plan, 2 the previous "
                                                 "input (0: the QP's solution)"),
        "mpc_qp_us": InfoColumn("diagnostic", "wall time of the step's QP solve", unit="µs"),
        "mpc_slack": InfoColumn("diagnostic", "largest slack of the softened constraints"),
    }

    def __init__(self, model: PredictionModel, settings: MPCSettings | None = None, vehicle: Vehicle | None = None,
                 step: float | None = None):
        """`vehicle`: the input, rate and state bounds (default BARC's); `step`: the loop's step the rates are
        taken over (default the model's)."""
        self.model = model
        self.settings = s = settings or MPCSettings()
        self.vehicle = v = vehicle or Vehicle()
        self.min_speed = float(v.speed[0])
        """Lowest speed of the envelope [m/s]: below it the loop is handed over (controller/handover.py)."""
        self._x_min, self._x_max, self._u_min, self._u_max = v.x_min, v.x_max, v.u_min, v.u_max
        self._du_max = v.du_max(model.step if step is None else step)
        self.Q, self.R = stage_weights(s.Q, s.R, v, model.step if step is None else step)
        """The diagonal stage weights in use (`stage_weights`)."""
        self._zeta_lo, self._zeta_hi = np.r_[v.x_min, v.u_min], np.r_[v.x_max, v.u_max]
        self._u_lo, self._u_hi, self._du = v.u_min.tolist(), v.u_max.tolist(), self._du_max.tolist()
        self._vy_lo, self._vy_hi = -v.lateral_speed, v.lateral_speed
        self.preview = s.horizon + 1
        self.info: dict[str, float] = {"mpc_failed": 0.0, "mpc_fallback": 0.0, "mpc_qp_us": 0.0, "mpc_slack": 0.0}
        self.terminal, self.terminal_method = self._terminal()
        self._nh = n_h = s.horizon
        self._nd = nd = 2 * n_h
        self._box = None
        if self.terminal is not None and not math.isinf(self.terminal.level):
            self._box = self.terminal.box()
        self._lat = s.lateral
        if s.lateral:
            self.preview_columns = ("vx_ref", "omega_ref", *LATERAL_COLUMNS)
        self.layout = lay = QPLayout.of(n_h, self._box is not None, s.lateral)
        self._n = n = lay.n
        # cost: residuals of x_1..x_N weighted by sqrt(2 diag(Q)) and sqrt(2) chol(P)' (the 2 of 0.5 z'Hz)
        q = np.asarray(self.Q)
        p_mat = np.diag(q) if self.terminal is None else self.terminal.P
        self._sqrt_q = np.sqrt(2.0 * q)
        self._chol_p = math.sqrt(2.0) * np.linalg.cholesky(p_mat).T
        self._chol_q = np.diag(self._sqrt_q)  # the terminal weight of the plain problem (the set out of reach)
        self._r2 = np.tile(2.0 * np.asarray(self.R), n_h)
        self._H = np.zeros((n, n))
        self._H[lay.slack, lay.slack] = 2.0 * _L2_FRACTION * s.soft_penalty * np.eye(n - nd)
        self._f = np.zeros(n)
        self._H_du, self._f_du = self._H[lay.du, lay.du], self._f[lay.du]  # the blocks in du (condense fills them)
        self._f[lay.slack] = s.soft_penalty
        # prediction x_{i+1} = M_i du + m_i as pred[i] = [M_i | m_i] (3, 2N + 1), built with the cost by `condense`
        self._pred = np.zeros((n_h, 3, nd + 1))
        self._weighted = np.zeros((3 * n_h, nd + 1))
        self._target = np.zeros((n_h, 3))
        # constraints: lower <= [I; G] z <= upper, the rows of G as `lay` places them
        n_env = 3 * n_h
        self._a_full = np.zeros((n + lay.rows, n))
        self._a_full[:n, :n] = np.eye(n)
        self._G = self._a_full[n:]
        self._bounds = np.empty((2, n + lay.rows))  # rows: lower, upper
        self._lower, self._upper = self._bounds
        self._lower[:], self._upper[:] = -_INF, _INF
        self._lower[lay.du], self._upper[lay.du] = np.tile(-self._du_max, n_h), np.tile(self._du_max, n_h)
        self._lower[lay.slack] = 0.0
        self._G[lay.inputs, lay.du] = np.kron(np.tril(np.ones((n_h, n_h))), np.eye(2))
        # bounds updated every step, each as one (lower, upper) pair view: U - u_{k-1}, X - m, x_s +- box - m_N
        self._in_bounds = _pair(self._bounds, lay.at(lay.inputs).start, lay.at(lay.inputs).start, (n_h, 2))
        self._u_box = np.stack([self._u_min, self._u_max])[:, None, :]
        env = lay.envelope
        self._g_env = _view(self._G[env.span, lay.du], (2, n_h, 3, nd))  # both envelope sides: M
        self._env_bounds = _pair(self._bounds, lay.at(env.lower).start, lay.at(env.upper).start, (n_h, 3))
        self._x_box = np.stack([self._x_min, self._x_max])[:, None, :]
        env_slack = np.tile(np.eye(3), (n_h, 1))
        self._G[env.upper, lay.env_slack] = -env_slack
        self._G[env.lower, lay.env_slack] = env_slack
        if lay.terminal is not None and self._box is not None:  # (the layout has terminal rows exactly then)
            term = lay.terminal
            self._G[term.upper, lay.term_slack] = -np.eye(3)
            self._G[term.lower, lay.term_slack] = np.eye(3)
            self._g_term = _view(self._G[term.span, lay.du], (2, 3, nd))  # both sides: the rows of x_N in M
            self._term_bounds = _pair(self._bounds, lay.at(term.lower).start, lay.at(term.upper).start, (3,))
            self._term_box = np.stack([-self._box, self._box])
            self._no_box = np.stack([np.full(3, -_INF), np.full(3, _INF)])  # the terminal rows left unbounded
        else:  # no terminal rows: `condense` gets empty ones
            self._g_term, self._term_bounds, self._term_box = np.zeros((2, 0, nd)), np.zeros((2, 0)), np.zeros((2, 0))
            self._no_box = self._term_box
        if lay.lateral is not None:  # e_y_1..e_y_N - s <= ey_max, e_y_1..e_y_N + s >= ey_min (s: lat_slack)
            lat = lay.lateral
            self._G[lat.upper, lay.lat_slack] = -1.0
            self._G[lat.lower, lay.lat_slack] = 1.0
            self._g_lat = _view(self._G[lat.span, lay.du], (2, n_h, nd))  # both sides: the e_y rows
            self._lat_bounds = _pair(self._bounds, lay.at(lat.lower).start, lay.at(lat.upper).start, (n_h,))
            self._frenet = np.zeros((n_h + 1, 2, nd + 1))
            """E_i = [d e_i / d du | e_i at du = 0] for the Frenet errors e = (e_y, e_psi), i = 0..N."""
            self._x_rows = np.zeros((n_h, 3, nd + 1))
            self._e_coef = np.zeros((n_h, 2, 3))
            self._e_coef[:, 1, 2] = model.step  # d e_psi+ / d omega
            self._e_w = np.zeros((n_h, 2, nd + 1))
            self._lat_free = np.zeros((n_h, 2))
            self._bars = np.zeros((n_h, 2))  # e_y, e_psi of e_0..e_{N-1} along the plan
        # the plan as one vector [u_0..u_{N-1}, x_1..x_N] = (the input and upper envelope rows of G, adjacent)
        # du + offsets
        self._g_plan = self._G[lay.inputs.start:env.upper.stop, lay.du]
        self._offsets = np.zeros(nd + n_env)
        self._off_u, self._m_free = _view(self._offsets[:nd], (n_h, 2)), _view(self._offsets[nd:], (n_h, 3))
        # scheduling index tables into that vector: rows zeta_i = [x_{min(i+s, N)}, u_{min(i+s, N-1)}] of a plan
        # s = 1..N-1 steps old; s = 0 (the plan itself, for `reschedule`) with x_0 to be filled in
        i = np.arange(n_h)[:, None]
        x_idx = nd + 3 * (np.maximum(np.minimum(i + np.arange(n_h)[None, :], n_h), 1) - 1)  # (i, s)
        u_idx = 2 * np.minimum(i + np.arange(n_h)[None, :], n_h - 1)
        self._sched = [np.hstack([x_idx[:, k, None] + np.arange(3), u_idx[:, k, None] + np.arange(2)])
                       for k in range(n_h)]
        self._condense = CondenseData(
            target=self._target, sqrt_q=self._sqrt_q, chol_p=self._chol_p, r2=self._r2, pred=self._pred,
            weighted=self._weighted, hess=self._H_du, grad=self._f_du, m_free=self._m_free, u_box=self._u_box,
            in_bounds=self._in_bounds, x_box=self._x_box, env_g=self._g_env, env_bounds=self._env_bounds,
            term_box=self._term_box, term_g=self._g_term, term_bounds=self._term_bounds)
        # the plain problem of a step whose terminal set is out of reach (`_plain_qp`): P = Q, no terminal box
        self._condense_plain = self._condense._replace(chol_p=self._chol_q, term_box=self._no_box)
        self._z0 = np.zeros(n)
        self._backend = self._make_backend()
        self.reset(0, np.array([1.0, 0.0, 0.0]), np.zeros(2))

    # ---- set-up ---------------------------------------------------------------------------------------------
    def _terminal(self) -> tuple[TerminalIngredients | None, str]:
        s = self.settings
        if s.terminal == "none":
            return None, "none"
        if s.terminal in SOURCES:
            stored = stored_terminal(self.model, s.linearization, s.terminal)
            if stored is not None:
                designed_q, designed_r = stored.info.get("Q"), stored.info.get("R")
                other = designed_q is not None and designed_r is not None and not (
                    np.allclose(designed_q, np.diag(self.Q)) and np.allclose(designed_r, np.diag(self.R)))
                if other:
                    log.warning("MPC: the stored terminal ingredients were designed for other Q, R weights")
                return stored, s.terminal
            log.info("MPC: the model has no stored %r LMI design for the %r linearization; using the DARE "
                     "terminal instead", s.terminal, s.linearization)
        vx_op = 0.5 * (self._x_min[0] + self._x_max[0])
        zeta = steady_states(self.model, vx_op, 0.0)[0]
        if not np.all(np.isfinite(zeta)):
            zeta = np.array([vx_op, 0.0, 0.0, 0.0, 0.0])
        a_m, b_m, _ = (m[0] for m in linearize(self.model, zeta[None, :], s.linearization))
        u_op = zeta[3:]
        return dare_terminal(a_m, b_m, self.Q, self.R, u_min=self._u_min - u_op, u_max=self._u_max - u_op), "dare"

    def _make_backend(self):
        s, lay = self.settings, self.layout
        options = dict(s.solver_options)
        if s.time_limit_s is not None and s.solver in _TIME_LIMIT_KEYS:
            options.setdefault(_TIME_LIMIT_KEYS[s.solver], s.time_limit_s)
        if s.solver == "daqp":
            return _Daqp(options, self._a_full, lay.du.stop)
        if s.solver == "osqp-native":
            # structural non-zeros: x_{i+1} depends on du_0..du_i only; H is dense in du, diagonal in slacks
            a_mask = self._a_full != 0.0
            m_pattern = np.repeat(np.tril(np.ones((self._nh, self._nh), dtype=bool)), 3, axis=0).repeat(2, axis=1)
            for rows, _ in lay.groups():
                for side in (rows.upper, rows.lower):
                    a_mask[lay.at(side), lay.du] = m_pattern if rows is lay.envelope else True
            p_mask = np.eye(lay.n, dtype=bool)
            p_mask[lay.du, lay.du] = True
            return _OsqpNative(options, self._a_full, p_mask, a_mask)
        return _Qpsolvers(s.solver, options, lay.n, *lay.bounded())

    # ---- the block protocol -----------------------------------------------------------------------------------
    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None:
        """Forget the plan; the last applied input is u0 clipped into the input bounds."""
        u0 = np.nan_to_num(np.asarray(u0, dtype=float), nan=0.0)
        self._u_prev = np.clip(u0, self._u_min, self._u_max)
        self._traj: np.ndarray | None = None
        """The last optimal plan [u_0..u_{N-1}, x_1..x_N] (5N,) (see __init__); x_0 is in _traj_x0."""
        self._traj_x0 = np.zeros(3)
        self._z = np.zeros(self._n)
        self._age = 0
        self._out_of_reach = False
        """The terminal set was out of reach at the last solve: solve the plain problem until it is reached."""
        self._terminal_gap = 0.0
        """How far the plan ends outside the terminal box while the set is out of reach, else 0."""
        self._warned = False
        self._disturbance = [0.0, 0.0]
        self._last_stage: tuple[np.ndarray, ...] | None = None
        """(A_0, B_0, C_0, x_hat) of the last solve: the one-step prediction the disturbance observer checks."""
        self.info.update(mpc_failed=0.0, mpc_fallback=0.0, mpc_qp_us=0.0, mpc_slack=0.0)
        if self.settings.lateral:
            self.info["mpc_lateral"] = 0.0
        if self.settings.offset_free:
            self.info.update(mpc_d_vx=0.0, mpc_d_omega=0.0)

    @property
    def plan(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The last optimal plan: states x_0..x_N (N+1, 3) and inputs u_0..u_{N-1} (N, 2), or None."""
        if self._traj is None:
            return None
        n_h, nd = self._nh, self._nd
        return np.vstack([self._traj_x0, self._traj[nd:].reshape(n_h, 3)]), self._traj[:nd].reshape(n_h, 2).copy()

    def make_step(self, x_hat: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """u_k from the estimate x_hat (3,) and reference rows ref (preview, 2) = [vx_ref, omega_ref], or
        (preview, 7) with the `preview_columns` (the lateral ones may be NaN: no lateral bound then)."""
        shift = self._age + 1
        self._qp_s = 0.0
        rows = np.asarray(ref, dtype=float)
        x_hat = np.asarray(x_hat, dtype=float)
        try:
            if self.settings.offset_free:
                self._observe(x_hat)
            u = self._solve(x_hat, rows.reshape(-1, rows.shape[-1] if rows.ndim == 2 else 2), shift)
        except Exception as exc:  # noqa: BLE001 -- a controller must never stop the loop: fall back, flag it
            if not self._warned:
                log.warning("MPC step failed (falling back; further failures are not logged): %r", exc)
                self._warned = True
            u = None
        failed = u is None
        if u is None:
            if self._traj is not None and shift < self._nh:
                u, fallback = self._traj[2 * shift:2 * shift + 2], 1.0
            else:
                u, fallback = self._u_prev, 2.0
            self._age = shift
            self._last_stage = None
            self.info["mpc_slack"] = math.nan
        else:
            fallback = 0.0
            self._age = 0
        # clip into the input bounds and the rate bounds around u_{k-1} (plain floats: two numbers)
        (d, a), (d_prev, a_prev) = u.tolist(), self._u_prev.tolist()
        d = min(max(d, max(self._u_lo[0], d_prev - self._du[0])), min(self._u_hi[0], d_prev + self._du[0]))
        a = min(max(a, max(self._u_lo[1], a_prev - self._du[1])), min(self._u_hi[1], a_prev + self._du[1]))
        self._u_prev = np.array([d, a])
        self.info["mpc_failed"] = float(failed)
        self.info["mpc_fallback"] = fallback
        self.info["mpc_qp_us"] = self._qp_s * 1e6
        return self._u_prev.copy()

    def _observe(self, x_hat: np.ndarray) -> None:
        """Disturbance observer (`offset_free`): d += L (x_hat_k - A_0 x_hat_{k-1} - B_0 u_{k-1} - C_0 - d) on the
        vx and omega rows, with the last solve's first stage model, and the input applied since."""
        if self._last_stage is None or not (math.isfinite(x_hat[0]) and math.isfinite(x_hat[2])):
            return
        a0, b0, c0, x_prev = self._last_stage
        d = self._disturbance
        (g_vx, g_om), (lim_vx, lim_om) = self.settings.disturbance_gain, _D_MAX
        pred_vx = float(a0[0] @ x_prev + b0[0] @ self._u_prev + c0[0])
        pred_om = float(a0[2] @ x_prev + b0[2] @ self._u_prev + c0[2])
        d[0] = min(max(d[0] + g_vx * (x_hat[0] - pred_vx - d[0]), -lim_vx), lim_vx)
        d[1] = min(max(d[1] + g_om * (x_hat[2] - pred_om - d[1]), -lim_om), lim_om)
        self.info["mpc_d_vx"], self.info["mpc_d_omega"] = d[0], d[1]

    # ---- one optimization ---------------------------------------------------------------------------------------
    def _schedule(self, x_hat: np.ndarray, ref: np.ndarray, shift: int) -> np.ndarray:
        """Scheduling vectors zeta_0..zeta_{N-1} (N, 5), as the module docstring specifies."""
        n_h = self._nh
        if self._traj is not None and shift < n_h:
            zeta = self._traj[self._sched[shift]]
        else:
            zeta = np.empty((n_h, 5))
            zeta[:, 0], zeta[:, 1], zeta[:, 2] = ref[:n_h, 0], x_hat[1], ref[:n_h, 1]
            zeta[:, 3:] = self._u_prev
        zeta[0, :3] = x_hat
        clip_rows(zeta, self._zeta_lo, self._zeta_hi)
        return zeta

    def _solve(self, x_hat: np.ndarray, ref: np.ndarray, shift: int) -> np.ndarray | None:
        n_h = self._nh
        if not math.isfinite(x_hat[1]):  # vy not estimated (e.g. the `measured` estimator): predict it
            x_hat = x_hat.copy()
            x_hat[1] = (self._traj[self._nd + 3 * shift - 2] if self._traj is not None and shift <= n_h
                        else 0.0)  # vy of x_shift
        if not math.isfinite(sum(x_hat.tolist()) + sum(ref[:, :2].ravel().tolist())):
            return None
        if len(ref) != n_h + 1:
            ref = ref[np.minimum(np.arange(n_h + 1), len(ref) - 1)]
        zeta = self._schedule(x_hat, ref, shift)
        z0 = self._z0  # the previous solution shifted by one step (the slacks and the last du start at 0)
        z0[:self._nd - 2] = self._z[2:self._nd]
        solution = self._solve_qp(x_hat, ref, zeta, z0)
        if solution is not None and self.settings.reschedule:
            zeta = solution[0][self._sched[0]]
            zeta[0, :3] = x_hat
            clip_rows(zeta, self._zeta_lo, self._zeta_hi)
            solution = self._solve_qp(x_hat, ref, zeta, solution[1])
        if solution is not None and self._lat:
            solution = self._bound_lateral(x_hat, ref, solution)
        if solution is None:
            return None
        self._traj, self._z = solution
        self._traj_x0[:] = x_hat
        self.info["mpc_slack"] = max(self._z[self.layout.slack].tolist() + [self._terminal_gap])
        return self._traj[:2]

    def _terminal_vy(self, a_n: np.ndarray, b_n: np.ndarray, c_n: np.ndarray, vx: float, om: float) -> float:
        """Steady-state vy of x = A x + B u + C at (vx, omega) (Cramer's rule on the unknowns vy, delta, a)."""
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a_n.tolist()
        (b00, b01), (b10, b11), (b20, b21) = b_n.tolist()
        c0, c1, c2 = c_n.tolist()
        # columns: (I - A)[:, 1], -B[:, 0], -B[:, 1]; right-hand side C - (I - A)[:, 0] vx - (I - A)[:, 2] om
        k0, k1, k2 = -a01, 1.0 - a11, -a21
        r0 = c0 - (1.0 - a00) * vx + a02 * om
        r1 = c1 + a10 * vx + a12 * om
        r2 = c2 + a20 * vx - (1.0 - a22) * om
        m0, m1, m2 = b10 * b21 - b20 * b11, b20 * b01 - b00 * b21, b00 * b11 - b10 * b01  # (-B0) x (-B1)
        det = k0 * m0 + k1 * m1 + k2 * m2
        vy = (r0 * m0 + r1 * m1 + r2 * m2) / det if det != 0.0 else 0.0
        return min(max(vy, self._vy_lo), self._vy_hi) if math.isfinite(vy) else 0.0

    def _bound_lateral(self, x_hat: np.ndarray, ref: np.ndarray,
                       solution: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
        """The lateral bound (`lateral`): the solution's Frenet errors to the centre line, rolled out along its plan
        with the kinematics

            e_y+   = e_y + h (vx sin e_psi + vy cos e_psi)
            e_psi+ = e_psi + h (omega - kappa (vx cos e_psi - vy sin e_psi) / (1 - kappa e_y))

        from e_0 = (ey, epsi) of reference row 0, with the rows' curvature. When they stay within [ey_min, ey_max]
        of rows 1..N the bound is inactive and the solution stands (adding a constraint it satisfies leaves the
        optimum); otherwise the errors, linearized around that rollout (first order in vx, vy, omega and e_psi;
        the progress rate's small sensitivity to e_y and e_psi held), become the rows
        ey_min_i - s <= e_y_i <= ey_max_i + s and the QP is solved again. Without the lateral columns (or with NaN
        in them) nothing is bounded."""
        n_h, nd, h = self._nh, self._nd, self.model.step
        self.info["mpc_lateral"] = 0.0
        if ref.shape[1] < 7:
            return solution
        cols = ref[:n_h + 1, 2:7]
        if lateral_rollout(x_hat, solution[0], cols, h, self._bars) != 1:  # inside, or no finite bound
            return solution
        self.info["mpc_lateral"] = 1.0
        e_bar, p_bar = self._bars.T
        sp, cp = np.sin(p_bar), np.cos(p_bar)
        k_n = cols[:n_h, 2]
        scale = h * k_n / np.maximum(1.0 - k_n * e_bar, 0.1)  # h kappa / (1 - kappa e_y)
        coef = self._e_coef  # (N, 2, 3): d(e_y+, e_psi+)/d x_i, without the e_psi coupling of e_y+
        coef[:, 0, 0], coef[:, 0, 1] = h * sp, h * cp
        coef[:, 1, 0], coef[:, 1, 1] = -scale * cp, scale * sp
        x_rows = self._x_rows  # x_0..x_{N-1} as (N, 3, 2N + 1) affine in du: [0 | x_hat], then [M_{i-1} | m_{i-1}]
        x_rows[0, :, nd] = x_hat
        x_rows[1:, :, :nd] = self._pred[:-1, :, :nd]
        x_rows[1:, :, nd] = self._m_free[:-1]
        w = np.matmul(coef, x_rows, out=self._e_w)  # (N, 2, 2N + 1)
        frenet = self._frenet  # (N + 1, 2, 2N + 1): e_y, e_psi of e_0..e_N
        frenet[0, :, nd] = cols[0, :2]
        np.cumsum(w[:, 1], axis=0, out=frenet[1:, 1])
        frenet[1:, 1, nd] += cols[0, 1]
        plan_x = np.vstack([x_hat, solution[0][nd:nd + 3 * (n_h - 1)].reshape(n_h - 1, 3)])  # x_0..x_{N-1}
        f_psi = h * (plan_x[:, 0] * cp - plan_x[:, 1] * sp)  # h d(vx sin + vy cos)/d e_psi at the rollout
        w_y = w[:, 0]
        w_y += f_psi[:, None] * frenet[:-1, 1]
        w_y[:, nd] -= f_psi * p_bar
        e_y = frenet[1:, 0]  # (N, 2N + 1)
        np.cumsum(w_y, axis=0, out=e_y)
        e_y[:, nd] += cols[0, 0]
        self._g_lat[...] = e_y[:, :nd]
        np.subtract(cols[1:, 3:], e_y[:, nd, None], out=self._lat_free)
        self._lat_bounds[0], self._lat_bounds[1] = self._lat_free.T
        result = self._qp(solution[1])
        self._lat_bounds[0], self._lat_bounds[1] = -_INF, _INF  # the next step's first pass is free again
        return result

    def _solve_qp(self, x_hat, ref, zeta, z0) -> tuple[np.ndarray, np.ndarray] | None:
        """Build and solve the condensed QP at the scheduling zeta -> (plan [u_0..u_{N-1}, x_1..x_N], z) or None."""
        n_h = self._nh
        a_m, b_m, c_v = linearize(self.model, zeta, self.settings.linearization)
        if self.settings.offset_free:
            d_vx, d_om = self._disturbance
            c_v = c_v + np.array([d_vx, 0.0, d_om])
            self._last_stage = (a_m[0], b_m[0], c_v[0] - np.array([d_vx, 0.0, d_om]), x_hat.copy())
        u_prev = self._u_prev
        # references of x_1..x_N; the terminal one with the model's steady-state vy
        target = self._target
        target[:, ::2] = ref[1:, :2]
        target[-1, 1] = self._terminal_vy(a_m[-1], b_m[-1], c_v[-1], *ref[n_h, :2].tolist())
        self._off_u[...] = u_prev
        self._terminal_gap = 0.0
        if self._box is not None and self._out_of_reach:
            return self._plain_qp(a_m, b_m, c_v, x_hat, z0)
        solution = self._condensed_qp(a_m, b_m, c_v, x_hat, self._condense, z0)
        if solution is None or self._box is None or self.layout.term_slack is None:
            return solution
        gap = max(solution[1][self.layout.term_slack].tolist())
        if gap <= BOUND_TOL:  # reached (a solver's round-off aside)
            return solution
        self._out_of_reach = True
        return self._plain_qp(a_m, b_m, c_v, x_hat, solution[1])

    def _plain_qp(self, a_m, b_m, c_v, x_hat, z0) -> tuple[np.ndarray, np.ndarray] | None:
        """The terminal set out of reach in N steps: its exact penalty and its local cost P would price the terminal
        error far above the stage costs (the plan then buys speed with any lateral coupling of the model). Solve
        the plain problem (P = Q, no terminal rows) until its own plan ends inside the set's box."""
        solution = self._condensed_qp(a_m, b_m, c_v, x_hat, self._condense_plain, z0)
        if solution is not None:
            outside = np.abs(solution[0][-3:] - self._target[-1]) - self._box
            self._terminal_gap = max(max(outside.tolist()), 0.0)
            self._out_of_reach = self._terminal_gap > 0.0
        return solution

    def _condensed_qp(self, a_m, b_m, c_v, x_hat, data: CondenseData, z0) -> tuple[np.ndarray, np.ndarray] | None:
        """Condense the stage models with `data` (the terminal weight and box of the problem solved), and solve."""
        if not condense(a_m, b_m, c_v, x_hat, self._u_prev, *data):
            return None
        return self._qp(z0)

    def _qp(self, z0: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Solve the QP as built -> (plan [u_0..u_{N-1}, x_1..x_N], z) or None."""
        nd = self._nd
        tic = time.perf_counter()
        z = self._backend(self._H, self._f, self._G, self._lower, self._upper, z0)
        elapsed = time.perf_counter() - tic
        self._qp_s += elapsed
        limit = self.settings.time_limit_s
        if z is None or not math.isfinite(sum(z.tolist())) or (limit is not None and elapsed > limit):
            return None
        traj = self._g_plan @ z[:nd]
        traj += self._offsets
        return traj, z


def _pair(bounds: np.ndarray, lower_at: int, upper_at: int, shape: tuple[int, ...]) -> np.ndarray:
    """A writable (2, *shape) view of bounds (2, m): [0] = lower[lower_at:...], [1] = upper[upper_at:...] (each
    block contiguous), so one numpy call updates both sides."""
    item = bounds.itemsize
    start = bounds[0, lower_at:]
    side = (bounds.shape[1] + upper_at - lower_at) * item
    inner = tuple(int(np.prod(shape[k + 1:])) * item for k in range(len(shape)))
    return np.lib.stride_tricks.as_strided(start, (2, *shape), (side, *inner), writeable=True)


def _view(a: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """a reshaped without a copy (writes through it must reach a's memory)."""
    out = a.reshape(shape)
    if not np.shares_memory(out, a):
        raise ValueError(f"a reshape to {shape} would copy")
    return out


# ---- registry factories --------------------------------------------------------------------------------------
def ts_mpc(settings: Mapping[str, Any], context: BlockContext) -> MPC:
    """The paper's TS-MPC on the scenario's learned TS model (`context.model()`) and its stored terminal."""
    from testbench.errors import InputError

    s = settings_from(MPCSettings, settings, "controller")
    if s.model_params:
        raise InputError("model_params applies to ltv-mpc only (ts-mpc uses the learned model)",
                         key="controller.model_params")
    model = context.model_at_step()
    if s.linearization == "blend" and not getattr(model, "provenance", {}).get("consistency", {}).get("passed", True):
        log.warning("MPC: the TS model failed the identification's consistency check (its blended matrices are "
                    "not its local slopes): linearization 'blend' may track poorly")
    try:
        return MPC(model, s, context.vehicle, context.step)
    except ValueError as exc:  # malformed "terminal" entry of the model file
        raise InputError(f"TS model: {exc}", file=str(context.model_path) if context.model_path else None,
                         key="terminal") from None


LTV_INTERNAL_STEP = 1.0 / 120.0
"""Integrator sub-step of the LTV-MPC's physics model [s] (the plant FMU uses 1 ms)."""


def ltv_mpc(settings: Mapping[str, Any], context: BlockContext) -> MPC:
    """The same MPC on the physics model (the reference equations, RK4, linearized along the horizon)."""
    from testbench.errors import InputError
    from testbench.model.physics import PhysicsModel
    from testbench.plant.barc import BarcParameters

    s = settings_from(MPCSettings, settings, "controller")
    try:
        # RK4 with 4 sub-steps per 1/30 s step (LTV_INTERNAL_STEP) unless model_params says otherwise: it
        # tracks as the plant's 1 ms integration does and linearizes faster
        params = BarcParameters().with_values({"max_internal_step": LTV_INTERNAL_STEP, **s.model_params})
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(str(exc), key="controller.model_params") from None
    return MPC(PhysicsModel(params, step=context.step), s, context.vehicle, context.step)
