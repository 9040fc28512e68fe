"""The MHE window's normal equations, as one compiled loop (numba, cached on disk).

The window's Hessian is block tridiagonal (3 x 3 blocks): filling it with numpy takes a dozen small array
operations per step; this loop writes the same numbers in one pass. The problem is `testbench.estimator.mhe`'s
(its docstring and `TSMHE._solve`).
"""
from __future__ import annotations

import numba
import numpy as np


@numba.njit("b1(f8[:, :], f8[:], f8[:, :, :], f8[:, :], f8[:], f8[:, :], f8[:, :], f8[:, :], f8[:])", cache=True,
            nogil=True)
def normal_equations(w0: np.ndarray, prior: np.ndarray, a: np.ndarray, c: np.ndarray, q: np.ndarray,
                     rw: np.ndarray, ry: np.ndarray, hess: np.ndarray, rhs: np.ndarray) -> bool:
    """hess X = rhs of the n-sample window, written into hess (3n, 3n) and rhs (3n,); False if not finite.

    The cost |x_0 - prior|^2_W + sum_i |x_{i+1} - A_i x_i - c_i|^2_Q + sum_i |y_i - H x_i|^2_R (H picks vx and
    omega) as X' hess X - 2 rhs' X + const: diagonal blocks W (block 0) or Q, plus A_i' Q A_i and the
    measurement weights rw_i on (vx, omega); blocks -Q A_i below the diagonal and their transposes above it;
    rhs_0 = W prior, rhs_{i+1} = Q c_i, rhs_i -= A_i' Q c_i, rhs_i += ry_i = R y_i on (vx, omega)."""
    n = rw.shape[0]
    hess[:, :] = 0.0
    rhs[:] = 0.0
    for r in range(3):
        for col in range(3):
            hess[r, col] = w0[r, col]
            rhs[r] += w0[r, col] * prior[col]
    for i in range(1, n):
        for r in range(3):
            hess[3 * i + r, 3 * i + r] = q[r]
    for i in range(n - 1):
        o = 3 * i
        for r in range(3):
            rhs[o + 3 + r] = q[r] * c[i, r]
            for col in range(3):
                rhs[o + col] -= q[r] * c[i, r] * a[i, r, col]
                qa = q[r] * a[i, r, col]
                hess[o + 3 + r, o + col] = -qa
                hess[o + col, o + 3 + r] = -qa
        for r in range(3):
            for col in range(3):
                acc = 0.0
                for s in range(3):
                    acc += a[i, s, r] * q[s] * a[i, s, col]
                hess[o + r, o + col] += acc
    finite = True
    for i in range(n):
        o = 3 * i
        hess[o, o] += rw[i, 0]
        hess[o + 2, o + 2] += rw[i, 1]
        rhs[o] += ry[i, 0]
        rhs[o + 2] += ry[i, 1]
    for j in range(3 * n):
        finite = finite and np.isfinite(rhs[j])
        for col in range(max(j - 3, 0), min(j + 6, 3 * n)):
            finite = finite and np.isfinite(hess[j, col])
    return finite
