"""Plant data and helpers for the estimator tests: the pure-Python BARC reference under smooth inputs, seeded noise."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from testbench.envelope import PAPER_NOISE_VARIANCE, STEP, X_MAX, X_MIN
from testbench.plant.barc import BarcParameters, BarcPlant

NOISE_STD = np.sqrt([PAPER_NOISE_VARIANCE["vx"], PAPER_NOISE_VARIANCE["omega"]])


@dataclass
class Drive:
    """A driven plant run: true states x_k (N, 3), inputs u_k (N, 2) held over [t_k, t_k + h), measurements y_k."""

    x: np.ndarray
    u: np.ndarray
    y: np.ndarray


def drive(duration: float = 10.0, seed: int = 0, noise_scale: float = 1.0,
          params: BarcParameters | None = None) -> Drive:
    """Sinusoidal steering within the bounds and a mild speed law on the true vx (vx between 0.5 and 2.5)."""
    n = round(duration / STEP)
    t = np.arange(n) * STEP
    delta = 0.15 * np.sin(2 * np.pi * 0.25 * t) + 0.06 * np.sin(2 * np.pi * 0.7 * t + 1.0)
    v_target = 1.5 - 0.8 * np.cos(2 * np.pi * t / 8.0)
    plant = BarcPlant(params or BarcParameters(), {"vx": 0.8})
    x, u = np.zeros((n, 3)), np.zeros((n, 2))
    for k in range(n):
        x[k] = plant.state[:3]
        u[k] = delta[k], np.clip(1.0 + 2.0 * (v_target[k] - x[k, 0]), -1.0, 4.0)
        plant.do_step(t[k], STEP, u[k])
    noise = np.random.default_rng(seed).standard_normal((n, 2)) * NOISE_STD * np.sqrt(noise_scale)
    return Drive(x, u, x[:, [0, 2]] + noise)


def run(estimator, data: Drive, y: np.ndarray | None = None) -> tuple[np.ndarray, list[dict[str, float]]]:
    """Run an estimator over a drive with the master's timing (y_k and u_{k-1}): estimates (N, 3) and infos."""
    y = data.y if y is None else y
    estimator.reset(0, data.x[0], data.u[0])
    est, infos = np.zeros_like(data.x), []
    for k in range(len(data.x)):
        est[k] = estimator.make_step(y[k], data.u[k - 1] if k else data.u[0])
        infos.append(dict(estimator.info))
    return est, infos


def rmse(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((a - b) ** 2, axis=0))


def inside(est: np.ndarray) -> bool:
    return bool(np.all(np.isfinite(est)) and np.all(est >= X_MIN) and np.all(est <= X_MAX))
