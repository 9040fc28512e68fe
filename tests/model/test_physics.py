"""PhysicsModel: its affine matrices reproduce its own prediction and the plant's RK4 step; batching."""
from __future__ import annotations

import numpy as np

from testbench.model.base import PredictionModel
from testbench.model.physics import PhysicsModel
from testbench.plant.barc import BarcParameters, rk4_step


def _points(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform([0.3, -0.1, -1.8, -0.24, -1.0], [2.6, 0.1, 1.8, 0.24, 4.0], (n, 5))


def test_predict_is_the_plant_rk4_step():
    m = PhysicsModel()
    assert isinstance(m, PredictionModel)
    z = _points(6)
    expected = np.stack([rk4_step(zi[:3], zi[3:], 1 / 30, BarcParameters()) for zi in z])
    np.testing.assert_allclose(m.predict(z[:, :3], z[:, 3:]), expected, rtol=0, atol=1e-14)


def test_matrices_reproduce_predict_at_zeta():
    m = PhysicsModel()
    z = _points(20, 1)
    a_mat, b_mat, c_vec = m.matrices(z)
    affine = np.einsum("nij,nj->ni", a_mat, z[:, :3]) + np.einsum("nij,nj->ni", b_mat, z[:, 3:]) + c_vec
    np.testing.assert_allclose(affine, m.predict(z[:, :3], z[:, 3:]), atol=1e-12)


def test_matrices_are_the_local_linearization():
    """Independent check: predicting a step dz away from zeta with (A, B, C) errs at second order in dz."""
    m = PhysicsModel()
    rng = np.random.default_rng(2)
    for z in _points(4, 3):
        a_mat, b_mat, c_vec = m.matrices(z)
        dz = rng.normal(size=5) * np.array([1e-2, 1e-3, 1e-2, 1e-3, 1e-2])

        errors = []
        for scale in (1.0, 0.5):
            x, u = z[:3] + scale * dz[:3], z[3:] + scale * dz[3:]
            errors.append(float(np.abs(a_mat @ x + b_mat @ u + c_vec - m.predict(x, u)).max()))
        ratio = errors[0] / errors[1]
        assert 3.5 < ratio < 4.5, ratio


def test_batched_equals_single():
    m = PhysicsModel()
    z = _points(5, 4)
    batch = m.matrices(z)
    for i, zi in enumerate(z):
        single = m.matrices(zi)
        assert [s.shape for s in single] == [(3, 3), (3, 2), (3,)]
        for s, b in zip(single, batch):
            np.testing.assert_allclose(s, b[i], rtol=1e-12, atol=1e-12)
        ja, jb = m.jacobian(zi[:3], zi[3:])
        np.testing.assert_allclose(ja, single[0])
        np.testing.assert_allclose(jb, single[1])
