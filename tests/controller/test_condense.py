"""The compiled condensing of the MPC's QP against the plain definition: predictions by superposition, the cost
by its quadratic form."""
from __future__ import annotations

import numpy as np
import pytest

from testbench.controller.condense import condense

N = 6


def stage_models(rng):
    a_m = np.eye(3) + 0.05 * rng.standard_normal((N, 3, 3))
    return a_m, 0.1 * rng.standard_normal((N, 3, 2)), 0.01 * rng.standard_normal((N, 3))


def predict(a_m, b_m, c_v, x0, u_prev, du):
    x, u, out = x0, u_prev.copy(), []
    for i in range(N):
        u = u + du[2 * i:2 * i + 2]
        x = a_m[i] @ x + b_m[i] @ u + c_v[i]
        out.append(x)
    return np.array(out)  # x_1..x_N


@pytest.mark.parametrize("terminal", [True, False])
def test_condense_is_the_qp_of_the_definition(terminal):
    rng = np.random.default_rng(3)
    a_m, b_m, c_v = stage_models(rng)
    x0, u_prev, target = rng.standard_normal(3), rng.standard_normal(2), rng.standard_normal((N, 3))
    q, r = np.array([1.0, 0.01, 2.0]), np.array([0.3, 0.7])
    p = np.array([[3.0, 0.2, 0.1], [0.2, 2.0, 0.3], [0.1, 0.3, 1.5]])
    u_box, x_box = rng.standard_normal((2, 1, 2)), rng.standard_normal((2, 1, 3))
    term_box = rng.standard_normal((2, 3)) if terminal else np.zeros((2, 0))
    nd = 2 * N
    out = dict(pred=np.zeros((N, 3, nd + 1)), weighted=np.zeros((3 * N, nd + 1)), hess=np.zeros((nd, nd)),
               grad=np.zeros(nd), m_free=np.zeros((N, 3)), in_bounds=np.zeros((2, N, 2)),
               env_g=np.zeros((2, N, 3, nd)), env_bounds=np.zeros((2, N, 3)),
               term_g=np.zeros((2, 3 if terminal else 0, nd)), term_bounds=np.zeros((2, 3 if terminal else 0)))
    ok = condense(a_m, b_m, c_v, x0, u_prev, target, np.sqrt(2 * q), np.sqrt(2) * np.linalg.cholesky(p).T,
                  np.tile(2 * r, N), out["pred"], out["weighted"], out["hess"], out["grad"], out["m_free"], u_box,
                  out["in_bounds"], x_box, out["env_g"], out["env_bounds"], term_box, out["term_g"],
                  out["term_bounds"])
    assert ok
    m = predict(a_m, b_m, c_v, x0, u_prev, np.zeros(nd))
    big_m = np.stack([predict(a_m, b_m, c_v, x0, u_prev, e) - m for e in np.eye(nd)], axis=2)  # (N, 3, nd)
    np.testing.assert_allclose(out["m_free"], m, atol=1e-12)
    np.testing.assert_allclose(out["pred"][:, :, :nd], big_m, atol=1e-12)
    # 0.5 du'H du + f'du + const = sum_{i<N} |x_i - t_i|^2_Q + |x_N - t_N|^2_P + |du|^2_R
    weights = [np.diag(q)] * (N - 1) + [p]
    hess = sum(2 * big_m[i].T @ weights[i] @ big_m[i] for i in range(N)) + np.diag(np.tile(2 * r, N))
    grad = sum(2 * big_m[i].T @ weights[i] @ (m[i] - target[i]) for i in range(N))
    np.testing.assert_allclose(out["hess"], hess, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out["grad"], grad, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out["in_bounds"], np.broadcast_to(u_box - u_prev, (2, N, 2)))
    np.testing.assert_allclose(out["env_g"], np.broadcast_to(big_m, (2, N, 3, nd)))
    np.testing.assert_allclose(out["env_bounds"], x_box - m)
    if terminal:
        np.testing.assert_allclose(out["term_g"], np.broadcast_to(big_m[-1], (2, 3, nd)))
        np.testing.assert_allclose(out["term_bounds"], target[-1] + term_box - m[-1])


def test_a_non_finite_stage_is_reported():
    rng = np.random.default_rng(4)
    a_m, b_m, c_v = stage_models(rng)
    c_v[2, 1] = np.nan
    nd = 2 * N
    assert not condense(a_m, b_m, c_v, np.zeros(3), np.zeros(2), np.zeros((N, 3)), np.ones(3), np.eye(3),
                        np.ones(nd), np.zeros((N, 3, nd + 1)), np.zeros((3 * N, nd + 1)), np.zeros((nd, nd)),
                        np.zeros(nd), np.zeros((N, 3)), np.zeros((2, 1, 2)), np.zeros((2, N, 2)),
                        np.zeros((2, 1, 3)), np.zeros((2, N, 3, nd)), np.zeros((2, N, 3)), np.zeros((2, 0)),
                        np.zeros((2, 0, nd)), np.zeros((2, 0)))
