"""Terminal ingredients of the MPC (terminal cost P, local gain K, terminal set), designed offline.

The MPC's terminal cost is (x_N - x_s)' P (x_N - x_s) and its terminal set is the ellipsoid
chi = {x : (x - x_s)' P (x - x_s) <= level} around the steady state x_s of the reference. Designs:

- `design_terminal` (quasi-LPV LMI, the paper's reference design, Alcala et al. 2019): a common P = Y^-1 and one
  gain K = W Y^-1 for a set of local linear models (A_v, B_v), from the LMIs (for every v)

      [[Y,            (A_v Y + B_v W)',  Y Q^1/2,  W' R^1/2],
       [A_v Y + B_v W, Y,                0,        0       ],
       [Q^1/2 Y,       0,                I,        0       ],
       [R^1/2 W,       0,                0,        I       ]]  >= 0,

  i.e. (A_v + B_v K)' P (A_v + B_v K) - P <= -(Q + K' R K), minimizing trace(P) (the tightest cost bound).
  Then `level` is the largest value for which the input limits hold inside the ellipsoid:
  level = min_j b_j^2 / (K_j P^-1 K_j') with b_j = min(-u_min_j, u_max_j) (the limits of the input deviation).
  Two choices of the local models (`SOURCES`), both stored in a TS model file by `design_terminals`:
  - `vertices`: the model's own vertex systems (`TSModel.vertex_systems`), the paper's polytopic design. It
    exists only for a model whose vertex systems were constrained in identification
    (`testbench.identify.vertices`), and only for the blended (`blend`) form, whose matrices they span;
  - `sampled`: the model's stage matrices, in the MPC's `linearization`, at its steady states over a vx x delta
    grid 10 % inside the envelope / data range (`testbench.model.lmi.sampled_models`).
- `dare_terminal`: the fallback at one operating point (scipy's discrete algebraic Riccati equation, LQR gain),
  with the same level rule.

What is guaranteed, for the deviation e = x - x_s of a steady reference, under u = u_s + K e, for every
(possibly time-varying) sequence of models in the convex hull of the local models:
- the ellipsoid {e' P e <= level} is invariant (P is a common Lyapunov function, every sub-level set too);
- e' P e bounds the infinite-horizon cost sum e'Q e + (K e)' R (K e) from above;
- the input deviation K e stays within [u_min, u_max] inside the ellipsoid.
What is NOT guaranteed:
- the rate bounds DU_MAX (K e may change faster than 0.05 rad / 0.5 m/s^2 per step);
- the QP's own cost weights R on the input *changes*; the bound above weights the input deviation;
- models outside the hull: sampled models are samples, not a proof for every zeta; the R vertex systems span
  the blended model only where its rows share their weights (each sub-system has its own, docs/model.md);
- tracking offset: only steady references (x_s, u_s) of the model are covered, and the state envelope
  X_MIN..X_MAX is not part of the set unless `x_max` is given (the MPC keeps the envelope as soft constraints).
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from testbench.model.lmi import lyapunov_design, sampled_models, weight_matrix
from testbench.vehicle import BARC

METHODS = ("lmi", "dare")
SOURCES = ("vertices", "sampled")
"""Local models of an LMI design stored in a model file: the model's vertex systems, or sampled steady states."""

DEFAULT_INPUT_DEVIATION = (BARC.u_max - BARC.u_min) / 4.0
"""Input-deviation limits `design_terminals` designs for: references whose steady input lies in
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


def design_terminal(vertices: Sequence[tuple[np.ndarray, np.ndarray]] | tuple[np.ndarray, np.ndarray],
                    Q: Any, R: Any, u_min: Any = -DEFAULT_INPUT_DEVIATION, u_max: Any = DEFAULT_INPUT_DEVIATION,
                    x_max: Any = None, p_min: float = 1e-3, p_max: float = 1e6,
                    solver: str = "CLARABEL") -> TerminalIngredients:
    """LMI design over the polytope of local models (see the module docstring): `lyapunov_design` (its
    arguments, checks and errors), then the level of the set from the input-deviation limits.

    vertices: (A, B) pairs or stacked arrays (n,3,3), (n,3,2); Q (3 or 3x3), R (2 or 2x2) the stage weights;
    u_min < 0 < u_max: limits of the input deviation K e; x_max: optional |e_j| limits for the set.
    RuntimeError if the LMIs are infeasible (no common P exists for these vertices) or the checks fail.
    """
    P, K, info = lyapunov_design(vertices, Q, R, p_min=p_min, p_max=p_max, solver=solver)
    level, binding = _level(P, K, u_min, u_max, x_max)
    info.update(binding=binding, max_decrease_eig=info.pop("max_decrease_eig"),
                max_cost_bound_residual=info.pop("max_cost_bound_residual"), p_min=p_min, p_max=p_max,
                u_min=None if u_min is None else np.broadcast_to(np.asarray(u_min, dtype=float), (2,)).tolist(),
                u_max=None if u_max is None else np.broadcast_to(np.asarray(u_max, dtype=float), (2,)).tolist(),
                Q=info.pop("Q"), R=info.pop("R"))
    return TerminalIngredients(P=P, K=K, level=level, method="lmi", info=info)


def dare_terminal(A: np.ndarray, B: np.ndarray, Q: Any, R: Any, u_min: Any = None, u_max: Any = None,
                  x_max: Any = None) -> TerminalIngredients:
    """Fallback at one operating point: P from the discrete Riccati equation, the LQR gain K, and the level
    from the input-deviation limits (inf when none are given). No robustness to other operating points."""
    a, b = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    q, r = weight_matrix(Q, 3), weight_matrix(R, 2)
    P = scipy.linalg.solve_discrete_are(a, b, q, r)
    P = 0.5 * (P + P.T)
    K = -np.linalg.solve(r + b.T @ P @ b, b.T @ P @ a)
    level, binding = _level(P, K, u_min, u_max, x_max)
    return TerminalIngredients(P=P, K=K, level=level, method="dare", info={"binding": binding})


def design_terminals(model: Any, Q: Any, R: Any, vertices: bool = True, grid: tuple[int, int] = (14, 11),
                     u_min: Any = -DEFAULT_INPUT_DEVIATION,
                     u_max: Any = DEFAULT_INPUT_DEVIATION) -> tuple[dict[str, dict[str, dict]], dict[str, str]]:
    """Every LMI design the MPC can take from a TS model file, and why any other is missing.

    Returns ({linearization: {source: ingredients dict}}, {"linearization/source": reason}): `blend` gets
    `sampled` and (with `vertices`) `vertices`; `taylor` gets `sampled` (its matrices are not blends of the
    vertices). A design whose LMIs have no solution is left out with its reason (the MPC then falls back to
    `dare`). `grid`: the sampled design's vx x delta grid (`sampled_models`). Q, R: the MPC's stage weights (`MPCSettings.Q`, `.R`). Store the first as `model.terminal` (the MPC
    reads `model.terminal[linearization][source]`). Proving the vertex LMIs infeasible can take the SDP solver
    minutes: pass vertices=False for a model whose vertex systems were not constrained in identification."""
    designs: dict[str, dict[str, dict]] = {}
    missing: dict[str, str] = {}
    for linearization in ("blend", "taylor"):
        designs[linearization] = {}
        sources = ["sampled"]
        if vertices and linearization == "blend" and hasattr(model, "vertex_systems"):
            sources.append("vertices")
        for source in sources:
            try:
                local = (sampled_models(model, *grid, linearization=linearization) if source == "sampled"
                         else model.vertex_systems()[:2])
                ingredients = design_terminal(local, Q, R, u_min=u_min, u_max=u_max)
            except RuntimeError as exc:
                missing[f"{linearization}/{source}"] = str(exc)
                continue
            ingredients.info.update(linearization=linearization, source=source)
            designs[linearization][source] = ingredients.to_dict()
    return designs, missing


def stored_terminal(model: Any, linearization: str, source: str) -> TerminalIngredients | None:
    """The stored LMI design of `model` for this linearization and source, or None. Reads the model file's
    "terminal" entry (`design_terminals`); an older file's single design counts as `sampled` for the
    linearization it records. ValueError on a malformed entry."""
    stored = getattr(model, "terminal", None)
    if not stored:
        return None
    if not isinstance(stored, Mapping):
        raise ValueError("invalid terminal ingredients: not a mapping")
    if "P" in stored:  # one design (files before both forms were stored)
        stored = {stored.get("info", {}).get("linearization", "taylor"): {"sampled": stored}}
    doc = stored.get(linearization, {}).get(source)
    return None if doc is None else TerminalIngredients.from_dict(doc)
