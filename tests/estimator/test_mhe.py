"""TS-MHE against the BARC reference plant, an independent scipy formulation of its QP, and its failure paths."""
from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
from estimator_data import NOISE_STD, Drive, inside, rmse, run
from scipy.optimize import LinearConstraint, lsq_linear, minimize

from testbench.blocks import BlockContext, check_block, resolve
from testbench.envelope import X_MAX, X_MIN
from testbench.errors import InputError
from testbench.estimator.mhe import PAPER_P0, PAPER_Q, PAPER_R, TSMHE, MHESettings


def _weight(settings: MHESettings, name: str) -> tuple[float, ...]:
    """The settings' Q, R or P0, BARC's paper values where not given (what the MHE uses for BARC)."""
    given = getattr(settings, name)
    return given if given is not None else {"Q": PAPER_Q, "R": PAPER_R, "P0": PAPER_P0}[name]


def window_residuals(model, settings: MHESettings, x0, ys, us, xhat) -> tuple[np.ndarray, np.ndarray]:
    """The first-window cost as stacked weighted residuals M X - v, linear in the states X = [x_0, ..., x_{n-1}]:
    prior sqrt(P0^-1) (x_0 - x0), process noises sqrt(Q) (x_{i+1} - A_i x_i - B_i u_i - C_i), measurement
    residuals sqrt(R) (H x_i - y_i); transition i scheduled at the estimate of step i, xhat[i]."""
    n = len(ys)
    blocks = [(1.0 / np.array(_weight(settings, "P0")), {0: np.eye(3)}, x0)]
    for i in range(n - 1):
        a, b, c = model.matrices(np.concatenate([xhat[i], us[i]]))
        blocks.append((np.array(_weight(settings, "Q")), {i + 1: np.eye(3), i: -a}, b @ us[i] + c))
    blocks += [(np.array(_weight(settings, "R")), {i: np.eye(3)[[0, 2]]}, ys[i]) for i in range(n)]
    rows, rhs = [], []
    for weight, coeffs, target in blocks:
        row = np.zeros((len(target), 3 * n))
        for i, coeff in coeffs.items():
            row[:, 3 * i:3 * i + 3] = coeff
        rows.append(np.sqrt(weight)[:, None] * row)
        rhs.append(np.sqrt(weight) * target)
    return np.vstack(rows), np.concatenate(rhs)


def solve_window(mat: np.ndarray, vec: np.ndarray, soft_penalty: float | None) -> np.ndarray:
    """min |M X - v|^2 with X in X_d: bounded least squares (BVLS) if hard; SLSQP with 3 shared slacks if soft."""
    n3 = mat.shape[1]
    lo, hi = np.tile(X_MIN, n3 // 3), np.tile(X_MAX, n3 // 3)
    if soft_penalty is None:
        return lsq_linear(mat, vec, bounds=(lo, hi), method="bvls", tol=1e-14).x
    root = np.sqrt(soft_penalty)  # rho (|e|^2 + sum e) = |sqrt(rho) (e + 1/2)|^2 - 3 rho / 4
    mat = np.block([[mat, np.zeros((len(mat), 3))], [np.zeros((3, n3)), root * np.eye(3)]])
    vec = np.concatenate([vec, np.full(3, -0.5 * root)])
    slack = np.tile(np.eye(3), (n3 // 3, 1))
    cons = LinearConstraint(np.block([[np.eye(n3), -slack], [-np.eye(n3), -slack]]), ub=np.r_[hi, -lo])
    res = minimize(lambda z: np.sum((mat @ z - vec) ** 2), np.r_[0.5 * (lo + hi), np.zeros(3)],
                   jac=lambda z: 2 * mat.T @ (mat @ z - vec), bounds=[(None, None)] * n3 + [(0, None)] * 3,
                   constraints=[cons], method="SLSQP", options={"ftol": 1e-15, "maxiter": 500})
    return res.x[:n3]


def reference_estimates(model, settings: MHESettings, x0, ys, us) -> np.ndarray:
    """The MHE's estimates over its first window, solved independently with scipy, step by step.

    Inside the first window the prior is x0 with covariance P0 and transition i is scheduled at the estimate of
    step i, so every quantity comes from the reference itself, not from the estimator under test.
    """
    xhat: list[np.ndarray] = []
    for k in range(len(ys)):
        mat, vec = window_residuals(model, settings, x0, ys[:k + 1], us, xhat)
        xhat.append(np.clip(solve_window(mat, vec, settings.soft_penalty)[-3:], X_MIN, X_MAX))
    return np.array(xhat)


def first_window(estimator: TSMHE, x0, ys, us) -> tuple[np.ndarray, list[dict[str, float]]]:
    """Estimates for y_k with u_prev = us[k - 1] (us[i] acts between samples i and i + 1)."""
    estimator.reset(0, x0, us[0])
    out, infos = [], []
    for k in range(len(ys)):
        out.append(estimator.make_step(ys[k], us[k - 1] if k else us[0]))
        infos.append(dict(estimator.info))
    return np.array(out), infos


# ---- accuracy on the plant ---------------------------------------------------------------------------------
def test_nominal_estimates_vy_and_filters_the_measured_states(nominal: Drive, estimates):
    est, infos = estimates("mhe", "nominal")
    err = rmse(est, nominal.x)
    assert err[1] < 1e-3  # vy is not measured: the model carries it
    assert err[0] < 1.2 * NOISE_STD[0] and err[2] < 1.2 * NOISE_STD[1]
    assert inside(est)
    assert sum(i["mhe_failed"] + i["mhe_clipped"] for i in infos) == 0


@pytest.mark.parametrize("case, vy_limit", [("noisy", 5e-3), ("mismatch", 0.02)])
def test_noisy_and_mismatched_plant_stay_bounded(case, vy_limit, request, estimates):
    data: Drive = request.getfixturevalue(case)
    est, infos = estimates("mhe", case)
    assert inside(est)
    assert rmse(est, data.x)[1] < vy_limit
    assert sum(i["mhe_failed"] for i in infos) == 0


@pytest.mark.parametrize("case", ["nominal", "mismatch"])
def test_mhe_and_ekf_are_comparable_on_vy(case, request, estimates):
    x = request.getfixturevalue(case).x
    mhe, ekf = (rmse(estimates(kind, case)[0], x)[1] for kind in ("mhe", "ekf"))
    assert 0.5 < mhe / ekf < 2.0


def test_ts_model(ts_model, nominal: Drive):
    est, infos = run(TSMHE(ts_model), nominal)
    assert rmse(est, nominal.x)[1] < 5e-3
    assert inside(est) and sum(i["mhe_failed"] for i in infos) == 0


# ---- the QP against an independent formulation ---------------------------------------------------------------
@pytest.mark.parametrize("soft", [None, 0.01])
def test_first_window_matches_the_reference_with_active_bounds(physics, soft):
    s = MHESettings(soft_penalty=soft)
    x0 = np.array([2.2, 0.1, 1.9])
    us = np.tile([0.23, 1.5], (s.horizon, 1))  # a steady corner at omega = 2.01 rad/s, above X_d
    ys = np.column_stack([np.linspace(2.2, 2.25, s.horizon), np.full(s.horizon, 1.995)])
    est, infos = first_window(TSMHE(physics, s), x0, ys, us)
    np.testing.assert_allclose(est, reference_estimates(physics, s, x0, ys, us), atol=1e-7)
    if soft is None:
        assert est[-1, 2] == pytest.approx(X_MAX[2])  # the bound is active
        assert sum(i["mhe_clipped"] for i in infos) == 0
    else:
        assert sum(i["mhe_clipped"] for i in infos) > 0  # the soft window leaves X_d, the estimate is clipped
    assert sum(i["mhe_failed"] for i in infos) == 0


def test_first_window_matches_the_reference_on_plant_data(physics, nominal: Drive):
    s = MHESettings()
    ys, us = nominal.y[:s.horizon], nominal.u[:s.horizon]
    x0 = nominal.x[0] + np.array([0.02, 0.01, -0.05])
    est, _ = first_window(TSMHE(physics, s), x0, ys, us)
    np.testing.assert_allclose(est, reference_estimates(physics, s, x0, ys, us), atol=1e-7)


def test_no_process_noise_and_a_sure_prior_is_model_simulation(physics, nominal: Drive):
    """w ~ 0 and a pinned prior: the window (and every slid window) is the model's simulation from x0."""
    s = MHESettings(Q=(1e8,) * 3, P0=(1e-8,) * 3)
    steps = 3 * s.horizon
    x0 = nominal.x[0] + np.array([0.2, 0.03, 0.3])  # far from the measured trajectory
    est, _ = first_window(TSMHE(physics, s), x0, nominal.y[:steps], nominal.u[:steps])
    sim = [x0]
    for k in range(1, steps):
        sim.append(physics.predict(sim[-1], nominal.u[k - 1]))
    np.testing.assert_allclose(est, np.array(sim), atol=1e-5)
    assert np.abs(est[-1] - nominal.x[steps - 1]).max() > 0.01  # the measurements were really ignored


def reference_sliding(model, settings: MHESettings, x0, ys, us) -> np.ndarray:
    """The MHE's estimates over many windows, solved independently step by step (scipy BVLS on the stacked
    residuals): when the window is full the oldest sample j leaves, the prior becomes the last solution's x_{j+1}
    and its covariance takes one EKF step in covariance form, P <- A_j (P - P H' (H P H' + Rn)^-1 H P) A_j' + Qn."""
    n_max, h = settings.horizon, np.eye(3)[[0, 2]]
    q_n, r_n = np.diag(1.0 / np.array(_weight(settings, "Q"))), np.diag(1.0 / np.array(_weight(settings, "R")))
    prior, cov = np.clip(x0, X_MIN, X_MAX), np.diag(_weight(settings, "P0"))
    xhat, transitions, solution, j = [], [], None, 0
    for k in range(len(ys)):
        if k:
            a, b, c = model.matrices(np.concatenate([xhat[k - 1], us[k - 1]]))
            transitions.append((a, b @ us[k - 1] + c))
        if k - j + 1 > n_max:
            a_j = transitions[j][0]
            cov = cov - cov @ h.T @ np.linalg.solve(h @ cov @ h.T + r_n, h @ cov)
            cov = a_j @ cov @ a_j.T + q_n
            prior, j = solution[1], j + 1
        n = k - j + 1
        weight = np.linalg.cholesky(np.linalg.inv(cov)).T  # |weight (x - prior)|^2 = |x - prior|^2_W
        rows = [np.hstack([weight, np.zeros((3, 3 * (n - 1)))])]
        rhs = [weight @ prior]
        for i in range(n - 1):
            a, c = transitions[j + i]
            row = np.zeros((3, 3 * n))
            row[:, 3 * i:3 * i + 3], row[:, 3 * i + 3:3 * i + 6] = -a, np.eye(3)
            rows.append(np.sqrt(_weight(settings, "Q"))[:, None] * row)
            rhs.append(np.sqrt(_weight(settings, "Q")) * c)
        for i in range(n):
            row = np.zeros((2, 3 * n))
            row[:, 3 * i:3 * i + 3] = h
            rows.append(np.sqrt(_weight(settings, "R"))[:, None] * row)
            rhs.append(np.sqrt(_weight(settings, "R")) * ys[j + i])
        solution = solve_window(np.vstack(rows), np.concatenate(rhs), settings.soft_penalty).reshape(n, 3)
        xhat.append(np.clip(solution[-1], X_MIN, X_MAX))
    return np.array(xhat)


def test_sliding_windows_match_the_reference_with_the_arrival_cost(physics, nominal: Drive):
    """Three windows' worth of steps: every slide moves the prior and takes the covariance through the
    measurement update and the model (the estimator carries it in information form; the reference does not).
    A large Q keeps the arrival weight significant: leaving out the omega update then moves the estimates by
    ~6e-6, leaving out the whole update by ~5e-4 (with the paper's Q the prior barely matters after a slide)."""
    s = MHESettings(Q=(20.0, 20.0, 20.0), P0=(0.5, 2.0, 0.3))
    steps = 3 * s.horizon
    x0 = nominal.x[0] + np.array([0.05, 0.02, -0.1])
    ys, us = nominal.y[:steps], nominal.u[:steps]
    est, infos = first_window(TSMHE(physics, s), x0, ys, us)
    np.testing.assert_allclose(est, reference_sliding(physics, s, x0, ys, us), atol=1e-9)
    assert sum(i["mhe_failed"] for i in infos) == 0


# ---- failures: never raise, fall back, count ---------------------------------------------------------------
@pytest.mark.parametrize("bad", [[np.nan, 0.3], [50.0, -30.0]], ids=["nan", "impossible"])
def test_bad_measurement_falls_back_to_the_model(physics, nominal: Drive, bad):
    k_bad, steps = 20, 45
    y = nominal.y[:steps].copy()
    y[k_bad] = bad
    est, infos = first_window(TSMHE(physics), nominal.x[0], y, nominal.u[:steps])
    failed = [i["mhe_failed"] for i in infos]
    assert failed[k_bad] == 1 and sum(failed) == 1
    np.testing.assert_allclose(est[k_bad], physics.predict(est[k_bad - 1], nominal.u[k_bad - 1]), atol=1e-12)
    assert inside(est)
    assert np.abs(est[k_bad + 1:] - nominal.x[k_bad + 1:steps])[:, 1].max() < 1e-3  # the rejected sample is out


def test_non_finite_input_holds_the_last_one(physics, nominal: Drive):
    mhe = TSMHE(physics)
    mhe.reset(0, nominal.x[0], nominal.u[0])
    mhe.make_step(nominal.y[0], nominal.u[0])
    x = mhe.make_step(nominal.y[1], np.array([np.nan, 1.0]))
    assert mhe.info["mhe_failed"] == 1 and inside(x[None])


def test_solver_failure_falls_back(physics, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("solver crashed")

    monkeypatch.setattr(qpsolvers, "solve_qp", broken)
    x0 = np.array([2.2, 0.1, 1.95])
    us = np.tile([0.23, 1.5], (5, 1))
    ys = np.tile([2.2, 1.995], (5, 1))  # the bounds are active: the QP back-end is needed
    est, infos = first_window(TSMHE(physics), x0, ys, us)
    assert all(i["mhe_failed"] == 1 for i in infos)
    np.testing.assert_allclose(est[0], x0)  # before any estimate: the prior
    np.testing.assert_allclose(est[1], np.clip(physics.predict(x0, us[0]), X_MIN, X_MAX))
    assert inside(est)


# ---- block protocol and settings ------------------------------------------------------------------------------
def test_check_block_and_factory():
    mhe = resolve("estimator", "ts-mhe")({"type": "ts-mhe", "model": "physics", "horizon": 6}, BlockContext())
    assert isinstance(mhe, TSMHE) and mhe.settings.horizon == 6
    check_block(mhe, "estimator")
    assert set(mhe.info) == {"mhe_failed", "mhe_clipped", "mhe_qp_us"}


def test_reset_restarts_the_estimator(physics, nominal: Drive):
    mhe = TSMHE(physics)
    first, _ = first_window(mhe, nominal.x[0], nominal.y[:15], nominal.u[:15])
    again, _ = first_window(mhe, nominal.x[0], nominal.y[:15], nominal.u[:15])
    np.testing.assert_array_equal(first, again)


@pytest.mark.parametrize("bad", [{"horizon": 1}, {"Q": [1.0, 2.0]}, {"R": [0.1, -1.0]}, {"solver": "nope"},
                                 {"model": "exact"}, {"weights": "kalman"}, {"q_std": [1, 0, 1]},
                                 {"disturbance_weight": 0}])
def test_bad_settings_are_input_errors(bad):
    with pytest.raises(InputError):
        resolve("estimator", "ts-mhe")({"type": "ts-mhe", "model": "physics", **bad}, BlockContext())


# ---- weights from the noise, and the disturbance ----------------------------------------------------------------
def test_covariance_weights_are_the_inverse_noise_variances(physics, ts_model):
    s = MHESettings(weights="covariance", q_std=(1e-3, 2e-3, 4e-3), r_std=(1e-3, 2e-4))
    q, r = TSMHE.weights(physics, s)
    np.testing.assert_allclose(q, [1e6, 2.5e5, 6.25e4])
    np.testing.assert_allclose(r, [1e6, 2.5e7])
    recorded = ts_model.provenance["accuracy"]["process_noise_std"]  # the model's one-step RMS error
    q, _ = TSMHE.weights(ts_model, MHESettings(weights="covariance"))
    np.testing.assert_allclose(q, [(3.0 * recorded[k]) ** -2 for k in ("vx", "vy", "omega")])
    q, _ = TSMHE.weights(ts_model, MHESettings(weights="covariance", q_scale=1.0))
    np.testing.assert_allclose(q, [recorded[k] ** -2 for k in ("vx", "vy", "omega")])
    assert np.array_equal(TSMHE.weights(ts_model, MHESettings())[0], PAPER_Q)  # the paper's


def test_covariance_weights_filter_below_the_measurement_noise(physics, nominal: Drive):
    """The ML weights on the exact model: the vx and omega estimates beat the raw measurements."""
    est, _ = run(TSMHE(physics, MHESettings(weights="covariance", q_std=(1e-4, 1e-4, 1e-4))), nominal)
    measured = rmse(nominal.y, nominal.x[:, [0, 2]])
    assert np.all(rmse(est, nominal.x)[[0, 2]] < 0.7 * measured)


def reference_disturbed(model, settings: MHESettings, x0, ys, us) -> tuple[np.ndarray, np.ndarray]:
    """The first window with the disturbance as two more unknowns, solved independently (least squares on the
    stacked residuals, no bound active): per step the states X and d, with the prior on d at the last step's."""
    xhat, dist, d_prior = [], [], np.zeros(2)
    q = np.array(_weight(settings, "Q"))
    for k in range(len(ys)):
        mat, vec = window_residuals(model, settings, x0, ys[:k + 1], us, xhat)
        n = k + 1
        mat = np.hstack([mat, np.zeros((len(mat), 2))])
        for i in range(n - 1):  # the transition rows (after the 3 prior rows): -sqrt(Q) E d
            rows = slice(3 + 3 * i, 6 + 3 * i)
            mat[rows, -2:] = -np.sqrt(q)[:, None] * np.eye(3)[:, [0, 2]]
        w_d = settings.disturbance_weight * q[[0, 2]]
        mat = np.vstack([mat, np.hstack([np.zeros((2, 3 * n)), np.diag(np.sqrt(w_d))])])
        vec = np.concatenate([vec, np.sqrt(w_d) * d_prior])
        sol = np.linalg.lstsq(mat, vec, rcond=None)[0]
        xhat.append(sol[3 * n - 3:3 * n])
        if n > 1:  # a single sample has no transition: d keeps its prior
            d_prior = sol[-2:]
        dist.append(d_prior.copy())
    return np.array(xhat), np.array(dist)


def test_disturbance_matches_the_augmented_window(physics, mismatch: Drive):
    s = MHESettings(disturbance=True, disturbance_weight=5.0)
    ys, us = mismatch.y[:s.horizon], mismatch.u[:s.horizon]
    mhe = TSMHE(physics, s)
    est, infos = first_window(mhe, mismatch.x[0], ys, us)
    ref_x, ref_d = reference_disturbed(physics, s, mismatch.x[0], ys, us)
    np.testing.assert_allclose(est, ref_x, atol=1e-9)
    np.testing.assert_allclose([[i["mhe_d_vx"], i["mhe_d_omega"]] for i in infos], ref_d, atol=1e-9)


def test_disturbance_removes_the_bias_of_a_mismatched_model(physics, mismatch: Drive):
    """The plant's rolling resistance and mass 20 % above the model's: the plain estimate of vx lags the plant by
    2.4 noise levels; with the disturbance it is below the noise, and the disturbance is the missing deceleration
    (-0.02 g h per step)."""
    plain, _ = run(TSMHE(physics), mismatch)
    with_d, infos = run(TSMHE(physics, MHESettings(disturbance=True)), mismatch)
    late = slice(len(mismatch.x) // 2, None)
    assert rmse(plain[late], mismatch.x[late])[0] > 2 * NOISE_STD[0]
    assert rmse(with_d[late], mismatch.x[late])[0] < NOISE_STD[0]
    d_vx = np.median([i["mhe_d_vx"] for i in infos[len(infos) // 2:]])
    assert d_vx == pytest.approx(-0.02 * 9.81 / 30, rel=0.05)
