"""Vertex systems the paper's polytopic terminal design can use: the consequent fit under a common contraction.

A TS model's vertex systems (A_i, B_i) (rule i of every sub-system, `TSModel.vertex_systems`) are rule
consequents, not local linearizations: where a rule has little data its consequent is an extrapolation (an
unconstrained fit on the BARC data has vertex spectral radii up to 3.8 and steering gains of either sign), and
no common quadratic Lyapunov function exists for them, so the LMI over the vertices is infeasible.

`constrain_vertices` solves the consequents again (the premises fixed, the same least squares with its ridge
and consistency penalty: `Consequents`) under the constraint that every vertex's closed loop under a gain K
contracts in one metric P:

    || P^1/2 (A_i + B_i K) P^-1/2 ||_2 <= contraction        for every rule i     (6x6 LMIs, one convex problem)

K is the gain of the sampled terminal design (local models at the model's steady states, physically
meaningful); P is the metric in which the unconstrained vertices come closest to contracting under K while the
sampled local models contract by `contraction` too (bisection on the vertices' factor). Then (c P, K) is a
feasible point of the polytopic LMI for a large enough c, so the polytopic design over the vertices exists.
Rules the data determine well move little; rules without data move to the constraint. cvxpy with Clarabel,
deterministic.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.linalg

from testbench.model.anfis import Anfis

_P_MAX = 1e4
"""Upper bound of the metric (the lower bound is I): keeps the bisection's SDPs well conditioned."""


def _vertex_rows(subs: Sequence[Anfis], change: bool) -> tuple[np.ndarray, np.ndarray]:
    """Vertex systems (A (R,3,3), B (R,3,2)) of three sub-systems, as `TSModel.from_anfis` exports them."""
    theta = np.stack([s.physical()["theta"] for s in subs])  # (3, R, 6)
    a_v = np.swapaxes(theta[:, :, :3], 0, 1).copy()
    if change:
        a_v += np.eye(3)
    return a_v, np.swapaxes(theta[:, :, 3:5], 0, 1).copy()


def _contraction(closed: np.ndarray, metric: np.ndarray) -> np.ndarray:
    """Induced 2-norms of P^1/2 A_cl P^-1/2 for closed loops (n,3,3)."""
    root = scipy.linalg.sqrtm(metric).real
    return np.linalg.norm(root @ closed @ np.linalg.inv(root), 2, axis=(1, 2))


def _metric(vertices: np.ndarray, samples: np.ndarray, contraction: float, start: np.ndarray,
            rounds: int = 8) -> tuple[np.ndarray, float]:
    """The metric P (I <= P <= _P_MAX I) minimizing the vertices' contraction factor (bisection, geometric) under
    the constraint that the sampled closed loops contract by `contraction`; `start` is a feasible metric."""
    import cvxpy as cp

    def feasible(rho: float) -> np.ndarray | None:
        p = cp.Variable((3, 3), symmetric=True)
        cons = [p >> np.eye(3), p << _P_MAX * np.eye(3)]
        cons += [a.T @ p @ a << rho ** 2 * p for a in vertices]
        cons += [a.T @ p @ a << contraction ** 2 * p for a in samples]
        problem = cp.Problem(cp.Minimize(0), cons)
        try:
            problem.solve(solver="CLARABEL")
        except cp.error.SolverError:
            return None
        return p.value if problem.status == cp.OPTIMAL else None

    scale = np.linalg.eigvalsh(start)[0]
    best = start / scale  # the start metric, normalized to P >= I
    if np.linalg.eigvalsh(best)[-1] > _P_MAX:
        best = np.eye(3)
    hi = float(_contraction(vertices, best).max()) * (1 + 1e-6)
    lo = contraction
    for _ in range(rounds):
        if hi <= lo * (1 + 1e-3):
            break
        mid = float(np.sqrt(lo * hi))
        found = feasible(mid)
        if found is None:
            lo = mid
        else:
            best, hi = found, float(_contraction(vertices, found).max())
    return best, hi


def constrain_vertices(subs: Sequence[Anfis], change: bool, gain: np.ndarray, samples: np.ndarray,
                       start: np.ndarray, contraction: float) -> tuple[list[Anfis], dict[str, Any]]:
    """The sub-systems with consequents re-solved so that every vertex contracts under `gain` (module docstring).

    subs: the three trained sub-systems (with their `consequents` systems); gain K (2,3) and `start` (a metric
    in which the sampled closed loops contract: the sampled terminal design's P); samples (n,3,3): the sampled
    closed loops A_s + B_s K. Returns the new sub-systems and a record of the fit."""
    import cvxpy as cp

    if any(s.consequents is None for s in subs):
        raise ValueError("constrain_vertices needs sub-systems trained by anfis.fit (their consequent systems)")
    a_v, b_v = _vertex_rows(subs, change)
    before = a_v + b_v @ gain
    metric, raw = _metric(before, samples, contraction, start)
    root = scipy.linalg.sqrtm(metric).real
    root_inv = np.linalg.inv(root)
    scale = subs[0].scale
    rules, coef = subs[0].theta.shape
    devs = [cp.Variable((rules, coef)) for _ in subs]
    cost = 0
    for sub, dev in zip(subs, devs):
        system = sub.consequents
        assert system is not None  # checked above
        factor = np.linalg.cholesky(system.gram)
        flat = cp.reshape(dev, (rules * coef,), order="C")
        cost += cp.sum_squares(factor.T @ flat) - 2 * system.rhs @ flat
    lmis = []
    eye3 = np.eye(3)
    for i in range(rules):
        rows_a, rows_b = [], []
        for j, (sub, dev) in enumerate(zip(subs, devs)):
            theta = sub.theta_arx + dev[i]  # physical coefficients: theta / scale (plus the identity for a change)
            rows_a.append((eye3[j] if change else 0.0) + cp.multiply(theta[:3], 1.0 / scale[:3]))
            rows_b.append(cp.multiply(theta[3:5], 1.0 / scale[3:5]))
        m = root @ (cp.vstack(rows_a) + cp.vstack(rows_b) @ gain) @ root_inv
        lmis.append(cp.bmat([[contraction * eye3, m], [m.T, contraction * eye3]]) >> 0)
    problem = cp.Problem(cp.Minimize(cost), lmis)
    problem.solve(solver="CLARABEL")
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or devs[0].value is None:
        raise RuntimeError(f"constrained consequent fit not solved (Clarabel: {problem.status})")
    out = [dataclasses.replace(sub, theta=sub.theta_arx + dev.value) for sub, dev in zip(subs, devs)]
    a_new, b_new = _vertex_rows(out, change)
    after = _contraction(a_new + b_new @ gain, metric)
    info = {"contraction": contraction, "status": problem.status,
            "vertex_contraction_unconstrained": raw,
            "vertex_contraction": float(after.max()),
            "vertex_spectral_radius": {
                "unconstrained": float(np.abs(np.linalg.eigvals(a_v)).max()),
                "constrained": float(np.abs(np.linalg.eigvals(a_new)).max())},
            "metric": metric.tolist(), "gain": np.asarray(gain).tolist()}
    return out, info
