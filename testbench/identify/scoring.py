"""Accuracy of a learned TS model on the test set, against an ARX baseline and persistence."""
from __future__ import annotations

from collections.abc import Callable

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


def _persistence(x: np.ndarray, u: np.ndarray) -> np.ndarray:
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
            grid = np.linspace(*model.bounds[o], points)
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


def score(model: TSModel, data: Dataset, horizon: int) -> dict:
    """The model's accuracy figures on the test set, with the ARX and persistence baselines."""
    arx = fit_arx(data)
    predictors = {"ts": model.predict, "arx": arx, "persistence": _persistence}
    one_step = {k: one_step_errors(p, data) for k, p in predictors.items()}
    one_step_meas = {k: one_step_errors(p, data, measured=True) for k, p in predictors.items()}
    open_loop = {k: open_loop_rmse(predictors[k], data, horizon) for k in ("ts", "arx")}
    zeta_test, _ = data.pairs("test", measured=False)
    radius = np.max(np.abs(np.linalg.eigvals(model.matrices(zeta_test)[0])), axis=1)
    radius_jac = np.max(np.abs(np.linalg.eigvals(model.jacobian(zeta_test[:, :3], zeta_test[:, 3:])[0])), axis=1)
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
        "spectral_radius_jacobian": _spread(radius_jac),
        "coverage": {"samples": len(zeta_train),
                     "per_rule": {s: coverage[j].tolist() for j, s in enumerate(STATE_NAMES)},
                     "min_fraction": {s: float(coverage[j].min() / len(zeta_train)) for j, s in enumerate(STATE_NAMES)}},
    }
