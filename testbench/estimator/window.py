"""The MHE window's normal equations, as one compiled loop (numba, cached on disk).

The window's Hessian is block tridiagonal (3 x 3 blocks): filling it with numpy takes a dozen small array
operations per step; this loop writes the same numbers in one pass. The problem is `testbench.estimator.mhe`'s
(its docstring and `TSMHE._solve`).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from testbench.kernelcache import note_compiling

note_compiling(__file__)  # before numba compiles (or loads) this module's kernels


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


@numba.njit(cache=True, nogil=True)
def _sym_inverse(m: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric 3x3 matrix (adjugate over determinant; singular: non-finite entries, which make the
    next window's solve fail instead of raising here)."""
    a, b, c, d, e, f = m[0, 0], m[0, 1], m[0, 2], m[1, 1], m[1, 2], m[2, 2]
    ca, cb, cc = d * f - e * e, c * e - b * f, b * e - c * d
    cd, ce, cf = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * ca + b * cb + c * cc
    s = 1.0 / det if det != 0.0 else math.inf
    out = np.empty((3, 3))
    out[0, 0], out[0, 1], out[0, 2] = ca * s, cb * s, cc * s
    out[1, 0], out[1, 1], out[1, 2] = cb * s, cd * s, ce * s
    out[2, 0], out[2, 1], out[2, 2] = cc * s, ce * s, cf * s
    return out


@numba.njit("void(f8[:, :], f8[:], f8[:, :], f8[:, :], f8[:, :])", cache=True, nogil=True)
def slide_weight(w0: np.ndarray, rw0: np.ndarray, a0: np.ndarray, qn: np.ndarray, out: np.ndarray) -> None:
    """The arrival weight after the oldest sample leaves the window, into out (3, 3): W = P^-1 with
    P = A_0 (W_0 + H' R_0 H)^-1 A_0' + Qn (the measurement update only if the sample was accepted, rw0[0] > 0),
    symmetrized before its inverse (round-off would make P slightly asymmetric)."""
    w = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            w[r, c] = w0[min(r, c), max(r, c)]  # the upper triangle, mirrored
    if rw0[0] > 0.0:
        w[0, 0] += rw0[0]
        w[2, 2] += rw0[1]
    p_inv = _sym_inverse(w)
    p = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            acc = 0.0
            for i in range(3):
                for j in range(3):
                    acc += a0[r, i] * p_inv[i, j] * a0[c, j]
            p[r, c] = acc + qn[r, c]
    for r in range(3):
        for c in range(r + 1, 3):
            p[r, c] = p[c, r] = 0.5 * (p[r, c] + p[c, r])
    out[:, :] = _sym_inverse(p)


@numba.njit("b1(f8[:], f8[:], f8[:])", cache=True, nogil=True)
def inside(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether lo <= x <= hi everywhere (the window's unconstrained solution already in X_d); a NaN is never
    inside (one pass, where numpy's comparisons and reductions are four calls)."""
    for i in range(x.shape[0]):
        if not lo[i] <= x[i] <= hi[i]:
            return False
    return True
