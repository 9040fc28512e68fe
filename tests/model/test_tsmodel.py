"""TSModel: exact export of the ANFIS models, blended matrices, weights, analytic Jacobian, file round trip."""
from __future__ import annotations

import json

import numpy as np
import pytest

from testbench.errors import InputError
from testbench.model.base import PredictionModel
from testbench.model.tsmodel import FORMAT, TSModel
from testbench.resources import shipped_model_path


@pytest.mark.parametrize("change", [True, False])
def test_export_reproduces_the_anfis_models(change, make_anfis, make_points):
    rng = np.random.default_rng(11)
    subs = [make_anfis(rng) for _ in range(3)]
    model = TSModel.from_anfis(subs, change=change)
    z = make_points(rng, 500, widen=0.3)  # inside and outside the data range
    direct = np.stack([s.predict(z) for s in subs], axis=1) + (z[:, :3] if change else 0.0)
    np.testing.assert_allclose(model.predict(z[:, :3], z[:, 3:]), direct, rtol=0, atol=1e-10)
    for j, s in enumerate(subs):  # per-sub-system weights are the ANFIS rule weights
        np.testing.assert_allclose(model.weights(z)[:, j, :], s.weights(z), atol=1e-12)


def test_is_a_prediction_model(synthetic_model):
    assert isinstance(synthetic_model, PredictionModel)
    assert synthetic_model.step == pytest.approx(1 / 30)
    r = synthetic_model.rules
    assert r == 32
    assert synthetic_model.A_vertices.shape == (3, r, 3)
    assert synthetic_model.B_vertices.shape == (3, r, 2)
    assert synthetic_model.C_vertices.shape == (3, r)
    assert synthetic_model.bounds.shape == (5, 2)


def test_matrices_reproduce_predict_and_blend_each_row_with_its_own_weights(synthetic_model, make_points):
    m = synthetic_model
    z = make_points(np.random.default_rng(1), 50)
    a_mat, b_mat, c_vec = m.matrices(z)
    affine = np.einsum("nij,nj->ni", a_mat, z[:, :3]) + np.einsum("nij,nj->ni", b_mat, z[:, 3:]) + c_vec
    np.testing.assert_allclose(affine, m.predict(z[:, :3], z[:, 3:]), atol=1e-12)
    mu = m.weights(z)
    np.testing.assert_allclose(a_mat, np.einsum("njr,jrk->njk", mu, m.A_vertices), atol=1e-13)
    np.testing.assert_allclose(b_mat, np.einsum("njr,jrk->njk", mu, m.B_vertices), atol=1e-13)
    np.testing.assert_allclose(c_vec, np.einsum("njr,jr->nj", mu, m.C_vertices), atol=1e-13)


def test_batched_equals_single(synthetic_model, make_points):
    m = synthetic_model
    z = make_points(np.random.default_rng(2), 7)
    batch = m.matrices(z)
    jac = m.jacobian(z[:, :3], z[:, 3:])
    for i, zi in enumerate(z):
        single = m.matrices(zi)
        assert [s.shape for s in single] == [(3, 3), (3, 2), (3,)]
        for s, b in zip(single, batch):
            np.testing.assert_allclose(s, b[i], rtol=0, atol=1e-15)
        np.testing.assert_allclose(m.weights(zi), m.weights(z)[i], atol=1e-15)
        assert m.predict(zi[:3], zi[3:]).shape == (3,)
        np.testing.assert_allclose(m.predict(zi[:3], zi[3:]), m.predict(z[:, :3], z[:, 3:])[i], atol=1e-15)
        ja, jb = m.jacobian(zi[:3], zi[3:])
        np.testing.assert_allclose(ja, jac[0][i], atol=1e-14)
        np.testing.assert_allclose(jb, jac[1][i], atol=1e-14)


def test_weights_are_a_partition_of_unity(synthetic_model, make_points):
    mu = synthetic_model.weights(make_points(np.random.default_rng(3), 200, widen=1.0))
    assert mu.shape == (200, 3, 32)
    assert np.all(mu >= 0)
    np.testing.assert_allclose(mu.sum(axis=-1), 1.0, atol=1e-13)


def test_jacobian_matches_finite_differences(synthetic_model, make_points):
    m = synthetic_model
    h = 1e-6
    for z in make_points(np.random.default_rng(4), 5):
        x, u = z[:3], z[3:]
        ja, jb = m.jacobian(x, u)
        fd_x = np.stack([(m.predict(x + h * e, u) - m.predict(x - h * e, u)) / (2 * h) for e in np.eye(3)], axis=1)
        fd_u = np.stack([(m.predict(x, u + h * e) - m.predict(x, u - h * e)) / (2 * h) for e in np.eye(2)], axis=1)
        np.testing.assert_allclose(ja, fd_x, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(jb, fd_u, rtol=1e-6, atol=1e-7)
        a_mat = m.matrices(z)[0]
        assert np.abs(ja - a_mat).max() > 1e-6  # the weights' own dependence on zeta is included


def test_far_outside_and_narrow_mfs_stay_finite(make_anfis):
    subs = [make_anfis(np.random.default_rng(5)) for _ in range(3)]
    subs[0].a[:] = 1e-9  # extremely narrow MFs
    subs[1].b[:] = 8.0
    model = TSModel.from_anfis(subs, change=True)
    z = np.array([[1e6, -1e6, 1e9, -1e12, 1e100], [0.0, 0.0, 0.0, 0.0, 0.0], [-1e100, 1e100, 0, 1, -1]])
    for out in (model.weights(z), *model.matrices(z), model.jacobian(z[:, :3], z[:, 3:])[0]):
        assert np.all(np.isfinite(out))
    np.testing.assert_allclose(model.weights(z).sum(axis=-1), 1.0, atol=1e-13)


def test_save_load_round_trip_is_exact(tmp_path, synthetic_model, make_points):
    m = synthetic_model
    m.terminal = {"P": [[1.0, 0.5], [0.5, 2.0]], "note": "kept as is", "nested": {"alpha": 0.125}}
    path = m.save(tmp_path / "sub" / "model.json")
    assert [p.name for p in path.parent.iterdir()] == ["model.json"]  # no temporary file left behind
    doc = json.loads(path.read_text())
    assert doc["format"] == FORMAT and doc["terminal"] == m.terminal
    assert doc["provenance"]["source"] == "synthetic" and "scaling" in doc["provenance"]
    back = TSModel.load(path)
    for name in ("mf_a", "mf_b", "mf_c", "A_vertices", "B_vertices", "C_vertices", "bounds"):
        np.testing.assert_array_equal(getattr(back, name), getattr(m, name))
    assert back.counts == m.counts and back.step == m.step
    assert back.terminal == m.terminal and back.provenance == m.provenance
    z = make_points(np.random.default_rng(6), 20)
    np.testing.assert_array_equal(back.predict(z[:, :3], z[:, 3:]), m.predict(z[:, :3], z[:, 3:]))
    m.terminal = None
    assert "terminal" not in m.to_dict()


def test_bad_model_files_are_input_errors(tmp_path, synthetic_model):
    with pytest.raises(InputError, match="cannot read"):
        TSModel.load(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "testbench.tsmodel/1",\n "step": }')
    with pytest.raises(InputError) as err:
        TSModel.load(bad)
    assert err.value.line == 2
    doc = synthetic_model.to_dict()
    bad.write_text(json.dumps({**doc, "format": "other/2"}))
    with pytest.raises(InputError, match="format"):
        TSModel.load(bad)
    doc["subsystems"][1]["A"] = doc["subsystems"][1]["A"][:-1]
    bad.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="A_vertices"):
        TSModel.load(bad)


def test_default_model_path_is_the_shipped_file():
    assert shipped_model_path().parts[-2:] == ("models", "barc_ts.json")


def test_linearize_is_the_first_order_expansion_of_predict(synthetic_model, make_points):
    z = make_points(np.random.default_rng(5), 6)
    a_m, b_m, c_v = synthetic_model.linearize(z)
    x, u = z[:, :3], z[:, 3:]
    # exact at the expansion point, with the Jacobian as its slopes
    np.testing.assert_allclose(np.einsum("nij,nj->ni", a_m, x) + np.einsum("nij,nj->ni", b_m, u) + c_v,
                               synthetic_model.predict(x, u), atol=1e-12)
    ja, jb = synthetic_model.jacobian(x, u)
    np.testing.assert_array_equal(a_m, ja)
    np.testing.assert_array_equal(b_m, jb)
    single = synthetic_model.linearize(z[2])
    for got, batch in zip(single, (a_m, b_m, c_v)):
        np.testing.assert_allclose(got, batch[2], atol=1e-14)
