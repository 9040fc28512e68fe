"""Physics prediction model: the reference BARC equations discretized by RK4 and linearized on demand.

This is the LTV-MPC's model and the comparator for the learned TS model. `matrices(zeta)` is the affine
linearization of the step map at zeta, by central differences batched over all points at once.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from testbench.envelope import STEP
from testbench.plant.barc import BarcParameters, rk4_step

_EPS = np.array([1e-5, 1e-6, 1e-5, 1e-6, 1e-5])


@dataclass
class PhysicsModel:
    """The reference plant's velocity dynamics as a discrete model at `step`."""

    params: BarcParameters = field(default_factory=BarcParameters)
    step: float = STEP

    def predict(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
        return rk4_step(x, u, self.step, self.params)

    def matrices(self, zeta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        zeta = np.asarray(zeta, dtype=float)
        single = zeta.ndim == 1
        z = np.atleast_2d(zeta)
        n = z.shape[0]
        pert = np.concatenate([np.diag(_EPS), -np.diag(_EPS), np.zeros((1, 5))])  # (11, 5)
        pts = (z[:, None, :] + pert[None, :, :]).reshape(-1, 5)
        out = self.predict(pts[:, :3], pts[:, 3:]).reshape(n, 11, 3)
        jac = (out[:, :5, :] - out[:, 5:10, :]) / (2.0 * _EPS[None, :, None])  # (n, 5, 3)
        a_mat = np.swapaxes(jac[:, :3, :], 1, 2)
        b_mat = np.swapaxes(jac[:, 3:, :], 1, 2)
        c_vec = out[:, 10, :] - np.einsum("nij,nj->ni", a_mat, z[:, :3]) - np.einsum("nij,nj->ni", b_mat, z[:, 3:])
        return (a_mat[0], b_mat[0], c_vec[0]) if single else (a_mat, b_mat, c_vec)

    def linearize(self, zeta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The Taylor expansion of `predict` at zeta: for this model that is `matrices` itself."""
        return self.matrices(zeta)

    def jacobian(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a_mat, b_mat, _ = self.matrices(np.concatenate([np.asarray(x, float), np.asarray(u, float)], axis=-1))
        return a_mat, b_mat
