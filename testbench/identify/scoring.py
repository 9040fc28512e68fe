"""Accuracy of a learned TS model on the test set, against an ARX baseline and persistence."""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from testbench.envelope import STATE_NAMES
from testbench.identify.dataset import Dataset
from testbench.model import anfis
from testbench.model.physics import PhysicsModel
from testbench.model.tsmodel import SCHEDULING, TSModel

Predictor = Callable[[np.ndarray, np.ndarray], np.ndarray]


def fit_arx(data: Dataset) -> Predictor:
    """ARX baseline: one global affine model x+ = A x + B u + C by least squares on the (noisy) train set."""
    zeta, x_next = data.pairs("train")
    theta = np.linalg.lstsq(np.hstack([zeta, np.ones((len(zeta), 1))]), x_next, rcond=None)[0]  # (6, 3)
    return lambda x, u: np.hstack([x, u, np.ones((len(x), 1))]) @ theta


def persistence(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The persistence baseline x+ = x."""
    return x


def one_step_errors(predict: Predictor, data: Dataset, part: str = "test", measured: bool = False) -> dict:
    """One-step RMSE per state as % of the std of that state's one-step change (true states unless measured)."""
    zeta, x_next = data.pairs(part, measured)
    _, true_next = data.pairs(part, False)
    true_zeta, _ = data.pairs(part, False)
    scale = np.std(true_next - true_zeta[:, :3], axis=0)
    err = np.sqrt(np.mean((predict(zeta[:, :3], zeta[:, 3:]) - x_next) ** 2, axis=0))
    return {name: float(100.0 * e / sd) for name, e, sd in zip(STATE_NAMES, err, scale)}


def open_loop_rmse(predict: Predictor, data: Dataset, horizon: int, part: str = "test", stride: int = 5) -> dict:
    """RMSE per state of `horizon`-step simulations from the true state with the true inputs, over all steps.

    Windows start every `stride` steps of every run of the set; all windows are simulated as one batch.
    """
    x, u = data.states[data.parts[part]], data.inputs[data.parts[part]]
    starts = np.arange(0, x.shape[1] - horizon, stride)
    sim = x[:, starts].reshape(-1, 3)
    sq = np.zeros(3)
    for i in range(horizon):
        sim = predict(sim, u[:, starts + i].reshape(-1, 2))
        sq += np.sum((sim - x[:, starts + i + 1].reshape(-1, 3)) ** 2, axis=0)
    rmse = np.sqrt(sq / (horizon * len(sim)))
    return {name: float(v) for name, v in zip(STATE_NAMES, rmse)}


def mf_curves(model: TSModel, points: int = 101) -> dict:
    """The learned MFs: per sub-system and scheduling variable, a grid over the bounds and one curve per MF."""
    out = {}
    for j, state in enumerate(STATE_NAMES):
        per_var = {}
        for o, var in enumerate(SCHEDULING):
            grid = np.linspace(model.bounds[o, 0], model.bounds[o, 1], points)
            sel = model.mf_input == o
            log_eta, _ = anfis.log_bell(grid[:, None], model.mf_a[j, sel], model.mf_b[j, sel], model.mf_c[j, sel])
            per_var[var] = {"z": grid.tolist(), "mf": np.exp(log_eta).T.tolist()}
        out[state] = per_var
    return out


def _spread(values: np.ndarray) -> dict[str, float]:
    return {"min": float(values.min()), "median": float(np.median(values)), "max": float(values.max())}


def linearization_errors(model: TSModel, zeta: np.ndarray) -> dict:
    """How well the blended matrices [A B](zeta) serve as a local linear model, per state row, in % of the row's
    deviation from the identity: vs the model's own exact Jacobian, vs the plant's (`PhysicsModel`), and the
    model Jacobian vs the plant's."""
    a_mat, b_mat, _ = model.matrices(zeta)
    j_a, j_b = model.jacobian(zeta[:, :3], zeta[:, 3:])
    p_a, p_b, _ = PhysicsModel(step=model.step).matrices(zeta)
    blended, model_jac, plant_jac = (np.concatenate(m, axis=2) for m in ((a_mat, b_mat), (j_a, j_b), (p_a, p_b)))
    ident = np.hstack([np.eye(3), np.zeros((3, 2))])
    rms = lambda m: np.sqrt(np.mean(m ** 2, axis=(0, 2)))

    def pct(m: np.ndarray, ref: np.ndarray) -> dict[str, float]:
        return {s: float(v) for s, v in zip(STATE_NAMES, 100.0 * rms(m - ref) / rms(ref - ident))}

    return {"blended_vs_model_jacobian": pct(blended, model_jac), "blended_vs_plant_jacobian": pct(blended, plant_jac),
            "model_jacobian_vs_plant_jacobian": pct(model_jac, plant_jac)}


CONSISTENCY_LIMITS: dict[str, Any] = {"b_omega_delta_ratio_median": (0.9, 1.1), "relative_error_pct": 20.0}
"""What the paper's form needs of a TS model (`consistency`): the blended steering gain B_omega,delta(zeta) within
10 % of the model's own d omega+/d delta at the median data point, and the blended [A B](zeta) within 20 % of
the model's Jacobian (relative to the Jacobian's deviation from [I 0], over all rows)."""


def consistency(model: TSModel, data: Dataset, part: str = "test", points: int = 4000) -> dict:
    """Whether the blended matrices A(zeta), B(zeta), with which TS-MPC (`linearization: blend`) and TS-MHE
    predict, are the model's local slopes on the data (noise-free `part` states, an even subsample).

    Figures: the ratio of the blended to the Jacobian's d omega+/d delta (5th, 50th, 95th percentile), the
    relative error of the whole blended [A B] and per row (RMS over the points of blended minus Jacobian, in % of
    the RMS of the Jacobian minus [I 0]); `passed` against `CONSISTENCY_LIMITS`."""
    zeta, _ = data.pairs(part, measured=False)
    zeta = zeta[:: max(1, len(zeta) // points)]
    a_mat, b_mat, _ = model.matrices(zeta)
    j_a, j_b = model.jacobian(zeta[:, :3], zeta[:, 3:])
    blended, jac = np.concatenate([a_mat, b_mat], axis=2), np.concatenate([j_a, j_b], axis=2)
    slope = jac - np.hstack([np.eye(3), np.zeros((3, 2))])
    ratio = b_mat[:, 2, 0] / j_b[:, 2, 0]
    p5, p50, p95 = (float(v) for v in np.percentile(ratio, [5, 50, 95]))
    rows = 100.0 * np.sqrt(np.sum((blended - jac) ** 2, axis=(0, 2)) / np.sum(slope ** 2, axis=(0, 2)))
    overall = float(100.0 * np.sqrt(np.sum((blended - jac) ** 2) / np.sum(slope ** 2)))
    lo, hi = CONSISTENCY_LIMITS["b_omega_delta_ratio_median"]
    return {"points": len(zeta), "b_omega_delta_ratio": {"p5": p5, "median": p50, "p95": p95},
            "relative_error_pct": overall, "relative_error_pct_rows": dict(zip(STATE_NAMES, rows.tolist())),
            "limits": {k: list(v) if isinstance(v, tuple) else v for k, v in CONSISTENCY_LIMITS.items()},
            "passed": bool(lo <= p50 <= hi and overall <= CONSISTENCY_LIMITS["relative_error_pct"])}


def score(model: TSModel, data: Dataset, horizon: int) -> dict:
    """The model's accuracy figures on the test set, with the ARX and persistence baselines."""
    arx = fit_arx(data)
    predictors = {"ts": model.predict, "arx": arx, "persistence": persistence}
    one_step = {k: one_step_errors(p, data) for k, p in predictors.items()}
    one_step_meas = {k: one_step_errors(p, data, measured=True) for k, p in predictors.items()}
    open_loop = {k: open_loop_rmse(predictors[k], data, horizon) for k in ("ts", "arx")}
    zeta_test, _ = data.pairs("test", measured=False)
    radius = np.max(np.abs(np.linalg.eigvals(model.matrices(zeta_test)[0])), axis=1)
    radius_jac = np.max(np.abs(np.linalg.eigvals(model.jacobian(zeta_test[:, :3], zeta_test[:, 3:])[0])), axis=1)
    _, next_test = data.pairs("test", measured=False)
    residual = model.predict(zeta_test[:, :3], zeta_test[:, 3:]) - next_test
    zeta_train, _ = data.pairs("train")
    coverage = model.weights(zeta_train).sum(axis=0)  # (3, R)
    return {
        "one_step_pct": one_step,
        "one_step_pct_measured": one_step_meas,
        "open_loop_rmse": {"horizon": horizon, **open_loop,
                           "arx_over_ts": {s: open_loop["arx"][s] / max(open_loop["ts"][s], 1e-300)
                                           for s in STATE_NAMES}},
        "linearization_error_pct": linearization_errors(model, zeta_test[:: max(1, len(zeta_test) // 2000)]),
        "spectral_radius": _spread(radius),
        "consistency": consistency(model, data),
        "process_noise_std": {s: float(v) for s, v in zip(STATE_NAMES, np.sqrt(np.mean(residual ** 2, axis=0)))},
        "spectral_radius_jacobian": _spread(radius_jac),
        "coverage": {"samples": len(zeta_train),
                     "per_rule": {s: coverage[j].tolist() for j, s in enumerate(STATE_NAMES)},
                     "min_fraction": {s: float(coverage[j].min() / len(zeta_train)) for j, s in enumerate(STATE_NAMES)}},
    }
