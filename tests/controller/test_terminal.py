"""Terminal ingredients: LMI invariance and input limits over the vertices, DARE fallback against scipy, storage."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.linalg

from testbench.controller.mpc import MPC, MPCSettings
from testbench.controller.terminal import (
    DEFAULT_INPUT_DEVIATION,
    TerminalIngredients,
    dare_terminal,
    design_terminal,
    design_terminals,
    stored_terminal,
)
from testbench.model.lmi import sampled_models
from testbench.envelope import U_MAX, U_MIN, X_MAX, X_MIN
from testbench.model.linearize import steady_states
from testbench.model.physics import PhysicsModel
from testbench.model.tsmodel import TSModel

Q = np.diag([0.26, 6.5e-7, 0.39])
R = np.diag([0.245, 0.105])
OPERATING_POINT = np.array([1.4, 0.0, 0.0, 0.0, 0.981])


@pytest.fixture(scope="module")
def physics() -> PhysicsModel:
    return PhysicsModel()


@pytest.fixture(scope="module")
def vertices(physics):
    return sampled_models(physics, n_vx=5, n_delta=5)


@pytest.fixture(scope="module")
def lmi(vertices) -> TerminalIngredients:
    return design_terminal(vertices, Q, R)


def _boundary_points(t: TerminalIngredients, n: int, seed: int = 0) -> np.ndarray:
    """n points e with e' P e = level, spread over all directions."""
    w = np.random.default_rng(seed).standard_normal((n, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    chol = np.linalg.cholesky(t.P)  # P = L L'  ->  e = L'^-1 w sqrt(level)
    return np.linalg.solve(chol.T, w.T).T * math.sqrt(t.level)


def test_steady_states_are_fixed_points_of_the_model(physics):
    zeta = steady_states(physics, [0.5, 1.4, 2.5], [0.0, 0.1, -0.05])
    assert np.allclose(zeta[:, 0], [0.5, 1.4, 2.5]) and np.allclose(zeta[:, 3], [0.0, 0.1, -0.05])
    assert np.allclose(physics.predict(zeta[:, :3], zeta[:, 3:]), zeta[:, :3], atol=1e-9)
    assert zeta[1, 2] > 0.3  # steering left turns left
    assert zeta[0, 4] == pytest.approx(physics.params.mu * physics.params.g, rel=1e-6)  # straight: a = mu g


def test_vertices_are_steady_states_inside_the_envelope(physics, vertices):
    a_v, b_v = vertices
    assert a_v.shape[1:] == (3, 3) and b_v.shape[1:] == (3, 2) and len(a_v) >= 10
    # the grid (10 % in from the envelope's edges) holds the physics linearization at the slowest straight point
    vx_low = X_MIN[0] + 0.1 * (X_MAX[0] - X_MIN[0])
    a_ref, b_ref, _ = physics.matrices(steady_states(physics, vx_low, 0.0)[0])
    assert np.min(np.abs(a_v - a_ref).max(axis=(1, 2)) + np.abs(b_v - b_ref).max(axis=(1, 2))) < 1e-9


def test_lmi_lyapunov_decrease_and_cost_bound_at_every_vertex(vertices, lmi):
    a_v, b_v = vertices
    acl = a_v + b_v @ lmi.K
    decrease = np.swapaxes(acl, 1, 2) @ lmi.P @ acl - lmi.P
    scale = np.linalg.eigvalsh(lmi.P)[-1]
    assert np.linalg.eigvalsh(decrease)[:, -1].max() / scale < -1e-3  # strictly invariant, with margin
    cost_residual = decrease + Q + lmi.K.T @ R @ lmi.K
    assert np.linalg.eigvalsh(cost_residual)[:, -1].max() / scale < 1e-6  # P bounds the infinite-horizon cost
    assert lmi.method == "lmi" and lmi.info["vertices"] == len(a_v)


def test_ellipsoid_is_invariant_under_arbitrary_switching_and_blending(vertices, lmi):
    a_v, b_v = vertices
    rng = np.random.default_rng(1)
    e = _boundary_points(lmi, 200, seed=2)
    value = np.einsum("ni,ij,nj->n", e, lmi.P, e)
    for _ in range(30):  # each trajectory sees a random convex blend of two random vertices at every step
        i, j = rng.integers(len(a_v), size=(2, len(e)))
        lam = rng.uniform(size=(len(e), 1, 1))
        acl = lam * (a_v[i] + b_v[i] @ lmi.K) + (1 - lam) * (a_v[j] + b_v[j] @ lmi.K)
        e = np.einsum("nij,nj->ni", acl, e)
        new = np.einsum("ni,ij,nj->n", e, lmi.P, e)
        assert np.all(new <= value * (1 + 1e-9)) and np.all(new <= lmi.level * (1 + 1e-9))
        value = new


def test_input_limits_hold_inside_the_ellipsoid_and_bind(lmi):
    du = _boundary_points(lmi, 20000, seed=3) @ lmi.K.T
    bound = np.minimum(-np.asarray(lmi.info["u_min"]), np.asarray(lmi.info["u_max"]))
    assert np.allclose(bound, DEFAULT_INPUT_DEVIATION)
    assert np.all(np.abs(du) <= bound * (1 + 1e-9))
    # the level is the largest such set: the binding input reaches its limit (exact support function)
    support = np.sqrt(lmi.level * np.einsum("ji,ik,jk->j", lmi.K, np.linalg.inv(lmi.P), lmi.K))
    assert np.max(support / bound) == pytest.approx(1.0, rel=1e-9)
    assert np.max(np.abs(du) / bound) > 0.97


def test_box_is_inside_the_ellipsoid_and_touches_it(lmi):
    h = lmi.box()
    corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * 3, indexing="ij")).reshape(3, -1).T * h
    values = np.einsum("ni,ij,nj->n", corners, lmi.P, corners)
    assert np.all(values <= lmi.level * (1 + 1e-12))
    assert values.max() == pytest.approx(lmi.level, rel=1e-12)


def test_dare_fallback_matches_scipy(physics):
    a_m, b_m, _ = physics.matrices(OPERATING_POINT)
    u_op = OPERATING_POINT[3:]
    t = dare_terminal(a_m, b_m, Q, R, u_min=U_MIN - u_op, u_max=U_MAX - u_op)
    p_ref = scipy.linalg.solve_discrete_are(a_m, b_m, Q, R)
    assert np.allclose(t.P, p_ref, rtol=1e-10, atol=1e-12)
    # independent checks: the Riccati equation itself, the LQR gain, a stable closed loop
    gain = np.linalg.solve(R + b_m.T @ p_ref @ b_m, b_m.T @ p_ref @ a_m)
    riccati = a_m.T @ p_ref @ a_m - p_ref - a_m.T @ p_ref @ b_m @ gain + Q
    assert np.abs(riccati).max() < 1e-9 * np.abs(p_ref).max()
    assert np.allclose(t.K, -gain)
    assert np.abs(np.linalg.eigvals(a_m + b_m @ t.K)).max() < 1.0
    bound = np.minimum(u_op - U_MIN, U_MAX - u_op)
    support = np.sqrt(t.level * np.einsum("ji,ik,jk->j", t.K, np.linalg.inv(t.P), t.K))
    assert np.all(support <= bound * (1 + 1e-12)) and np.max(support / bound) == pytest.approx(1.0)
    assert t.method == "dare"
    unlimited = dare_terminal(a_m, b_m, np.diag(Q), np.diag(R))
    assert math.isinf(unlimited.level) and np.all(np.isinf(unlimited.box()))
    assert np.allclose(unlimited.P, p_ref, rtol=1e-10, atol=1e-12)


def test_round_trip_through_json(lmi):
    back = TerminalIngredients.from_dict(json.loads(json.dumps(lmi.to_dict(), allow_nan=False)))
    assert np.array_equal(back.P, lmi.P) and np.array_equal(back.K, lmi.K)
    assert back.level == lmi.level and back.method == lmi.method and back.info == lmi.info
    no_set = TerminalIngredients(P=lmi.P, K=lmi.K, level=math.inf, method="dare")
    doc = json.loads(json.dumps(no_set.to_dict(), allow_nan=False))
    assert doc["level"] is None and math.isinf(TerminalIngredients.from_dict(doc).level)


@pytest.mark.parametrize("change", [{"P": np.diag([1.0, -1.0, 1.0]).tolist()}, {"K": [[0.0, 0.0, 0.0]]},
                                    {"level": -1.0}, {"method": "magic"}, {"P": None}])
def test_from_dict_rejects_malformed_documents(lmi, change):
    doc = {**lmi.to_dict(), **change}
    with pytest.raises(ValueError):
        TerminalIngredients.from_dict(doc)


def test_from_dict_rejects_missing_keys(lmi):
    with pytest.raises(ValueError):
        TerminalIngredients.from_dict({k: v for k, v in lmi.to_dict().items() if k != "K"})


def test_infeasible_lmis_raise():
    unstable = (2.0 * np.eye(3), np.zeros((3, 2)))  # nothing can stabilize it
    with pytest.raises(RuntimeError, match="LMIs not solved"):
        design_terminal([unstable, unstable], Q, R)


def _affine_ts_model(physics: PhysicsModel) -> TSModel:
    """A TS model whose 32 rules all equal the physics model's affine model at the straight operating point."""
    a_m, b_m, c_v = physics.matrices(OPERATING_POINT)
    lo, hi = np.r_[X_MIN, U_MIN], np.r_[X_MAX, U_MAX]
    rules = 32
    return TSModel(counts=(2,) * 5, mf_a=np.tile(np.repeat((hi - lo) / 2, 2), (3, 1)), mf_b=np.full((3, 10), 2.0),
                   mf_c=np.tile(np.ravel(np.column_stack([lo, hi])), (3, 1)),
                   A_vertices=np.repeat(a_m[:, None, :], rules, axis=1),
                   B_vertices=np.repeat(b_m[:, None, :], rules, axis=1),
                   C_vertices=np.repeat(c_v[:, None], rules, axis=1), bounds=np.column_stack([lo, hi]))


def test_stored_designs_are_the_ones_the_mpc_uses(tmp_path, physics):
    model = _affine_ts_model(physics)
    designs, missing = design_terminals(model, Q, R, grid=(3, 3))
    assert missing == {} and set(designs["blend"]) == {"sampled", "vertices"} and set(designs["taylor"]) == {"sampled"}
    model.terminal = designs
    path = tmp_path / "ts.json"
    model.save(path)
    loaded = TSModel.load(path)
    assert loaded.terminal == json.loads(json.dumps(designs))
    for settings in (MPCSettings(), MPCSettings(terminal="vertices"), MPCSettings(linearization="taylor")):
        mpc = MPC(loaded, settings)
        stored = stored_terminal(loaded, settings.linearization, settings.terminal)
        assert mpc.terminal_method == settings.terminal and np.array_equal(mpc.terminal.P, stored.P)
        assert stored.info["linearization"] == settings.linearization and stored.info["source"] == settings.terminal
    # one LTI model (all 32 rules and every steady state share it): each LMI optimum is that model's Riccati
    # solution (vy raised to the floor P >= p_min I)
    a_m, b_m, _ = physics.matrices(OPERATING_POINT)
    p_ref = scipy.linalg.solve_discrete_are(a_m, b_m, Q, R)
    keep = np.ix_([0, 2], [0, 2])
    for t in (stored_terminal(loaded, "blend", "vertices"), stored_terminal(loaded, "blend", "sampled")):
        assert np.allclose(t.P[keep], p_ref[keep], rtol=1e-4, atol=1e-6)
        assert t.P[1, 1] >= max(p_ref[1, 1], t.info["p_min"]) * (1 - 1e-6)


def test_an_infeasible_design_is_left_out_with_its_reason(physics):
    model = _affine_ts_model(physics)
    model.A_vertices = model.A_vertices.copy()
    model.A_vertices[:, 0] = 2.0 * np.eye(3)  # rule 0: unstable in every state, and B cannot stabilize vy
    model.B_vertices = model.B_vertices.copy()
    model.B_vertices[:, 0] = 0.0
    designs, missing = design_terminals(model, Q, R, grid=(3, 3))
    assert "vertices" not in designs["blend"] and "LMIs not solved" in missing["blend/vertices"]
    assert "sampled" in designs["blend"]  # the model's steady states never reach that corner
    assert "vertices" not in design_terminals(model, Q, R, vertices=False, grid=(3, 3))[0]["blend"]


def test_a_solution_short_of_the_cost_bound_by_round_off_is_scaled_up(vertices, lmi):
    """The design's polish step: P scaled by the smallest c >= 1 with c (A'PA - P) + Q + K'RK <= 0."""
    a_v, b_v = vertices
    closed = a_v + b_v @ lmi.K
    shrunk = 0.9 * lmi.P  # still a strict decrease, but no longer a cost bound
    decrease = np.swapaxes(closed, 1, 2) @ shrunk @ closed - shrunk
    stage = Q + lmi.K.T @ R @ lmi.K
    assert max(np.linalg.eigvalsh(d + stage)[-1] for d in decrease) > 0
    from testbench.model.lmi import _cost_bound_scale

    c = _cost_bound_scale(closed, shrunk, stage)
    assert 1.0 < c <= 1 / 0.9 + 1e-6
    assert max(np.linalg.eigvalsh(c * d + stage)[-1] for d in decrease) <= 1e-12
    assert _cost_bound_scale(closed, lmi.P, stage) == pytest.approx(1.0)


def test_older_model_files_keep_their_single_design(physics):
    design = design_terminal(sampled_models(physics, 3, 3), Q, R)
    legacy = type("Model", (), {"terminal": {**design.to_dict(), "info": {"linearization": "taylor"}}})()
    assert np.array_equal(stored_terminal(legacy, "taylor", "sampled").P, design.P)
    assert stored_terminal(legacy, "blend", "sampled") is None
    with pytest.raises(ValueError, match="invalid terminal"):
        stored_terminal(type("Model", (), {"terminal": ["P"]})(), "blend", "sampled")
