"""The condensed QP of the MPC from its stage models, as one compiled loop (numba, cached on disk).

Building the QP takes about thirty small array operations in numpy (a few microseconds each, for matrices of
6 x 12); this loop does the same arithmetic, in the same buffers, in one call (docs/performance.md). The
problem it builds is `testbench.controller.mpc`'s (its docstring): x_{i+1} = M_i du + m_i from
x_0 = x_hat and u_i = u_{-1} + du_0 + ... + du_i, the cost's Hessian and gradient in du, and the rows and bounds
that depend on the step.
"""
from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from testbench.kernelcache import note_compiling
from testbench.linalg import cholesky_solve

note_compiling(__file__)  # before numba compiles (or loads) this module's kernels


class CondenseData(NamedTuple):
    """What `condense` reads and fills besides the step's stage models, estimate and last input, named, in the
    kernel's parameter order: an MPC makes it once over its own buffers and calls
    `condense(a_m, b_m, c_v, x_hat, u_prev, *data)` (a NamedTuple argument itself would make numba find each
    array's type in Python on every call; a tuple unpacked into the compiled signature keeps the call's cost)."""

    target: np.ndarray
    sqrt_q: np.ndarray
    chol_p: np.ndarray
    r2: np.ndarray
    pred: np.ndarray
    weighted: np.ndarray
    hess: np.ndarray
    grad: np.ndarray
    m_free: np.ndarray
    u_box: np.ndarray
    in_bounds: np.ndarray
    x_box: np.ndarray
    env_g: np.ndarray
    env_bounds: np.ndarray
    term_box: np.ndarray
    term_g: np.ndarray
    term_bounds: np.ndarray


@numba.njit("b1(f8[:, :, :], f8[:, :, :], f8[:, :], f8[:], f8[:], f8[:, :], f8[:], f8[:, :], f8[:], f8[:, :, :], "
            "f8[:, :], f8[:, :], f8[:], f8[:, :], f8[:, :, :], f8[:, :, :], f8[:, :, :], f8[:, :, :, :], f8[:, :, :], "
            "f8[:, :], f8[:, :, :], f8[:, :])", cache=True, nogil=True)
def condense(a_m: np.ndarray, b_m: np.ndarray, c_v: np.ndarray, x_hat: np.ndarray, u_prev: np.ndarray,
             target: np.ndarray, sqrt_q: np.ndarray, chol_p: np.ndarray, r2: np.ndarray, pred: np.ndarray,
             weighted: np.ndarray, hess: np.ndarray, grad: np.ndarray, m_free: np.ndarray, u_box: np.ndarray,
             in_bounds: np.ndarray, x_box: np.ndarray, env_g: np.ndarray, env_bounds: np.ndarray,
             term_box: np.ndarray, term_g: np.ndarray, term_bounds: np.ndarray) -> bool:
    """Fill the step's QP data in place; False if any of it is not finite (then nothing may be solved).

    Stage models a_m (N, 3, 3), b_m (N, 3, 2), c_v (N, 3); targets of x_1..x_N (N, 3); cost weights sqrt(2 Q)
    (3,) on x_1..x_{N-1}, sqrt(2) chol(P)' (3, 3) on x_N, the diagonal r2 (2N,) of 2 R. Outputs: pred (N, 3, 2N + 1)
    = [M_i | m_i], the weighted residuals (3N, 2N + 1) as scratch, hess (2N, 2N) and grad (2N,) of 0.5 du'H du +
    f'du, m_free (N, 3) = m_i, the input rows' bounds (2, N, 2) = u_box - u_{-1}, the envelope rows (2, N, 3, 2N)
    = M and their bounds (2, N, 3) = x_box - m, and, when term_g has rows, the terminal rows (2, 3, 2N) = M_{N-1}
    and bounds (2, 3) = x_s + term_box - m_{N-1}."""
    n_h = a_m.shape[0]
    nd = 2 * n_h
    for i in range(n_h):
        for r in range(3):
            acc = c_v[i, r] + b_m[i, r, 0] * u_prev[0] + b_m[i, r, 1] * u_prev[1]
            for c in range(3):
                acc += a_m[i, r, c] * (x_hat[c] if i == 0 else pred[i - 1, c, nd])
            pred[i, r, nd] = acc
            m_free[i, r] = acc
            for col in range(nd):
                acc = b_m[i, r, col % 2] if col < 2 * (i + 1) else 0.0  # B_i on du_j, j <= i
                if i > 0:
                    for c in range(3):
                        acc += a_m[i, r, c] * pred[i - 1, c, col]
                pred[i, r, col] = acc
    # residuals of x_1..x_N, weighted: rows 3i + r = w_r ([M_i | m_i - target_i])_r
    for i in range(n_h):
        for r in range(3):
            row = 3 * i + r
            for col in range(nd + 1):
                if i < n_h - 1:
                    value = pred[i, r, col] - (target[i, r] if col == nd else 0.0)
                    weighted[row, col] = sqrt_q[r] * value
                else:
                    acc = 0.0
                    for c in range(3):
                        acc += chol_p[r, c] * (pred[i, c, col] - (target[i, c] if col == nd else 0.0))
                    weighted[row, col] = acc
    finite = True
    for a in range(nd):
        for b in range(a, nd + 1):
            acc = 0.0
            for row in range(3 * n_h):
                acc += weighted[row, a] * weighted[row, b]
            finite = finite and np.isfinite(acc)
            if b == nd:
                grad[a] = acc
            else:
                hess[a, b] = acc + (r2[a] if a == b else 0.0)
                hess[b, a] = hess[a, b]
    for s in range(2):
        for i in range(n_h):
            for c in range(2):
                in_bounds[s, i, c] = u_box[s, 0, c] - u_prev[c]
            for r in range(3):
                env_bounds[s, i, r] = x_box[s, 0, r] - m_free[i, r]
                for col in range(nd):
                    env_g[s, i, r, col] = pred[i, r, col]
        if term_g.shape[1] > 0:
            for r in range(3):
                term_bounds[s, r] = target[n_h - 1, r] + term_box[s, r] - m_free[n_h - 1, r]
                for col in range(nd):
                    term_g[s, r, col] = pred[n_h - 1, r, col]
    return finite


@numba.njit("b1(f8[:, :], f8[:], i8, f8[:, :], f8[:], f8[:], f8[:, :], f8[:], f8[:])", cache=True, nogil=True)
def free_minimizer(hess: np.ndarray, grad: np.ndarray, n_free: int, a_full: np.ndarray, lower: np.ndarray,
                   upper: np.ndarray, factor: np.ndarray, work: np.ndarray, z: np.ndarray) -> bool:
    """z = the minimizer of 0.5 z'Hz + f'z over the first n_free variables with the others at 0, if it satisfies
    every row lower <= [I; G] z <= upper (a_full = [I; G]): then it is the QP's solution (see `mpc`'s docstring).
    False when it violates a row, or H is not positive definite; work (n_free,) is scratch."""
    for i in range(n_free):
        work[i] = -grad[i]
    x = z[:n_free]
    if not cholesky_solve(hess[:n_free, :n_free], work[:n_free], n_free - 1, factor, x):
        return False
    z[n_free:] = 0.0
    for row in range(a_full.shape[0]):
        acc = 0.0
        for col in range(n_free):
            acc += a_full[row, col] * x[col]
        if not (lower[row] <= acc <= upper[row]):
            return False
    return True


@numba.njit("i8(f8[:], f8[:], f8[:, :], f8, f8[:, :])", cache=True, nogil=True)
def lateral_rollout(x_hat: np.ndarray, plan: np.ndarray, cols: np.ndarray, h: float, bars: np.ndarray) -> int:
    """The plan's Frenet errors to the centre line (`MPC._bound_lateral`): from e_0 = cols[0, :2], along the
    states x_0 = x_hat, x_1.. of plan [u_0..u_{N-1}, x_1..x_N] with the rows' curvature cols[i, 2]; bars (N, 2)
    gets e_0..e_{N-1}. 0: e_1..e_N within [cols[i, 3], cols[i, 4]]; 1: not; -1: the columns are not finite."""
    n_h = bars.shape[0]
    nd = 2 * n_h
    total = 0.0
    for i in range(n_h + 1):
        total += cols[i, 2] + cols[i, 3] + cols[i, 4]
    ey, ep = cols[0, 0], cols[0, 1]
    if not np.isfinite(ey + ep + total):
        return -1
    inside = True
    for i in range(n_h):
        if i == 0:
            vx, vy, om = x_hat[0], x_hat[1], x_hat[2]
        else:
            vx, vy, om = plan[nd + 3 * (i - 1)], plan[nd + 3 * (i - 1) + 1], plan[nd + 3 * (i - 1) + 2]
        kappa = cols[i, 2]
        bars[i, 0], bars[i, 1] = ey, ep
        sp, cp = np.sin(ep), np.cos(ep)
        ey, ep = (ey + h * (vx * sp + vy * cp),
                  ep + h * (om - kappa * (vx * cp - vy * sp) / max(1.0 - kappa * ey, 0.1)))
        inside = inside and cols[i + 1, 3] <= ey <= cols[i + 1, 4]
    return 0 if inside else 1


@numba.njit("void(f8[:, :], f8[:], f8[:])", cache=True, nogil=True)
def clip_rows(z: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    """z[i] clipped into [lo, hi] in place, as np.minimum(np.maximum(z, lo), hi) (a NaN stays NaN): the
    scheduling vectors into the model's range, in one call instead of two."""
    for i in range(z.shape[0]):
        for k in range(z.shape[1]):
            v = z[i, k]
            if v < lo[k]:
                z[i, k] = lo[k]
            elif v > hi[k]:
                z[i, k] = hi[k]
