"""Terminal ingredients of the MPC (terminal cost P, local gain K, terminal set), designed offline.

The MPC's terminal cost is (x_N - x_s)' P (x_N - x_s) and its terminal set is the ellipsoid
chi = {x : (x - x_s)' P (x - x_s) <= level} around the steady state x_s of the reference. Two designs:

- `design_terminal` (quasi-LPV LMI, the paper's reference design, Alcala et al. 2019): a common P = Y^-1 and one
  gain K = W Y^-1 for a set of local linear models (A_v, B_v) (the "vertices"), from the LMIs (for every v)

      [[Y,            (A_v Y + B_v W)',  Y Q^1/2,  W' R^1/2],
       [A_v Y + B_v W, Y,                0,        0       ],
       [Q^1/2 Y,       0,                I,        0       ],
       [R^1/2 W,       0,                0,        I       ]]  >= 0,

  i.e. (A_v + B_v K)' P (A_v + B_v K) - P <= -(Q + K' R K), minimizing trace(P) (the tightest cost bound).
  Then `level` is the largest value for which the input limits hold inside the ellipsoid:
  level = min_j b_j^2 / (K_j P^-1 K_j') with b_j = min(-u_min_j, u_max_j) (the limits of the input deviation).
  The vertices (`vertices_from_model`) are the model's stage matrices, in the MPC's `linearization`, at its
  steady states (Newton on `predict`) over a vx x delta grid 10 % inside the envelope / data range; p_min I <=
  P <= p_max I conditions the SDP. `attach_terminal` runs all of it and stores the result on a TSModel.
- `dare_terminal`: the fallback at one operating point (scipy's discrete algebraic Riccati equation, LQR gain),
  with the same level rule.

What is guaranteed, for the deviation e = x - x_s of a steady reference, under u = u_s + K e, for every
(possibly time-varying) sequence of models in the convex hull of the vertices:
- the ellipsoid {e' P e <= level} is invariant (P is a common Lyapunov function, every sub-level set too);
- e' P e bounds the infinite-horizon cost sum e'Q e + (K e)' R (K e) from above;
- the input deviation K e stays within [u_min, u_max] inside the ellipsoid.
What is NOT guaranteed:
- the rate bounds DU_MAX (K e may change faster than 0.05 rad / 0.5 m/s^2 per step);
- the QP's own cost weights R on the input *changes*; the bound above weights the input deviation;
- models outside the hull: the vertices are samples (`vertices_from_model`), not a proof for every zeta;
- tracking offset: only steady references (x_s, u_s) of the model are covered, and the state envelope
  X_MIN..X_MAX is not part of the set unless `x_max` is given (the MPC keeps the envelope as soft constraints).
"""
from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from testbench.envelope import U_MAX, U_MIN, X_MAX, X_MIN
from testbench.model.base import PredictionModel
from testbench.model.linearize import linearize, steady_states

METHODS = ("lmi", "dare")

DEFAULT_INPUT_DEVIATION = (U_MAX - U_MIN) / 4.0
"""Input-deviation limits `attach_terminal` designs for: references whose steady input lies in
[U_MIN + dev, U_MAX - dev] (|delta_s| <= 0.1245 rad, 0.25 <= a_s <= 2.75 m/s^2) keep u inside U_MIN..U_MAX."""


@dataclass(frozen=True)
class TerminalIngredients:
    """Terminal cost P (3,3), local gain K (2,3), set level (inf: no terminal set), design method and notes."""

    P: np.ndarray
    K: np.ndarray
    level: float
    method: str
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        p, k = np.array(self.P, dtype=float), np.array(self.K, dtype=float)
        if p.shape != (3, 3) or k.shape != (2, 3):
            raise ValueError(f"terminal P must be 3x3 and K 2x3, got {p.shape} and {k.shape}")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(k))):
            raise ValueError("terminal P and K must be finite")
        p = 0.5 * (p + p.T)
        if np.linalg.eigvalsh(p)[0] <= 0.0:
            raise ValueError("terminal P must be positive definite")
        if not self.level > 0.0:
            raise ValueError(f"terminal level must be > 0, got {self.level}")
        if self.method not in METHODS:
            raise ValueError(f"terminal method must be one of {METHODS}, got {self.method!r}")
        object.__setattr__(self, "P", p)
        object.__setattr__(self, "K", k)
        object.__setattr__(self, "level", float(self.level))

    def box(self) -> np.ndarray:
        """Half-widths h (3,) of a box |e_j| <= h_j inside the ellipsoid {e' P e <= level} (inf if no set).

        The box has the proportions of the ellipsoid's axis extents (h_j ~ P_jj^-1/2), scaled so that its
        worst corner lies on the ellipsoid: an inner polytopic approximation the QP can use as linear rows.
        """
        if math.isinf(self.level):
            return np.full(3, np.inf)
        d = 1.0 / np.sqrt(np.diag(self.P))
        corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * 3, indexing="ij")).reshape(3, -1).T * d
        worst = np.max(np.einsum("ni,ij,nj->n", corners, self.P, corners))
        return d * math.sqrt(self.level / worst)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (stored under a TS model file's "terminal" key); an infinite level is null."""
        return {"method": self.method, "P": self.P.tolist(), "K": self.K.tolist(),
                "level": None if math.isinf(self.level) else self.level, "info": dict(self.info)}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> TerminalIngredients:
        """Inverse of `to_dict`; ValueError on a malformed document."""
        try:
            level = math.inf if doc.get("level") is None else float(doc["level"])
            return cls(P=np.array(doc["P"], dtype=float), K=np.array(doc["K"], dtype=float), level=level,
                       method=str(doc["method"]), info=dict(doc.get("info", {})))
        except (KeyError, TypeError) as exc:
            raise ValueError(f"invalid terminal ingredients: {exc!r}") from None


def _weight(w: Any, n: int) -> np.ndarray:
    """A weight given as n diagonal entries or an (n, n) matrix -> symmetric (n, n)."""
    w = np.asarray(w, dtype=float)
    w = np.diag(w) if w.ndim == 1 else w
    if w.shape != (n, n):
        raise ValueError(f"weight must have {n} diagonal entries or be {n}x{n}, got shape {w.shape}")
    return 0.5 * (w + w.T)


def _level(P: np.ndarray, K: np.ndarray, u_min: Any, u_max: Any, x_max: Any = None) -> tuple[float, str]:
    """Largest level with |K_j e| <= b_j (and |e_j| <= x_max_j if given) on {e' P e <= level}; what binds."""
    if u_min is None and u_max is None and x_max is None:
        return math.inf, "none"
    p_inv = np.linalg.inv(P)
    limits: list[tuple[float, str]] = []
    if u_min is not None or u_max is not None:
        lo = -np.inf * np.ones(2) if u_min is None else np.asarray(u_min, dtype=float)
        hi = np.inf * np.ones(2) if u_max is None else np.asarray(u_max, dtype=float)
        if np.any(lo >= 0.0) or np.any(hi <= 0.0):
            raise ValueError(f"input-deviation limits must satisfy u_min < 0 < u_max, got {lo} and {hi}")
        b = np.minimum(-lo, hi)
        spread = np.einsum("ji,ik,jk->j", K, p_inv, K)
        limits += [(b[j] ** 2 / spread[j], f"input {j}") for j in range(2) if spread[j] > 0.0]
    if x_max is not None:
        xb = np.asarray(x_max, dtype=float)
        limits += [(xb[j] ** 2 / p_inv[j, j], f"state {j}") for j in range(3)]
    return min(limits) if limits else (math.inf, "none")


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


def design_terminal(vertices: Sequence[tuple[np.ndarray, np.ndarray]] | tuple[np.ndarray, np.ndarray],
                    Q: Any, R: Any, u_min: Any = -DEFAULT_INPUT_DEVIATION, u_max: Any = DEFAULT_INPUT_DEVIATION,
                    x_max: Any = None, p_min: float = 1e-3, p_max: float = 1e6,
                    solver: str = "CLARABEL") -> TerminalIngredients:
    """LMI design over the polytope of local models (see the module docstring).

    vertices: (A, B) pairs or stacked arrays (n,3,3), (n,3,2); Q (3 or 3x3), R (2 or 2x2) the stage weights;
    u_min < 0 < u_max: limits of the input deviation K e; x_max: optional |e_j| limits for the set;
    p_min I <= P <= p_max I keeps the SDP well conditioned (vy has almost no weight: 6.5e-7) and gives
    infeasible vertex sets a clean infeasibility certificate.
    The solution is accepted when it passes the checks (strict Lyapunov decrease at every vertex, cost-bound
    residual <= 1e-6 of |P|), whatever the solver's status (SCS is tried only if `solver` errs). Raises
    RuntimeError if the LMIs are infeasible (no common P exists for these vertices) or the checks fail.
    """
    import cvxpy as cp  # offline only: never imported by the control loop

    a_v, b_v = _as_vertex_arrays(vertices)
    q, r = _weight(Q, 3), _weight(R, 2)
    q_half, r_half = scipy.linalg.sqrtm(q).real, scipy.linalg.sqrtm(r).real
    y = cp.Variable((3, 3), symmetric=True)
    w = cp.Variable((2, 3))
    x_bound = cp.Variable((3, 3), symmetric=True)
    eye3, z33, z32 = np.eye(3), np.zeros((3, 3)), np.zeros((3, 2))
    # X >= Y^-1 = P, p_min I <= P <= p_max I
    constraints = [cp.bmat([[x_bound, eye3], [eye3, y]]) >> 0, y << eye3 / p_min, y >> eye3 / p_max]
    for a, b in zip(a_v, b_v):
        ayw = a @ y + b @ w
        lmi = cp.bmat([[y, ayw.T, y @ q_half, w.T @ r_half],
                       [ayw, y, z33, z32],
                       [q_half @ y, z33, eye3, z32],
                       [r_half @ w, z32.T, z32.T, np.eye(2)]])
        constraints.append(0.5 * (lmi + lmi.T) >> 0)
    problem = cp.Problem(cp.Minimize(cp.trace(x_bound)), constraints)
    outcome = "not solved"
    for name in dict.fromkeys([solver, "SCS"]):  # SCS only when the first solver errs or returns nothing
        try:
            problem.solve(solver=name)
        except cp.error.SolverError as exc:
            outcome = f"{name} failed: {exc}"
            continue
        outcome = f"{name}: {problem.status}"
        if y.value is not None or problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            break
    if y.value is None or problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        raise RuntimeError(f"terminal LMIs not solved ({outcome}) for {len(a_v)} vertices: "
                           "no common quadratic Lyapunov function exists for this model region")
    P = np.linalg.inv(y.value)
    P = 0.5 * (P + P.T)
    K = w.value @ P
    worst_dec, worst_cost = _closed_loop_margins(a_v, b_v, P, K, q, r)
    if not (worst_dec < 0.0 and worst_cost <= 1e-6):
        raise RuntimeError(f"terminal LMIs not solved ({outcome}; checks failed: decrease {worst_dec:.3g}, "
                           f"cost-bound residual {worst_cost:.3g}) for {len(a_v)} vertices: no common "
                           "quadratic Lyapunov function for this model region")
    level, binding = _level(P, K, u_min, u_max, x_max)
    info = {"vertices": len(a_v), "solver": name, "status": problem.status, "binding": binding,
            "max_decrease_eig": worst_dec, "max_cost_bound_residual": worst_cost, "p_min": p_min, "p_max": p_max,
            "u_min": None if u_min is None else np.broadcast_to(np.asarray(u_min, dtype=float), (2,)).tolist(),
            "u_max": None if u_max is None else np.broadcast_to(np.asarray(u_max, dtype=float), (2,)).tolist(),
            "Q": q.tolist(), "R": r.tolist()}
    return TerminalIngredients(P=P, K=K, level=level, method="lmi", info=info)


def dare_terminal(A: np.ndarray, B: np.ndarray, Q: Any, R: Any, u_min: Any = None, u_max: Any = None,
                  x_max: Any = None) -> TerminalIngredients:
    """Fallback at one operating point: P from the discrete Riccati equation, the LQR gain K, and the level
    from the input-deviation limits (inf when none are given). No robustness to other operating points."""
    a, b = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    q, r = _weight(Q, 3), _weight(R, 2)
    P = scipy.linalg.solve_discrete_are(a, b, q, r)
    P = 0.5 * (P + P.T)
    K = -np.linalg.solve(r + b.T @ P @ b, b.T @ P @ a)
    level, binding = _level(P, K, u_min, u_max, x_max)
    return TerminalIngredients(P=P, K=K, level=level, method="dare", info={"binding": binding})


def vertices_from_model(model: PredictionModel, n_vx: int = 14, n_delta: int = 11, margin: float = 0.1,
                        linearization: str = "blend") -> tuple[np.ndarray, np.ndarray]:
    """Local models (A (n,3,3), B (n,3,2)) of `model` at its steady states over a vx x delta grid.

    The grid spans the envelope (and, for a TS model, its data `bounds`) less `margin` of the vx and delta
    ranges at each end (a learned model extrapolates badly at the edges of its data: a TS model's Jacobian
    there can have a spectral radius of 1.2 where the car's is 0.98); points whose steady state leaves the
    state envelope or the input bounds are dropped. Steady states, not the full 5-D box: at envelope
    corners that are physically unreachable (e.g. vx = 0.1 m/s with |omega| = 1.96 rad/s: tyres saturated,
    steering gain reversed) no common Lyapunov function exists, and the terminal set only lives near steady
    references anyway. `linearization` must be the one the MPC predicts with (`MPCSettings.linearization`).
    """
    lo, hi = np.r_[X_MIN, U_MIN], np.r_[X_MAX, U_MAX]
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


def attach_terminal(model: Any, Q: Any, R: Any, path: str | os.PathLike | None = None,
                    u_min: Any = -DEFAULT_INPUT_DEVIATION, u_max: Any = DEFAULT_INPUT_DEVIATION,
                    vertices: tuple[np.ndarray, np.ndarray] | None = None,
                    linearization: str = "blend") -> TerminalIngredients:
    """Design the LMI terminal ingredients for `model` and store them as `model.terminal` (a dict).

    Q, R: the MPC's stage weights (`MPCSettings.Q`, `.R`); vertices default to `vertices_from_model(model,
    linearization=...)` (use the MPC's `linearization`; it is recorded in the ingredients' info). With `path`,
    the model is saved there (`model.save(path)`, a TSModel) so the MPC finds the ingredients next run.
    """
    if vertices is None:
        vertices = vertices_from_model(model, linearization=linearization)
    ingredients = design_terminal(vertices, Q, R, u_min=u_min, u_max=u_max)
    ingredients.info["linearization"] = linearization
    model.terminal = ingredients.to_dict()
    if path is not None:
        model.save(path)
    return ingredients
