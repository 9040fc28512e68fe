"""The compiled normal equations of the MHE window against the least-squares definition L' D L X = L' D d."""
from __future__ import annotations

import numpy as np
import pytest

from testbench.estimator.window import inside, normal_equations, slide_weight


@pytest.mark.parametrize("n", [1, 2, 10])
def test_normal_equations_are_the_least_squares_ones(n):
    rng = np.random.default_rng(n)
    a = np.eye(3) + 0.1 * rng.standard_normal((10, 3, 3))
    c, prior, q = rng.standard_normal((10, 3)), rng.standard_normal(3), np.array([0.5, 2.0, 0.25])
    w0 = np.array([[2.0, 0.3, 0.1], [0.3, 1.0, 0.2], [0.1, 0.2, 3.0]])
    rw = rng.uniform(0, 2, (n, 2))
    rw[0] = 0.0  # a rejected sample
    y = rng.standard_normal((n, 2))
    rows, weights, data = [], [], []  # residual rows of L X - d with their weights (W as a full block)
    m = 3 * n

    def unit(i, k):
        e = np.zeros(m)
        e[3 * i + k] = 1.0
        return e
    block0 = np.zeros((3, m))
    block0[:, :3] = np.eye(3)
    for i in range(n - 1):
        for k in range(3):
            row = unit(i + 1, k)
            row[3 * i:3 * i + 3] -= a[i, k]
            rows.append(row), weights.append(q[k]), data.append(c[i, k])
    for i in range(n):
        for j, k in enumerate((0, 2)):
            rows.append(unit(i, k)), weights.append(rw[i, j]), data.append(y[i, j])
    big_l, d = np.array(rows).reshape(-1, m), np.array(data)
    hess = block0.T @ w0 @ block0 + big_l.T @ np.diag(weights) @ big_l
    rhs = block0.T @ w0 @ prior + big_l.T @ (np.array(weights) * d)
    got_h, got_r = np.full((m, m), np.nan), np.full(m, np.nan)
    assert normal_equations(w0, prior, a, c, q, rw, rw * y, got_h, got_r)
    np.testing.assert_allclose(got_h, hess, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(got_r, rhs, rtol=1e-13, atol=1e-13)


def test_a_non_finite_transition_is_reported():
    a = np.tile(np.eye(3), (3, 1, 1))
    a[1, 0, 2] = np.inf
    assert not normal_equations(np.eye(3), np.zeros(3), a, np.zeros((3, 3)), np.ones(3), np.ones((3, 2)),
                                np.zeros((3, 2)), np.zeros((9, 9)), np.zeros(9))


@pytest.mark.parametrize("accepted", [True, False])
def test_slide_weight_is_one_ekf_step_of_the_covariance(accepted):
    rng = np.random.default_rng(7)
    m = rng.standard_normal((3, 3))
    w0, a0 = m @ m.T + np.eye(3), np.eye(3) + 0.1 * rng.standard_normal((3, 3))
    qn, rw0 = np.diag([1e-4, 4e-4, 9e-4]), np.array([2.0, 5.0]) if accepted else np.zeros(2)
    h = np.eye(3)[[0, 2]]
    p = a0 @ np.linalg.inv(w0 + h.T @ np.diag(rw0) @ h) @ a0.T + qn
    out = np.full((3, 3), np.nan)
    slide_weight(w0, rw0, a0, qn, out)
    np.testing.assert_allclose(out, np.linalg.inv(p), rtol=1e-10)
    np.testing.assert_array_equal(out, out.T)
    slide_weight(w0.copy(), rw0, a0, qn, w0)  # in place, as the MHE calls it
    np.testing.assert_allclose(w0, out, rtol=1e-14)


def test_inside_is_the_box_test_of_numpy() -> None:
    rng = np.random.default_rng(3)
    lo, hi = -np.ones(30), np.ones(30)
    for _ in range(200):
        x = rng.uniform(-1.05, 1.05, 30) * (rng.random(30) < 0.98)
        assert inside(x, lo, hi) == bool(((x >= lo) & (x <= hi)).all())
    on_bounds = np.where(np.arange(30) % 2 == 0, lo, hi)
    assert inside(on_bounds, lo, hi)  # the bounds themselves are inside
    for bad in (np.nan, np.inf, -np.inf):
        x = np.zeros(30)
        x[7] = bad
        assert not inside(x, lo, hi)  # a non-finite entry never is
