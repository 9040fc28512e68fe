"""Affine one-step models of a prediction model along a horizon, and its steady states.

Shared by the MPC (stage models), the terminal design (local models at steady states) and identification
checks. `linearize(model, zeta, method)` gives x+ = A x + B u + C at scheduling points zeta (n, 5).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from testbench.model.base import PredictionModel

LINEARIZATIONS = ("blend", "taylor")


def linearize(model: PredictionModel, zeta: np.ndarray, method: str = "blend"
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Affine one-step models x+ = A x + B u + C at the scheduling points zeta (n, 5).

    `blend`: `model.matrices(zeta)`, the paper's quasi-LPV instantiation (for the physics model this is its
    Taylor linearization already). `taylor`: the first-order expansion of `model.predict` at zeta,
    A, B = model.jacobian(x, u) (batched), C = f(x, u) - A x - B u. The two differ for a learned TS model
    whose membership functions carry part of an input's effect: its blended B is then not the sensitivity
    of its own prediction (identification keeps them consistent and checks it: docs/model.md).
    """
    if method == "blend":
        return model.matrices(zeta)
    if method != "taylor":
        raise ValueError(f"linearization must be one of {LINEARIZATIONS}, got {method!r}")
    if hasattr(model, "linearize"):  # the TS model's fused expansion (one pass over its weights)
        return model.linearize(zeta)
    x, u = zeta[..., :3], zeta[..., 3:]
    a_m, b_m = model.jacobian(x, u)
    c_v = model.predict(x, u) - np.einsum("...ij,...j->...i", a_m, x) - np.einsum("...ij,...j->...i", b_m, u)
    return a_m, b_m, c_v


def steady_states(model: PredictionModel, vx: Any, delta: Any, iterations: int = 30) -> np.ndarray:
    """Steady operating points zeta = [vx, vy, omega, delta, a] (n, 5) of the model for given vx and delta.

    Newton's method on x = model.predict(x, u) with the unknowns w = (vy, omega, a), its Jacobian by forward
    differences of `predict` (batched over all points: uses nothing but the prediction itself). Points that
    do not converge come back as NaN rows.
    """
    vx, delta = np.broadcast_arrays(np.asarray(vx, dtype=float).ravel(), np.asarray(delta, dtype=float).ravel())
    n = vx.size
    eps = 1e-6
    unknown = [1, 2, 4]  # vy, omega, a in zeta
    zeta = np.column_stack([vx, np.zeros(n), np.zeros(n), delta, np.zeros(n)])
    done = np.zeros(n, dtype=bool)
    for _ in range(iterations):
        pts = np.repeat(zeta[None], 4, axis=0)  # base point and one perturbation per unknown
        pts[np.arange(1, 4), :, unknown] += eps
        pts = pts.reshape(-1, 5)
        residual = (model.predict(pts[:, :3], pts[:, 3:]) - pts[:, :3]).reshape(4, n, 3)
        jac = np.stack([(residual[k + 1] - residual[0]) / eps for k in range(3)], axis=2)  # (n, 3, 3)
        step = np.linalg.solve(jac, residual[0][..., None])[..., 0]
        zeta[:, unknown] -= step
        done = np.max(np.abs(step), axis=1) < 1e-10
        if done.all():
            break
    zeta[~done] = np.nan
    return zeta
