"""A common quadratic Lyapunov function and gain for a set of local linear models: the LMI design that the MPC's
terminal ingredients (`testbench.controller.terminal`) and identification's vertex constraint
(`testbench.identify.vertices`) are built on.

`lyapunov_design(models, Q, R)` finds P = Y^-1 and K = W Y^-1 from the LMIs (for every model v)

    [[Y,            (A_v Y + B_v W)',  Y Q^1/2,  W' R^1/2],
     [A_v Y + B_v W, Y,                0,        0       ],
     [Q^1/2 Y,       0,                I,        0       ],
     [R^1/2 W,       0,                0,        I       ]]  >= 0,

i.e. (A_v + B_v K)' P (A_v + B_v K) - P <= -(Q + K' R K), minimizing trace(P), with p_min I <= P <= p_max I.
`sampled_models(model)` gives the local models of a prediction model at its steady states.
"""
from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.linalg

from testbench.vehicle import Vehicle, learned_for
from testbench.model.base import PredictionModel
from testbench.model.linearize import linearize, steady_states


def weight_matrix(w: Any, n: int) -> np.ndarray:
    """A weight given as n diagonal entries or an (n, n) matrix -> symmetric (n, n)."""
    w = np.asarray(w, dtype=float)
    w = np.diag(w) if w.ndim == 1 else w
    if w.shape != (n, n):
        raise ValueError(f"weight must have {n} diagonal entries or be {n}x{n}, got shape {w.shape}")
    return 0.5 * (w + w.T)


def _closed_loop_margins(A: np.ndarray, B: np.ndarray, P: np.ndarray, K: np.ndarray, Q: np.ndarray,
                         R: np.ndarray) -> tuple[float, float]:
    """Worst (over vertices) max eigenvalue of the decrease (A+BK)'P(A+BK) - P and of the cost-bound residual
    (A+BK)'P(A+BK) - P + Q + K'RK, both relative to the largest eigenvalue of P."""
    acl = A + B @ K
    dec = np.swapaxes(acl, 1, 2) @ P @ acl - P
    scale = np.linalg.eigvalsh(P)[-1]
    worst_dec = np.linalg.eigvalsh(dec)[:, -1].max() / scale
    worst_cost = np.linalg.eigvalsh(dec + Q + K.T @ R @ K)[:, -1].max() / scale
    return float(worst_dec), float(worst_cost)


def _as_vertex_arrays(vertices: Sequence[tuple[np.ndarray, np.ndarray]] | tuple[np.ndarray, np.ndarray]):
    """(A (n,3,3), B (n,3,2)) from a sequence of (A, B) pairs or a pair of stacked arrays."""
    if isinstance(vertices, tuple) and len(vertices) == 2 and np.ndim(vertices[0]) == 3:
        a_v, b_v = vertices
    else:
        a_v = np.array([v[0] for v in vertices])
        b_v = np.array([v[1] for v in vertices])
    a_v, b_v = np.asarray(a_v, dtype=float), np.asarray(b_v, dtype=float)
    if a_v.ndim != 3 or a_v.shape[1:] != (3, 3) or b_v.shape != (len(a_v), 3, 2) or len(a_v) == 0:
        raise ValueError(f"vertices must be (A 3x3, B 3x2) pairs, got A {a_v.shape} and B {b_v.shape}")
    if not (np.all(np.isfinite(a_v)) and np.all(np.isfinite(b_v))):
        raise ValueError("vertices must be finite")
    return a_v, b_v


def _cost_bound_scale(closed: np.ndarray, P: np.ndarray, stage: np.ndarray) -> float:
    """The smallest c >= 1 with c (A_cl' P A_cl - P) + stage <= 0 at every closed loop A_cl (which must decrease
    strictly): the largest generalized eigenvalue of (stage, P - A_cl' P A_cl), with a margin of 1e-9."""
    decrease = P - np.swapaxes(closed, 1, 2) @ P @ closed
    c = max(scipy.linalg.eigh(stage, 0.5 * (d + d.T), eigvals_only=True)[-1] for d in decrease)
    return max(1.0, float(c)) * (1.0 + 1e-9)


def lyapunov_design(models: Sequence[tuple[np.ndarray, np.ndarray]] | tuple[np.ndarray, np.ndarray], Q: Any,
                    R: Any, p_min: float = 1e-3, p_max: float = 1e6,
                    solver: str = "CLARABEL") -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """The LMI design over local models (module docstring): P (3,3), K (2,3) and a record of the solve.

    models: (A, B) pairs or stacked arrays (n,3,3), (n,3,2); Q (3 or 3x3), R (2 or 2x2) the stage weights;
    p_min I <= P <= p_max I keeps the SDP well conditioned (vy has almost no weight in the MPC's Q: 6.5e-7) and
    gives infeasible sets a clean infeasibility certificate. The solution is accepted when it passes the checks
    (strict Lyapunov decrease at every model, cost-bound residual <= 1e-6 of |P|), whatever the solver's status;
    the problem is tried with Q, R scaled by 1, 1e-2 and 1e-4 (which scales P alone) until a solution passes, as
    interior-point solvers stall on a large P; a solution with a strict decrease whose cost bound misses by
    round-off is scaled up until it holds. Raises RuntimeError if the LMIs are infeasible (no common P exists
    for these models) or the checks fail.
    """
    import cvxpy as cp  # offline only: never imported by the control loop

    a_v, b_v = _as_vertex_arrays(models)
    q, r = weight_matrix(Q, 3), weight_matrix(R, 2)
    eye3, z33, z32 = np.eye(3), np.zeros((3, 3)), np.zeros((3, 2))

    def solve(name: str, scale: float) -> tuple[str, np.ndarray | None, np.ndarray | None]:
        """Solve the LMIs with Q, R scaled by `scale` (the optimal P scales with it, K does not): status, P, K."""
        q_half, r_half = (scipy.linalg.sqrtm(m * scale).real for m in (q, r))
        y, w = cp.Variable((3, 3), symmetric=True), cp.Variable((2, 3))
        x_bound = cp.Variable((3, 3), symmetric=True)
        # X >= Y^-1 = P, p_min I <= P <= p_max I (scaled)
        constraints = [cp.bmat([[x_bound, eye3], [eye3, y]]) >> 0, y << eye3 / (p_min * scale),
                       y >> eye3 / (p_max * scale)]
        for a, b in zip(a_v, b_v):
            ayw = a @ y + b @ w
            lmi = cp.bmat([[y, ayw.T, y @ q_half, w.T @ r_half],
                           [ayw, y, z33, z32],
                           [q_half @ y, z33, eye3, z32],
                           [r_half @ w, z32.T, z32.T, np.eye(2)]])
            constraints.append(0.5 * (lmi + lmi.T) >> 0)
        problem = cp.Problem(cp.Minimize(cp.trace(x_bound)), constraints)
        with warnings.catch_warnings():  # "solution may be inaccurate": the checks below decide
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=name)
        if y.value is None:
            return problem.status, None, None
        y_inv = np.linalg.inv(y.value)
        return problem.status, 0.5 * (y_inv + y_inv.T) / scale, w.value @ y_inv

    # A design whose P is large (e.g. over a TS model's vertex systems) is solved at a smaller scale, where the
    # interior-point solver does not stall. The first solution that passes the checks is taken, whatever the
    # solver's status. (A first-order solver such as SCS is no fallback: on infeasible sets it runs for minutes.)
    outcome, found = "not solved", None
    for scale in (1.0, 1e-2, 1e-4):
        try:
            status, P, K = solve(solver, scale)
        except cp.error.SolverError as exc:
            outcome = f"{solver} (scale {scale:g}) failed: {exc}"
            continue
        outcome = f"{solver} (scale {scale:g}): {status}"
        if status == cp.INFEASIBLE:
            break
        if P is None or K is None:  # both or neither
            continue
        worst_dec, worst_cost = _closed_loop_margins(a_v, b_v, P, K, q, r)
        if worst_dec < 0.0 < worst_cost:  # round-off of the solver: scale P up until the cost bound holds
            P = P * _cost_bound_scale(a_v + b_v @ K, P, q + K.T @ r @ K)
            worst_dec, worst_cost = _closed_loop_margins(a_v, b_v, P, K, q, r)
        if worst_dec < 0.0 and worst_cost <= 1e-6:
            found = scale, status
            break
        outcome += f"; checks failed: decrease {worst_dec:.3g}, cost-bound residual {worst_cost:.3g}"
    if found is None:
        raise RuntimeError(f"terminal LMIs not solved ({outcome}) for {len(a_v)} vertices: "
                           "no common quadratic Lyapunov function for this model region")
    scale, status = found
    assert P is not None and K is not None  # found: the last solve gave them
    info = {"vertices": len(a_v), "solver": solver, "scale": scale, "status": status,
            "max_decrease_eig": worst_dec, "max_cost_bound_residual": worst_cost, "Q": q.tolist(), "R": r.tolist()}
    return P, K, info


def sampled_models(model: PredictionModel, n_vx: int = 14, n_delta: int = 11, margin: float = 0.1,
                   linearization: str = "blend", vehicle: Vehicle | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Local models (A (n,3,3), B (n,3,2)) of `model` at its steady states over a vx x delta grid.

    The grid spans the envelope (and, for a TS model, its data `bounds`) less `margin` of the vx and delta
    ranges at each end (a learned model extrapolates badly at the edges of its data: a TS model's Jacobian
    there can have a spectral radius of 1.2 where the car's is 0.98); points whose steady state leaves the
    state envelope or the input bounds are dropped. Steady states, not the full 5-D box: at envelope
    corners that are physically unreachable (e.g. vx = 0.1 m/s with |omega| = 1.96 rad/s: tyres saturated,
    steering gain reversed) no common Lyapunov function exists, and the terminal set only lives near steady
    references anyway. `linearization` must be the one the MPC predicts with (`MPCSettings.linearization`).
    The envelope: `vehicle`, else the one the model records (`learned_for`: BARC's for a model without one).
    """
    vehicle = vehicle or learned_for(model)
    lo, hi = np.r_[vehicle.x_min, vehicle.u_min], np.r_[vehicle.x_max, vehicle.u_max]
    bounds = getattr(model, "bounds", None)
    if bounds is not None:
        lo, hi = np.maximum(lo, np.asarray(bounds)[:, 0]), np.minimum(hi, np.asarray(bounds)[:, 1])
    trim = margin * (hi - lo)
    vx, delta = np.meshgrid(np.linspace(lo[0] + trim[0], hi[0] - trim[0], n_vx),
                            np.linspace(lo[3] + trim[3], hi[3] - trim[3], n_delta), indexing="ij")
    zeta = steady_states(model, vx, delta)
    keep = np.all(np.isfinite(zeta), axis=1)
    keep[keep] = np.all((zeta[keep] >= lo) & (zeta[keep] <= hi), axis=1)
    if not keep.any():
        raise RuntimeError("no steady state of the model lies inside the envelope")
    a_m, b_m, _ = linearize(model, zeta[keep], linearization)
    return a_m, b_m
