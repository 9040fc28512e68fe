"""Identification of the TS model: excitation runs on the plant, ANFIS training, accuracy report.

Pipeline (`identify`): `generate_dataset` drives the plant (default: the BARC FMU) with smooth random steering
and a speed-keeping acceleration law, samples it at the loop step and adds measurement noise; the trajectories
are split into train / check / test sets; one ANFIS per state is trained on the train set (early stopping on
the check set); the TS model is exported and scored on the test set against an ARX baseline and persistence.

Reading of the paper's data (SPEC.md sections 2-3): identification data come from simulation, so ANFIS learns
from all three states, vy included (the car does not measure vy, the simulation has it). All three states get
Gaussian noise at the paper's level: std 1e-3 m/s on vx, 2e-4 rad/s on omega, and vx's 1e-3 m/s on vy (the
paper gives no vy level; a velocity gets a velocity sensor's noise). Training uses the noisy states; the
one-step and open-loop figures are scored against the true (noise-free) states, so they measure the model and
not the sensor (the noisy-data figures are reported too).
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import json
import math
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import yaml

from testbench import __version__
from testbench.atomic import write_json
from testbench.envelope import (
    DU_MAX,
    PAPER_NOISE_VARIANCE,
    STATE_NAMES,
    STEP,
    U_MAX,
    U_MIN,
    X_MAX,
    X_MIN,
)
from testbench.errors import InputError, SimulationError
from testbench.model import anfis
from testbench.model.anfis import AnfisSettings
from testbench.model.physics import PhysicsModel
from testbench.model.tsmodel import SCHEDULING, TSModel, default_model_path
from testbench.plant.barc import BarcParameters, PlantError

_VX_STD = math.sqrt(PAPER_NOISE_VARIANCE["vx"])
_OMEGA_STD = math.sqrt(PAPER_NOISE_VARIANCE["omega"])
PARTS = ("train", "check", "test")


def default_settings_path() -> Path:
    """The identification settings shipped with the model: `models/identify.yaml`."""
    return default_model_path().with_name("identify.yaml")


@dataclass(frozen=True)
class IdentifySettings:
    """Everything that determines the learned model; the defaults are `models/identify.yaml`."""

    seed: int = 1
    """Seed of the excitation signals and the noise (trajectory k uses the stream (seed, k))."""
    trajectories: int = 300
    """Number of excitation runs (about 135k samples: enough that the 1e-3 m/s noise on vy no longer
    limits the consequents' accuracy)."""
    steps: int = 450
    """Steps per run (at the 1/30 s loop step: 15 s)."""
    split: tuple[float, float, float] = (0.6, 0.2, 0.2)
    """Fractions of the runs for train / check / test (split by run, never inside a run)."""
    noise_std: tuple[float, float, float] = (_VX_STD, _VX_STD, _OMEGA_STD)
    """Measurement noise std on [vx, vy, omega] (the paper's vx and omega levels; vy takes vx's)."""
    speed_range: tuple[float, float] = (0.3, 2.6)
    """Range of the random speed target [m/s] (keeps vx inside the envelope [0.1, 2.7])."""
    speed_hold: tuple[float, float] = (1.0, 4.0)
    """Range of the hold time of each speed target [s] (the target itself is then low-pass filtered)."""
    speed_gain: float = 2.0
    """Gain of the speed-keeping P-law a = mu g + gain (v_target - vx) + dither [1/s]."""
    accel_dither: float = 2.0
    """Amplitude of the random acceleration dither [m/s^2] (fades out near the speed limits)."""
    steer_hold: tuple[float, float] = (0.1, 1.0)
    """Range of the hold time of each random steering target [s] (and of each acceleration dither value)."""
    steer_gain: tuple[float, float] = (0.05, 1.0)
    """Range of the per-step gain with which the steering approaches its target (1: rate-limited step)."""
    steer_rate: tuple[float, float] = (0.5, 1.0)
    """Range of the steering rate limit of each target, as a fraction of DU_MAX[0] = 0.05 rad/step."""
    yaw_rate_limit: float = 2.0
    """Steering targets are scaled to |delta| <= yaw_rate_limit (lf + lr) / vx, so the kinematic yaw rate
    stays near the envelope |omega| <= 1.96 rad/s where the controller works [rad/s]."""
    predict_change: bool = True
    """ANFIS predicts the change x_j+ - x_j (the exported TS form still is x+ = A x + B u + C)."""
    horizon: int = 30
    """Open-loop evaluation horizon [steps]."""
    anfis: AnfisSettings = field(default_factory=AnfisSettings)
    """Structure and training of each sub-system (MFs per input, method, epochs, regularization)."""
    compare_methods: bool = False
    """Also train the other method (hybrid <-> lm) and report both methods' figures."""
    compare_epochs: int = 300
    """Epochs of the other method in the comparison (the hybrid method needs many more than lm)."""

    def __post_init__(self) -> None:
        if self.trajectories < 3 or self.steps < self.horizon + 2:
            raise ValueError("need trajectories >= 3 and steps >= horizon + 2")
        if len(self.split) != 3 or min(self.split) <= 0 or abs(sum(self.split) - 1.0) > 1e-9:
            raise ValueError("split must be three positive fractions summing to 1")
        if len(self.noise_std) != 3 or min(self.noise_std) < 0:
            raise ValueError("noise_std must be three non-negative numbers")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], where: str = "") -> IdentifySettings:
        """Settings from a (YAML) mapping; unknown keys and bad values are input errors naming the key."""
        values = dict(values)
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(values) - names
        if unknown:
            raise InputError(f"unknown setting(s) {sorted(unknown)}; allowed: {sorted(names)}", file=where or None)
        try:
            if "anfis" in values:
                values["anfis"] = _settings(AnfisSettings, values["anfis"], where, "anfis")
            for f in dataclasses.fields(cls):
                if isinstance(values.get(f.name), list):
                    values[f.name] = tuple(values[f.name])
            return cls(**values)
        except (TypeError, ValueError) as exc:
            raise InputError(str(exc), file=where or None) from None

    @classmethod
    def load(cls, path: str | Path | None = None) -> IdentifySettings:
        """Settings from a YAML file (default `models/identify.yaml`)."""
        path = Path(path) if path is not None else default_settings_path()
        try:
            values = yaml.safe_load(path.read_text()) or {}
        except OSError as exc:
            raise InputError(f"cannot read settings: {exc.strerror}", file=str(path)) from None
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            raise InputError(f"invalid YAML: {exc}", file=str(path), line=mark.line + 1 if mark else None) from None
        if not isinstance(values, dict):
            raise InputError("settings must be a mapping", file=str(path))
        return cls.from_mapping(values, str(path))

    def to_mapping(self) -> dict[str, Any]:
        """Plain-data form (YAML/JSON): tuples become lists."""
        return json.loads(json.dumps(asdict(self)))


def _settings(cls: type, values: Any, where: str, key: str) -> Any:
    if not isinstance(values, Mapping):
        raise InputError(f"{key!r} must be a mapping", file=where or None, key=key)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(values) - names
    if unknown:
        raise InputError(f"unknown setting(s) {sorted(unknown)}; allowed: {sorted(names)}", file=where or None,
                         key=key)
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


# ---- plant and data --------------------------------------------------------------------------------------

class Plant(Protocol):
    """What identification needs from a plant (an FMU plant or `BarcPlant`)."""

    def reset(self, initial: Mapping[str, float] | None = None) -> None: ...

    def do_step(self, t: float, h: float, u: np.ndarray) -> None: ...

    def outputs(self) -> dict[str, float]: ...


PlantFactory = Callable[[], Plant]


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def default_plant() -> tuple[PlantFactory, dict[str, Any]]:
    """The plant identification runs on, and its description for the provenance.

    The BARC FMU `fmus/BARC.fmu` (built from its sources if missing or stale).
    """
    from testbench.plant.fmu import FMUPlant, default_fmu_path

    path = Path(default_fmu_path())
    return (lambda: FMUPlant(path)), {"kind": "fmu", "file": path.name, "sha256": _sha256(path)}


@dataclass
class Dataset:
    """Excitation runs sampled at `step`: true states, measured (noisy) states and the inputs held over steps."""

    states: np.ndarray
    """(K, T+1, 3) true [vx, vy, omega] at t_0 .. t_T."""
    measured: np.ndarray
    """(K, T+1, 3) the same with measurement noise."""
    inputs: np.ndarray
    """(K, T, 2) [delta, a] held over [t_k, t_k+1)."""
    parts: dict[str, np.ndarray]
    """Run indices of the train / check / test sets."""
    step: float = STEP
    meta: dict = field(default_factory=dict)
    """Seed, noise, plant description, generation time."""

    def pairs(self, part: str, measured: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """One-step pairs of a set: zeta_k = [x_k, u_k] (N, 5) and x_{k+1} (N, 3), noisy or true states."""
        x = (self.measured if measured else self.states)[self.parts[part]]
        u = self.inputs[self.parts[part]]
        zeta = np.concatenate([x[:, :-1], u], axis=2).reshape(-1, 5)
        return zeta, x[:, 1:].reshape(-1, 3)

    def save(self, path: str | Path) -> None:
        np.savez_compressed(path, states=self.states, measured=self.measured, inputs=self.inputs,
                            **{f"part_{k}": v for k, v in self.parts.items()}, step=self.step,
                            meta=json.dumps(self.meta))

    @classmethod
    def load(cls, path: str | Path) -> Dataset:
        with np.load(path) as f:
            parts = {k[5:]: f[k] for k in f.files if k.startswith("part_")}
            return cls(states=f["states"], measured=f["measured"], inputs=f["inputs"], parts=parts,
                       step=float(f["step"]), meta=json.loads(str(f["meta"])))


def _clip(value: float, lo: float, hi: float) -> float:
    return min(max(value, lo), hi)


def _excite(plant: Plant, rng: np.random.Generator, s: IdentifySettings, h: float) -> tuple[np.ndarray, ...]:
    """One excitation run: true states (T+1, 3), measured states (T+1, 3), inputs (T, 2).

    Steering: random targets (held steer_hold, scaled by the yaw-rate limit at the measured speed) approached
    by a first-order law with a random gain and a random rate limit <= DU_MAX. Acceleration: the P-law on a
    smoothed random speed target plus a random dither, clipped to [U_MIN, U_MAX] and rate-limited to DU_MAX.
    The run starts at a random speed, straight, with u = [0, mu g] (the friction feed-forward).
    """
    p = BarcParameters()
    wheelbase, friction = p.lf + p.lr, p.mu * p.g
    (_, a_lo), (d_hi, a_hi), (d_rate, a_rate) = U_MIN.tolist(), U_MAX.tolist(), DU_MAX.tolist()
    vx_lo, vx_hi = float(X_MIN[0]), float(X_MAX[0])
    steps = s.steps
    noise = rng.standard_normal((steps + 1, 3)) * np.asarray(s.noise_std)
    hold = lambda span: max(1, round(rng.uniform(*span) / h))
    v_ref = float(rng.uniform(0.5, 2.0))
    plant.reset({"vx": v_ref})
    states = np.empty((steps + 1, 3))
    inputs = np.empty((steps, 2))
    delta, accel = 0.0, friction
    next_speed = next_steer = next_dither = 0
    alpha_v = h / 0.5  # low-pass of the speed target, 0.5 s
    for k in range(steps + 1):
        out = plant.outputs()
        states[k] = (out["vx"], out["vy"], out["omega"])
        if k == steps:
            break
        vx = float(states[k, 0] + noise[k, 0])
        if k >= next_speed:
            v_goal, next_speed = rng.uniform(*s.speed_range), k + hold(s.speed_hold)
        if k >= next_steer:
            steer_goal, steer_gain = rng.uniform(-1.0, 1.0), rng.uniform(*s.steer_gain)
            steer_rate, next_steer = rng.uniform(*s.steer_rate) * d_rate, k + hold(s.steer_hold)
        if k >= next_dither:
            dither, next_dither = rng.uniform(-1.0, 1.0) * s.accel_dither, k + hold(s.steer_hold)
        v_ref += alpha_v * (v_goal - v_ref)
        limit = min(d_hi, s.yaw_rate_limit * wheelbase / max(vx, vx_lo))
        delta += _clip(steer_gain * (steer_goal * limit - delta), -steer_rate, steer_rate)
        fade = _clip(min(vx - vx_lo, vx_hi - vx) / 0.5, 0.0, 1.0)
        a_goal = _clip(friction + s.speed_gain * (v_ref - vx) + fade * dither, a_lo, a_hi)
        accel += _clip(a_goal - accel, -a_rate, a_rate)
        inputs[k] = (delta, accel)
        plant.do_step(k * h, h, inputs[k])
    return states, states + noise, inputs


def generate_dataset(settings: IdentifySettings = IdentifySettings(), plant: PlantFactory | None = None,
                     plant_info: dict | None = None) -> Dataset:
    """Run the excitation on the plant (`default_plant()` if none) and split the runs by trajectory."""
    if plant is None:
        plant, plant_info = default_plant()
    t0 = time.perf_counter()
    instance = plant()
    try:
        runs = [_excite(instance, np.random.default_rng([settings.seed, k]), settings, STEP)
                for k in range(settings.trajectories)]
    finally:
        if hasattr(instance, "close"):
            instance.close()
    states, measured, inputs = (np.stack(a) for a in zip(*runs))
    n_train = max(1, round(settings.split[0] * settings.trajectories))
    n_check = max(1, round(settings.split[1] * settings.trajectories))
    order = np.arange(settings.trajectories)
    parts = {"train": order[:n_train], "check": order[n_train:n_train + n_check], "test": order[n_train + n_check:]}
    meta = {"seed": settings.seed, "noise_std": list(settings.noise_std), "plant": plant_info or {"kind": "custom"},
            "trajectories": settings.trajectories, "steps": settings.steps,
            "samples": {k: int(len(v) * settings.steps) for k, v in parts.items()},
            "generation_s": time.perf_counter() - t0}
    return Dataset(states=states, measured=measured, inputs=inputs, parts=parts, step=STEP, meta=meta)


# ---- scoring -------------------------------------------------------------------------------------------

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


def _mf_curves(model: TSModel, points: int = 101) -> dict:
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


# ---- identification -------------------------------------------------------------------------------------

def _train(data: Dataset, settings: IdentifySettings, anfis_settings: AnfisSettings) -> tuple[list, dict]:
    """One ANFIS per state on the train set, early-stopped on the check set; their histories and times."""
    z_train, next_train = data.pairs("train")
    z_check, next_check = data.pairs("check")
    y_train = next_train - z_train[:, :3] if settings.predict_change else next_train
    y_check = next_check - z_check[:, :3] if settings.predict_change else next_check
    subs, info = [], {}
    for j, state in enumerate(STATE_NAMES):
        t0 = time.perf_counter()
        subs.append(anfis.fit(z_train, y_train[:, j], z_check, y_check[:, j], anfis_settings))
        info[state] = {"train_s": time.perf_counter() - t0, **subs[-1].history}
    return subs, info


def identify(settings: IdentifySettings | None = None, plant: PlantFactory | None = None,
             plant_info: dict | None = None, dataset: Dataset | None = None) -> tuple[TSModel, dict]:
    """Generate data (unless `dataset` is given), learn the TS model, score it. Returns (model, report)."""
    settings = settings or IdentifySettings()
    t0 = time.perf_counter()
    data = dataset if dataset is not None else generate_dataset(settings, plant, plant_info)
    t_data = time.perf_counter() - t0
    subs, training = _train(data, settings, settings.anfis)
    t_train = time.perf_counter() - t0 - t_data
    provenance = {
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "testbench": __version__,
        "plant": data.meta.get("plant", {}),
        "data": {k: data.meta.get(k) for k in ("seed", "trajectories", "steps", "samples", "noise_std")},
        "settings": settings.to_mapping(),
        "training": {"method": settings.anfis.method, "target": "change" if settings.predict_change else "state",
                     "epochs": {s: training[s]["epochs"] for s in STATE_NAMES},
                     "best_epoch": {s: training[s]["best_epoch"] for s in STATE_NAMES}},
    }
    model = TSModel.from_anfis(subs, change=settings.predict_change, step=data.step, provenance=provenance)
    figures = score(model, data, settings.horizon)
    report: dict[str, Any] = {
        "settings": settings.to_mapping(), "dataset": data.meta, **figures,
        "timing": {"data_s": t_data, "train_s": t_train, "total_s": time.perf_counter() - t0,
                   "per_subsystem_s": {s: training[s]["train_s"] for s in STATE_NAMES}},
        "training": training, "membership": _mf_curves(model),
        "export_check": _export_error(subs, model, data, settings.predict_change),
    }
    if settings.compare_methods:
        other = "hybrid" if settings.anfis.method == "lm" else "lm"
        t1 = time.perf_counter()
        other_subs, _ = _train(data, settings, dataclasses.replace(settings.anfis, method=other,
                                                                   epochs=settings.compare_epochs))
        other_s = time.perf_counter() - t1
        other_model = TSModel.from_anfis(other_subs, change=settings.predict_change, step=data.step)
        methods = {settings.anfis.method: {"one_step_pct": figures["one_step_pct"]["ts"],
                                           "open_loop_rmse": figures["open_loop_rmse"]["ts"], "train_s": t_train},
                   other: {"one_step_pct": one_step_errors(other_model.predict, data),
                           "open_loop_rmse": open_loop_rmse(other_model.predict, data, settings.horizon),
                           "train_s": other_s}}
        methods["hybrid_over_lm"] = {s: methods["hybrid"]["one_step_pct"][s] / methods["lm"]["one_step_pct"][s]
                                     for s in STATE_NAMES}
        report["methods"] = methods
    model.provenance["accuracy"] = {
        "test_set": "noise-free test runs; one-step RMSE in % of the std of the one-step change",
        "one_step_pct": figures["one_step_pct"], "open_loop_rmse": figures["open_loop_rmse"],
        "linearization_error_pct": figures["linearization_error_pct"], "spectral_radius": figures["spectral_radius"]}
    return model, report


def _export_error(subs: list, model: TSModel, data: Dataset, change: bool) -> float:
    """Largest difference between the TS model and the ANFIS models it came from, on the test inputs."""
    zeta, _ = data.pairs("test")
    direct = np.stack([s.predict(zeta) for s in subs], axis=1) + (zeta[:, :3] if change else 0.0)
    return float(np.max(np.abs(model.predict(zeta[:, :3], zeta[:, 3:]) - direct)))


# ---- reports and entry point -------------------------------------------------------------------------------

def write_identification_json(report: dict, path: str | Path) -> Path:
    """The report data as JSON (NaN as null), written atomically; the HTML page is
    `testbench.report.identification.write_identification_report`."""
    write_json(Path(path), report)
    return Path(path)


def main_identify(out: Path | None = None, settings_path: Path | None = None, report_dir: Path | None = None) -> int:
    """`testbench identify`: learn the model with the settings file (default `models/identify.yaml`), save it
    to `out` (default: the shipped model), write `identification.html` / `.json` into `report_dir` if given,
    print the main figures as JSON. Returns 0, or 1 if the plant failed (message on stderr); bad settings
    files raise `InputError` (the CLI's exit 2)."""
    settings = IdentifySettings.load(settings_path)
    try:
        model, report = identify(settings)
    except (PlantError, SimulationError) as exc:
        print(f"identification failed: {exc}", file=sys.stderr)
        return 1
    # the MPC's offline terminal design (LMIs over the model's local linear systems), stored with the model
    from testbench.controller.mpc import MPCSettings
    from testbench.controller.terminal import attach_terminal

    started = time.perf_counter()
    attach_terminal(model, linearization=MPCSettings().linearization)
    report["timing"]["terminal_s"] = time.perf_counter() - started
    model.save(out or default_model_path())
    if report_dir is not None:
        from testbench.report.identification import write_identification_report

        write_identification_json(report, Path(report_dir) / "identification.json")
        write_identification_report(report, Path(report_dir) / "identification.html")
    summary = {k: report[k] for k in ("one_step_pct", "open_loop_rmse", "spectral_radius", "timing")}
    summary["model"] = str(out or default_model_path())
    print(json.dumps(summary, indent=1))
    return 0
