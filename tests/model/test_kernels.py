"""The compiled TS blend against the model's own log-domain weights (numpy), near and far from the data."""
from __future__ import annotations

import numpy as np
import pytest


@pytest.mark.parametrize("scale", [0.3, 5.0, 1e3, 1e100, 1e300])
def test_blend_matches_the_log_domain_weights(shipped_model, scale):
    rng = np.random.default_rng(7)
    z = shipped_model.bounds.mean(axis=1) + scale * rng.standard_normal((400, 5))
    a_m, b_m, c_v = shipped_model.matrices(z)
    expected = np.einsum("njr,jrp->njp", shipped_model.weights(z), shipped_model._theta)
    got = np.concatenate([a_m, b_m, c_v[..., None]], axis=2)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())


def test_one_point_and_a_batch_agree(shipped_model):
    z = np.array([[1.2, 0.02, 0.5, 0.1, 0.4], [0.4, -0.01, -0.3, -0.2, -0.5]])
    batch = shipped_model.matrices(z)
    for i in range(2):
        for whole, single in zip(batch, shipped_model.matrices(z[i])):
            np.testing.assert_array_equal(whole[i], single)


def test_weights_are_a_partition_of_unity_where_every_mf_underflows(shipped_model):
    """Far beyond |u|^2b = 1e308 each input falls back to log-sum-exp: the blend is the edge rule's row."""
    z = np.full((1, 5), 1e305)
    a_m, b_m, c_v = shipped_model.matrices(z)
    mu = shipped_model.weights(z)[0]
    np.testing.assert_allclose(mu.sum(axis=1), 1.0)
    np.testing.assert_allclose(c_v[0], (mu * shipped_model.C_vertices).sum(axis=1), rtol=1e-12)
