"""The compiled condensing of the MPC's QP against the plain definition: predictions by superposition, the cost
by its quadratic form."""
from __future__ import annotations

import numpy as np
import pytest

from testbench.controller.condense import CondenseData, clip_rows, condense, free_minimizer, lateral_rollout

N = 6


def test_the_named_data_follow_the_kernels_parameters():
    """`CondenseData` is unpacked into `condense` after the stage models, estimate and input: its fields are the
    kernel's parameters in their order."""
    import inspect

    params = list(inspect.signature(condense.py_func).parameters)
    assert params[:5] == ["a_m", "b_m", "c_v", "x_hat", "u_prev"]
    assert list(CondenseData._fields) == params[5:]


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
    data = CondenseData(target=target, sqrt_q=np.sqrt(2 * q), chol_p=np.sqrt(2) * np.linalg.cholesky(p).T,
                        r2=np.tile(2 * r, N), u_box=u_box, x_box=x_box, term_box=term_box, **out)
    ok = condense(a_m, b_m, c_v, x0, u_prev, *data)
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


def test_free_minimizer_is_the_unconstrained_solution_when_every_row_holds():
    rng = np.random.default_rng(5)
    n, n_free = 8, 6
    m = rng.standard_normal((n, n))
    hess, grad = m @ m.T + n * np.eye(n), rng.standard_normal(n)
    a_full = np.vstack([np.eye(n), rng.standard_normal((4, n))])  # [I; G]
    x = np.linalg.solve(hess[:n_free, :n_free], -grad[:n_free])
    rows = a_full[:, :n_free] @ x
    work, factor, z = np.empty(n_free), np.empty((n_free, n_free)), np.full(n, np.nan)
    assert free_minimizer(hess, grad, n_free, a_full, rows - 1e-9, rows + 1e-9, factor, work, z)
    np.testing.assert_allclose(z, np.r_[x, np.zeros(n - n_free)], rtol=1e-10, atol=1e-12)
    for row in (2, n + 3):  # a bound of the box, a row of G
        upper = rows + 1e-9
        upper[row] = rows[row] - 1e-6
        assert not free_minimizer(hess, grad, n_free, a_full, rows - 1e-9, upper, factor, work, z)
    indefinite = hess.copy()
    indefinite[1, 1] = -1.0
    assert not free_minimizer(indefinite, grad, n_free, a_full, rows - 1.0, rows + 1.0, factor, work, z)


def plain_rollout(x_hat, plan, cols, h):
    """The Frenet errors along the plan, written out (the MPC's earlier Python loop)."""
    n_h = len(cols) - 1
    states = [x_hat, *plan[2 * n_h:2 * n_h + 3 * (n_h - 1)].reshape(n_h - 1, 3)]
    ey, ep, bars, inside = cols[0, 0], cols[0, 1], [], True
    for i in range(n_h):
        vx, vy, om = states[i]
        kappa = cols[i, 2]
        bars.append((ey, ep))
        ey, ep = (ey + h * (vx * np.sin(ep) + vy * np.cos(ep)),
                  ep + h * (om - kappa * (vx * np.cos(ep) - vy * np.sin(ep)) / max(1.0 - kappa * ey, 0.1)))
        inside = inside and cols[i + 1, 3] <= ey <= cols[i + 1, 4]
    return np.array(bars), inside


@pytest.mark.parametrize("half_width", [0.5, 0.02])
def test_lateral_rollout_is_the_frenet_recursion(half_width):
    rng = np.random.default_rng(6)
    x_hat = np.array([1.5, 0.05, 0.8])
    plan = np.r_[rng.standard_normal(2 * N), np.tile(x_hat, N) + 0.1 * rng.standard_normal(3 * N)]
    cols = np.column_stack([np.r_[0.01, np.zeros(N)], np.r_[0.05, np.zeros(N)], rng.uniform(0, 1.5, N + 1),
                            np.full(N + 1, -half_width), np.full(N + 1, half_width)])
    bars = np.full((N, 2), np.nan)
    flag = lateral_rollout(x_hat, plan, cols, 1 / 30, bars)
    want, inside = plain_rollout(x_hat, plan, cols, 1 / 30)
    np.testing.assert_allclose(bars, want, rtol=1e-13, atol=1e-15)
    assert flag == (0 if inside else 1)
    assert inside == (half_width == 0.5)
    cols[3, 4] = np.inf
    assert lateral_rollout(x_hat, plan, cols, 1 / 30, bars) == -1


def test_clip_rows_is_numpys_clip() -> None:
    rng = np.random.default_rng(5)
    lo, hi = np.array([0.1, -0.12, -1.96, -0.35, -1.0]), np.array([2.7, 0.12, 1.96, 0.35, 1.0])
    z = rng.uniform(-3.0, 3.0, (6, 5))
    z[2, 1] = np.nan
    expected = np.minimum(np.maximum(z, lo), hi)
    clip_rows(z, lo, hi)
    np.testing.assert_array_equal(z, expected)  # NaN where numpy keeps it, the same numbers elsewhere
    assert np.isnan(z[2, 1])
