"""Compiled inner loop of the TS model: its blended matrices, which the MPC and the MHE instantiate every step.

In numpy (`TSModel.weights` and an einsum: a dozen small array calls) a blend of 3 sub-systems x 32 rules
costs several times what this loop does (docs/performance.md), most of it the memberships' logarithms and
exponentials. numba compiles it on first use and caches the machine code on disk (next to this file, or under
NUMBA_CACHE_DIR when that is not writable), so only the first run on a machine pays the compilation.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from testbench.kernelcache import note_compiling

note_compiling(__file__)  # before numba compiles (or loads) this module's kernels

TINY = 1e-150
"""Added to |u| before its log, as `testbench.model.anfis.log_bell_u` does (the same memberships)."""


@numba.njit("void(f8[:, :], i8[:], f8[:, :], f8[:, :], f8[:, :], i8[:, :], f8[:, :, :], f8[:, :, :])",
            cache=True, nogil=True)
def ts_blend(z: np.ndarray, mf_input: np.ndarray, inv_a: np.ndarray, c_over_a: np.ndarray, b: np.ndarray,
             rule_mfs: np.ndarray, theta: np.ndarray, out: np.ndarray) -> None:
    """out[i, j] = sum_r mu_jr(z_i) theta[j, r] for scheduling points z (N, 5), written into out (N, J, P).

    The memberships are the generalized bells of `log_bell_u`, eta = 1 / (1 + exp(b log u^2)) at
    u = z * inv_a - c_over_a; each input's memberships are normalized by their sum (MF k belongs to input
    mf_input[k]), and rule r's weight is the product of the normalized memberships of its MFs rule_mfs[r] (one
    per input), factors <= 1 that cannot overflow. Where every MF of an input is 0 in floating point (|u|^2b
    beyond 1e300: far outside the data), that input is normalized in the log domain, by log-sum-exp, as
    `testbench.model.anfis.Grid.weights` does everywhere: the weights stay finite for any finite zeta."""
    n_pts, n_out, n_mf = z.shape[0], inv_a.shape[0], inv_a.shape[1]
    n_rules, n_par, n_groups = theta.shape[1], theta.shape[2], z.shape[1]
    x = np.empty(n_mf)  # b log u^2
    eta = np.empty(n_mf)  # the normalized memberships
    total = np.empty(n_groups)
    for i in range(n_pts):
        for j in range(n_out):
            total[:] = 0.0
            for k in range(n_mf):
                u = z[i, mf_input[k]] * inv_a[j, k] - c_over_a[j, k]
                x[k] = b[j, k] * (2.0 * math.log(abs(u) + TINY))
                eta[k] = 1.0 / (1.0 + math.exp(x[k]))  # 0 beyond |u|^2b = 1e308
                total[mf_input[k]] += eta[k]
            for g in range(n_groups):
                if not total[g] > 1e-300:  # every MF of input g that far out: normalize in the log domain
                    lse = -math.inf
                    for k in range(n_mf):
                        if mf_input[k] == g:
                            value = -(max(x[k], 0.0) + math.log1p(math.exp(-abs(x[k]))))
                            low, high = min(lse, value), max(lse, value)
                            lse = high if low == -math.inf else high + math.log1p(math.exp(low - high))
                            x[k] = value
                    for k in range(n_mf):
                        if mf_input[k] == g:
                            eta[k] = math.exp(x[k] - lse)
                    total[g] = 1.0
            for k in range(n_mf):
                eta[k] /= total[mf_input[k]]
            for p in range(n_par):
                out[i, j, p] = 0.0
            for r in range(n_rules):
                w = 1.0
                for v in range(rule_mfs.shape[1]):
                    w *= eta[rule_mfs[r, v]]
                for p in range(n_par):
                    out[i, j, p] += w * theta[j, r, p]
