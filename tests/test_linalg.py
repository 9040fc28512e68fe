"""The compiled Cholesky solve against numpy's solver, dense and banded, and its refusals."""
from __future__ import annotations

import numpy as np
import pytest

from testbench.linalg import cholesky_solve


@pytest.mark.parametrize("n, band", [(1, 0), (12, 11), (30, 5), (30, 29)])
def test_solves_positive_definite_systems(n, band):
    rng = np.random.default_rng(n + band)
    m = rng.standard_normal((n, n))
    a = m @ m.T + n * np.eye(n)
    a[np.abs(np.subtract.outer(np.arange(n), np.arange(n))) > band] = 0.0  # banded (still diagonally dominant)
    b = rng.standard_normal(n)
    x = np.empty(n)
    assert cholesky_solve(a, b, band, np.empty((n, n)), x)
    np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("bad", [np.diag([1.0, -1.0, 2.0]), np.diag([1.0, np.nan, 2.0]), np.zeros((3, 3))])
def test_refuses_what_is_not_positive_definite(bad):
    assert not cholesky_solve(bad, np.ones(3), 2, np.empty((3, 3)), np.empty(3))
