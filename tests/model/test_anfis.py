"""ANFIS: recovers a known TS function, derivatives, step-size rule, stable MFs, ARX fallback, determinism."""
from __future__ import annotations

import numpy as np
import pytest

from testbench.model.anfis import (
    AnfisSettings,
    Grid,
    _initial_premises,
    _Problem,
    dlog_bell_dz,
    fit,
    log_bell,
    log_bell_u,
)


def _known_system(seed: int = 0, n: int = 3):
    """A 3-input first-order TS function with known bell MFs (not the initial guess) and random consequents."""
    rng = np.random.default_rng(seed)
    grid = Grid((2,) * n)
    k = sum(grid.counts)
    a, b = rng.uniform(0.3, 0.6, k), rng.uniform(1.5, 3.0, k)
    c = np.tile([0.1, 0.9], n) + rng.uniform(-0.1, 0.1, k)
    theta = rng.normal(size=(grid.rules, n + 1))

    def f(z: np.ndarray) -> np.ndarray:
        log_eta, _ = log_bell(z[:, grid.mf_input], a, b, c)
        phi = np.hstack([z, np.ones((len(z), 1))])
        return np.einsum("nr,nr->n", grid.weights(log_eta), phi @ theta.T)

    sample = lambda m: rng.uniform(0.0, 1.0, (m, n))
    z, zc, zt = sample(3000), sample(800), sample(800)
    return (z, f(z)), (zc, f(zc)), (zt, f(zt))


def _rel_rmse(model, z, y) -> float:
    return float(np.sqrt(np.mean((model.predict(z) - y) ** 2)) / np.std(y))


def test_lm_recovers_a_known_ts_system():
    (z, y), (zc, yc), (zt, yt) = _known_system()
    model = fit(z, y, zc, yc, AnfisSettings(epochs=120, patience=120, tol=1e-14, ridge=1e-12, consistency=0.0))
    start = model.history["train_rmse"][0] / np.std(y)
    assert start > 0.03  # the initial premises are far from the truth ...
    assert _rel_rmse(model, zt, yt) < 1e-4  # ... and LM finds the function on unseen points


def test_hybrid_learns_and_follows_the_step_size_rule():
    (z, y), (zc, yc), (zt, yt) = _known_system(seed=1)
    s = AnfisSettings(method="hybrid", epochs=150, patience=150, ridge=1e-12, consistency=0.0)
    model = fit(z, y, zc, yc, s)
    hist = model.history
    assert hist["train_rmse"][-1] < 0.5 * hist["train_rmse"][0]
    assert _rel_rmse(model, zt, yt) < 0.05
    steps = np.array(hist["step_size"])
    ratios = steps[1:] / steps[:-1]
    changed = np.flatnonzero(~np.isclose(ratios, 1.0))
    assert len(changed) > 0
    assert np.all(np.isclose(ratios[changed], s.step_increase) | np.isclose(ratios[changed], s.step_decrease))
    assert np.all(np.diff(changed) >= 4)  # at least 4 epochs between changes (MATLAB's rule)


def test_premise_jacobian_matches_finite_differences():
    rng = np.random.default_rng(3)
    problem = _Problem(rng.uniform(0, 1, (60, 3)), rng.normal(size=60), (2, 2, 2), 1e-6)
    p = np.concatenate([rng.uniform(0.3, 0.6, 6), rng.uniform(1.5, 3.0, 6), rng.uniform(0.0, 1.0, 6)])
    ev = problem.evaluate(p)
    jac = problem.output_jacobian(ev)

    def out(q: np.ndarray) -> np.ndarray:
        a, b, c = problem.split(q)
        log_eta, _ = log_bell(problem.zs[:, problem.mf_input], a, b, c)
        return np.einsum("nr,nr->n", problem.grid.weights(log_eta), problem.phi @ ev["theta"].T)

    h = 1e-6
    fd = np.stack([(out(p + h * e) - out(p - h * e)) / (2 * h) for e in np.eye(len(p))], axis=1)
    np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-7 * np.abs(fd).max())


def test_bell_derivative_matches_finite_differences():
    z = np.linspace(-3, 3, 41)
    a, b, c = 0.7, 2.5, 0.3
    log_eta, big_l = log_bell(z, a, b, c)
    h = 1e-6
    fd = (log_bell(z + h, a, b, c)[0] - log_bell(z - h, a, b, c)[0]) / (2 * h)
    np.testing.assert_allclose(dlog_bell_dz((z - c) / a, a, b, log_eta, big_l), fd, atol=1e-7)


@pytest.mark.parametrize("u", [0.0, 1e-200, 1e-8, 1.0, 1e8, 1e200, -1e300])
def test_bell_is_finite_everywhere(u):
    for b in (1.0, 8.0, 50.0):
        log_eta, big_l = log_bell_u(np.array([u]), np.array(b))
        assert np.isfinite(log_eta).all() and np.isfinite(big_l).all()
        assert log_eta[0] <= 0.0
        d = dlog_bell_dz(np.array([u]), 1e-3, b, log_eta, big_l)
        assert np.isfinite(d).all()


def test_grid_weights_never_underflow_to_nan():
    grid = Grid((2, 2, 3))
    # every MF of every input extremely small: naive products underflow to 0/0
    log_eta = np.array([[-4000.0, -5000.0, -6000.0, -5990.0, -1e4, -2e4, -3e4]])
    mu = grid.weights(log_eta)
    assert np.isfinite(mu).all() and np.isclose(mu.sum(), 1.0, atol=1e-14)
    # the largest MF of each input is (0, 1, 0): rule index 0*6 + 1*3 + 0, weight 1/(1 + e^-10)
    assert mu.argmax() == 3 and np.isclose(mu[0, 3], 1.0 / (1.0 + np.exp(-10.0)))


def test_huge_ridge_falls_back_to_arx_not_zero():
    (z, y), (zc, yc), _ = _known_system(seed=2)
    model = fit(z, y, zc, yc, AnfisSettings(epochs=3, ridge=1e12))
    assert np.abs(model.theta_arx).max() > 0.1
    np.testing.assert_allclose(model.theta, np.tile(model.theta_arx, (len(model.theta), 1)), atol=1e-6)


def test_training_is_deterministic_and_premises_stay_in_bounds():
    (z, y), (zc, yc), _ = _known_system(seed=4)
    s = AnfisSettings(epochs=8, premise_samples=1000)
    m1, m2 = fit(z, y, zc, yc, s), fit(z, y, zc, yc, s)
    for name in ("a", "b", "c", "theta", "theta_arx"):
        np.testing.assert_array_equal(getattr(m1, name), getattr(m2, name))
    assert np.all((m1.a >= s.width_bounds[0]) & (m1.a <= s.width_bounds[1]))
    assert np.all((m1.b >= s.shape_bounds[0]) & (m1.b <= s.shape_bounds[1]))
    assert np.all((m1.c >= -s.centre_margin) & (m1.c <= 1 + s.centre_margin))


def test_initial_premises_follow_genfis():
    p = _initial_premises((2, 3), AnfisSettings())
    a, b, c = p[:5], p[5:10], p[10:]
    np.testing.assert_allclose(c, [0, 1, 0, 0.5, 1])
    np.testing.assert_allclose(a, [0.5, 0.5, 0.25, 0.25, 0.25])
    np.testing.assert_allclose(b, 2.0)


def test_physical_units_reproduce_the_scaled_model():
    (z, y), (zc, yc), (zt, _) = _known_system(seed=5)
    lo, span = np.array([1.0, -2.0, 10.0]), np.array([3.0, 0.5, 100.0])
    model = fit(lo + z * span, y, lo + zc * span, yc, AnfisSettings(epochs=3))
    phys = model.physical()
    zp = lo + zt * span
    log_eta, _ = log_bell(zp[:, model.grid.mf_input], phys["a"], phys["b"], phys["c"])
    direct = np.einsum("nr,nr->n", model.grid.weights(log_eta), np.hstack([zp, np.ones((len(zp), 1))]) @ phys["theta"].T)
    np.testing.assert_allclose(direct, model.predict(zp), atol=1e-12)


def test_settings_are_validated():
    with pytest.raises(ValueError):
        AnfisSettings(method="sgd")
    with pytest.raises(ValueError):
        AnfisSettings(shape_bounds=(0.5, 4.0))
    assert AnfisSettings(mfs=(3, 2)).counts(2) == (3, 2)
    with pytest.raises(ValueError):
        AnfisSettings(mfs=(3, 2)).counts(5)


def test_consistency_penalty_makes_blended_consequents_the_local_slope():
    (z, y), (zc, yc), (zt, _) = _known_system(seed=6)

    def weight_part_of_slope(model) -> float:
        """RMS over points and inputs of d y/d z minus the blended consequent slope (scaled units)."""
        h = 1e-6
        zs = model.scaled(zt)
        slope = np.stack([(model.predict(zt + h * e * model.scale) - model.predict(zt - h * e * model.scale)) / (2 * h)
                          for e in np.eye(3)], axis=1)
        blended = model.weights(zt) @ model.theta[:, :3]
        assert zs.shape == blended.shape
        return float(np.sqrt(np.mean((slope - blended) ** 2)))

    plain = fit(z, y, zc, yc, AnfisSettings(epochs=10, consistency=0.0))
    consistent = fit(z, y, zc, yc, AnfisSettings(epochs=10, consistency=1.0))
    np.testing.assert_array_equal(plain.a, consistent.a)  # same premises: only the final solve differs
    assert weight_part_of_slope(consistent) < 0.1 * weight_part_of_slope(plain)
