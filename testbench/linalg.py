"""Compiled dense linear algebra for the blocks' small systems (numba, cached on disk).

The MPC and the MHE solve one symmetric positive definite system per step (12 x 12 and 30 x 30). LAPACK's
dposv through scipy spends most of its time there in the call; this Cholesky solve is cheaper
(docs/performance.md), and it skips the zeros outside a band (the MHE's block-tridiagonal Hessian).
"""
from __future__ import annotations

import numba
import numpy as np

from testbench.kernelcache import note_compiling

note_compiling(__file__)  # before numba compiles (or loads) this module's kernels


@numba.njit("b1(f8[:, :], f8[:], i8, f8[:, :], f8[:])", cache=True, nogil=True)
def cholesky_solve(a: np.ndarray, b: np.ndarray, band: int, factor: np.ndarray, x: np.ndarray) -> bool:
    """Solve a x = b for symmetric positive definite a (n, n) whose entries vanish beyond `band` off the diagonal
    (band >= n - 1: dense), with factor (n, n) as scratch for the lower Cholesky factor; False (x undefined) when
    a is not positive definite or not finite, as LAPACK's dposv reports info != 0."""
    n = a.shape[0]
    for j in range(n):
        lo = max(0, j - band)
        acc = a[j, j]
        for k in range(lo, j):
            acc -= factor[j, k] * factor[j, k]
        if not acc > 0.0:  # also NaN
            return False
        d = np.sqrt(acc)
        factor[j, j] = d
        for i in range(j + 1, min(n, j + band + 1)):
            acc = a[i, j]
            for k in range(max(lo, i - band), j):
                acc -= factor[i, k] * factor[j, k]
            factor[i, j] = acc / d
    for i in range(n):  # L y = b
        acc = b[i]
        for k in range(max(0, i - band), i):
            acc -= factor[i, k] * x[k]
        x[i] = acc / factor[i, i]
    for i in range(n - 1, -1, -1):  # L' x = y
        acc = x[i]
        for k in range(i + 1, min(n, i + band + 1)):
            acc -= factor[k, i] * x[k]
        x[i] = acc / factor[i, i]
    return np.isfinite(x).all()
