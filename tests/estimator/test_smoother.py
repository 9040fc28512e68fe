"""The RTS smoother reconstructs an unmeasured vy from vx, omega and the inputs (against a true simulation)."""
from __future__ import annotations

import numpy as np

from testbench.estimator.smoother import noise_level, smooth
from testbench.model.physics import PhysicsModel

STEP = 1.0 / 30.0


def simulate(steps: int = 300, seed: int = 0):
    rng = np.random.default_rng(seed)
    model = PhysicsModel(step=STEP)
    t = np.arange(steps) * STEP
    u = np.column_stack([0.2 * np.sin(1.3 * t) * np.sign(np.sin(0.4 * t)), 0.981 + 0.8 * np.sin(0.7 * t)])
    x = np.empty((steps, 3))
    x[0] = (1.5, 0.0, 0.0)
    for k in range(steps - 1):
        x[k + 1] = model.predict(x[k], u[k])
    noise = np.array([0.01, 0.0, 0.005])
    measured = x + rng.standard_normal(x.shape) * noise
    measured[:, 1] = np.nan
    return x, measured, u, noise


def test_vy_is_reconstructed_and_vx_omega_denoised():
    x, measured, u, noise = simulate()
    done = smooth(measured, u, STEP, noise, np.array([1e-3, 1e-3, 1e-3]))
    err = done.states - x
    assert np.sqrt(np.mean(err[:, 1] ** 2)) < 0.1 * np.std(x[:, 1])  # vy: never measured, within 10 % of its spread
    assert np.sqrt(np.mean(err[:, 0] ** 2)) < 0.5 * noise[0]  # smoothed below the measurement noise
    assert np.sqrt(np.mean(err[:, 2] ** 2)) < 0.5 * noise[2]
    assert (done.std[:, 1] > 0).all() and np.median(done.std[:, 1]) < np.std(x[:, 1])


def test_noise_level_estimates_the_measurement_noise():
    t = np.arange(5000) * STEP
    for std in (0.01, 0.002):
        signal = np.sin(0.7 * t) + np.random.default_rng(3).standard_normal(len(t)) * std
        assert abs(noise_level(signal) - std) < 0.1 * std
