"""States of a recording that a sensor did not measure: a Rauch-Tung-Striebel smoother over the physics model.

Over a segment x_0..x_N of [vx, vy, omega] with inputs u_k held over [t_k, t_k+1), the model is the BARC
equations (`PhysicsModel`, RK4 at the step) linearized along a trajectory: x_k+1 = A_k x_k + B_k u_k + C_k + w_k,
w_k ~ N(0, diag(process_std^2)); the measured states are y_k = H x_k + v_k, v_k ~ N(0, diag(noise_std^2)). A
Kalman filter forward and the RTS recursion backward give the smoothed mean and covariance of every state at
every step (each estimate uses the whole segment, before and after it). The model is linearized again along the
smoothed trajectory and the smoother repeated (`passes`): an iterated smoother, which converges to the
maximum a posteriori trajectory of the nonlinear model.

Trust: an unmeasured vy comes from the model alone, driven by the measured omega and vx and the inputs; its
posterior std (`std`) says how well the model and the data pin it, not how wrong the model is for the car. A
car far from the BARC equations (other tyres, mass) gets a vy biased by that difference.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from testbench.model.physics import PhysicsModel


@dataclass(frozen=True)
class Smoothed:
    """Smoothed states (N, 3) and their posterior std (N, 3)."""

    states: np.ndarray
    std: np.ndarray


def noise_level(signal: np.ndarray) -> float:
    """Measurement noise std of a sampled signal from its second differences (robust: median absolute
    deviation); the signal's own curvature over two steps is taken as negligible next to the noise."""
    d2 = np.diff(signal, 2)
    d2 = d2[np.isfinite(d2)]
    if d2.size == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


def smooth(measured: np.ndarray, inputs: np.ndarray, step: float, noise_std: np.ndarray,
           process_std: np.ndarray, model: PhysicsModel | None = None, passes: int = 3) -> Smoothed:
    """The iterated RTS smoother over one segment (module docstring).

    measured (N, 3): [vx, vy, omega] with a column of NaN for a state that is not measured; inputs (N, 2)
    (the last row is not used); noise_std (3,) of the measured states; process_std (3,) per step."""
    model = model or PhysicsModel(step=step)
    n = len(measured)
    seen = np.isfinite(measured).all(axis=0)
    h_mat = np.eye(3)[seen]
    r_mat = np.diag(np.maximum(np.asarray(noise_std, dtype=float)[seen], 1e-9) ** 2)
    q_mat = np.diag(np.asarray(process_std, dtype=float) ** 2)
    y = measured[:, seen]
    guess = np.where(np.isfinite(measured), measured, 0.0)
    p0 = np.diag(np.where(seen, np.asarray(noise_std, dtype=float) ** 2 + 1e-12, 0.1 ** 2))
    mean, cov = guess, np.repeat(p0[None], n, axis=0)
    for _ in range(passes):
        a_mat, b_mat, c_vec = model.matrices(np.hstack([mean[:-1], inputs[:-1]]))
        drift = np.einsum("nij,nj->ni", b_mat, inputs[:-1]) + c_vec
        mean, cov = _rts(y, h_mat, r_mat, q_mat, a_mat, drift, guess[0], p0)
    return Smoothed(mean, np.sqrt(np.maximum(np.diagonal(cov, axis1=1, axis2=2), 0.0)))


def _rts(y: np.ndarray, h_mat: np.ndarray, r_mat: np.ndarray, q_mat: np.ndarray, a_mat: np.ndarray,
         drift: np.ndarray, x0: np.ndarray, p0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Kalman filter and RTS smoother of x_k+1 = A_k x_k + d_k + w, y_k = H x_k + v."""
    n = len(y)
    xf, pf = np.empty((n, 3)), np.empty((n, 3, 3))
    xp, pp = np.empty((n, 3)), np.empty((n, 3, 3))
    x, p = x0.astype(float), p0.astype(float)
    for k in range(n):
        if k:
            x = a_mat[k - 1] @ x + drift[k - 1]
            p = a_mat[k - 1] @ p @ a_mat[k - 1].T + q_mat
        xp[k], pp[k] = x, p
        s = h_mat @ p @ h_mat.T + r_mat
        gain = np.linalg.solve(s, h_mat @ p).T
        x = x + gain @ (y[k] - h_mat @ x)
        p = (np.eye(3) - gain @ h_mat) @ p
        xf[k], pf[k] = x, p
    xs, ps = xf.copy(), pf.copy()
    for k in range(n - 2, -1, -1):
        g = np.linalg.solve(pp[k + 1].T, (pf[k] @ a_mat[k].T).T).T
        xs[k] = xf[k] + g @ (xs[k + 1] - xp[k + 1])
        ps[k] = pf[k] + g @ (ps[k + 1] - pp[k + 1]) @ g.T
    return xs, ps
