"""Identification of the TS model: excitation runs on the plant, ANFIS training, accuracy report.

Pipeline (`identify`): `generate_dataset` drives the plant (default: the BARC FMU) with smooth random steering
and a speed-keeping acceleration law, samples it at the loop step and adds measurement noise; the trajectories
are split into train / check / test sets; one ANFIS per state is trained on the train set (early stopping on
the check set); the TS model is exported and scored on the test set against an ARX baseline and persistence.

Reading of the paper's data (docs/model.md): identification data come from simulation, so ANFIS learns
from all three states, vy included (the car does not measure vy, the simulation has it). All three states get
Gaussian noise at the paper's level: std 1e-3 m/s on vx, 2e-4 rad/s on omega, and vx's 1e-3 m/s on vy (the
paper gives no vy level; a velocity gets a velocity sensor's noise). Training uses the noisy states; the
one-step and open-loop figures are scored against the true (noise-free) states, so they measure the model and
not the sensor (the noisy-data figures are reported too).
"""
from __future__ import annotations

import dataclasses
import platform
import time
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

from testbench.envelope import STATE_NAMES
from testbench.identify.dataset import Dataset, PlantFactory, generate_dataset
from testbench.identify.scoring import (
    consistency,
    mf_curves,
    one_step_errors,
    open_loop_rmse,
    score,
)
from testbench.identify.settings import IdentifySettings
from testbench.identify.vertices import constrain_vertices
from testbench.vehicle import BARC, Vehicle
from testbench.model import anfis
from testbench.model.anfis import AnfisSettings
from testbench.model.lmi import lyapunov_design, sampled_models
from testbench.model.tsmodel import TSModel
from testbench.version import VERSION


LIBRARIES = ("numpy", "scipy", "numba", "cvxpy", "clarabel", "fmpy")
"""The packages whose arithmetic makes the model file's numbers (the plant simulation, training, the SDPs)."""
_THREADPOOL_KEYS = ("user_api", "internal_api", "prefix", "version", "threading_layer", "architecture")
"""What identifies a BLAS/OpenMP library's arithmetic (its kernels are chosen per CPU architecture), with its file
(`file`: the folder it ships in and its name, e.g. numpy's or scipy's copy); the full path and the thread count
(pinned to one) say nothing about the numbers."""


def library_versions() -> dict[str, Any]:
    """The Python and package versions and the BLAS/OpenMP libraries loaded (threadpoolctl's info) that
    identification computes with: the same inputs give the same model file byte for byte only with these."""
    import scipy.linalg  # noqa: F401 -- loads scipy's own BLAS, which the training uses

    pools = sorted(({**{k: None if info.get(k) is None else str(info.get(k)) for k in _THREADPOOL_KEYS},
                     "file": "/".join(Path(str(info.get("filepath"))).parts[-2:])} for info in threadpool_info()),
                   key=lambda pool: tuple(str(v) for v in pool.values()))  # a library may not say its version
    return {"python": platform.python_version(), **{name: version(name) for name in LIBRARIES},
            "threadpools": pools}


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
    """Generate data (unless `dataset` is given), learn the TS model, constrain its vertex systems, score it and
    check its consistency. Returns (model, report), the model without the MPC's terminal ingredients
    (`identify_model` adds them: the model `testbench identify` writes).

    Reproducible: the same settings and plant give the same model file, byte for byte, with the same library
    versions (recorded in its provenance, `library_versions`: another numpy, scipy or BLAS rounds differently).
    Everything runs with one BLAS/OpenMP thread (a reduction split over another number of threads rounds
    differently), nothing stops on time, and the file holds no timestamp (the times are in the report only)."""
    with threadpool_limits(1):
        return _identify(settings or IdentifySettings(), plant, plant_info, dataset)


def _identify(settings: IdentifySettings, plant: PlantFactory | None, plant_info: dict | None,
              dataset: Dataset | None) -> tuple[TSModel, dict]:
    started = time.perf_counter()
    data = dataset if dataset is not None else generate_dataset(settings, plant, plant_info)
    timing = {"data_s": time.perf_counter() - started if dataset is None else float(data.meta.get("generation_s", 0.0))}
    t0 = time.perf_counter() - timing["data_s"]  # a given dataset's generation counts in the total
    subs, training = _train(data, settings, settings.anfis)
    timing["train_s"] = time.perf_counter() - t0 - timing["data_s"]
    change = settings.predict_change
    model = TSModel.from_anfis(subs, change=change, step=data.step)
    vertices, vertex_note = None, None
    if settings.vertex_contraction is not None:
        t1 = time.perf_counter()
        try:  # the gain: a common Lyapunov design over the model's local models at its steady states
            a_s, b_s = sampled_models(model, linearization="blend", vehicle=settings.envelope())
            metric, gain, _ = lyapunov_design((a_s, b_s), *settings.vertex_weights())
            subs, vertices = constrain_vertices(subs, change, gain, a_s + b_s @ gain, metric,
                                                settings.vertex_contraction)
        except RuntimeError as exc:  # no such design to take the gain from, or no constrained fit
            vertex_note = f"vertex systems not constrained: {exc}"
        timing["vertices_s"] = time.perf_counter() - t1
    provenance = {
        "testbench": VERSION,
        "plant": data.meta.get("plant", {}),
        "data": {k: data.meta.get(k) for k in ("seed", "trajectories", "steps", "samples", "noise_std")},
        "settings": settings.to_mapping(),
        "training": {"method": settings.anfis.method, "target": "change" if change else "state",
                     "epochs": {s: training[s]["epochs"] for s in STATE_NAMES},
                     "best_epoch": {s: training[s]["best_epoch"] for s in STATE_NAMES}},
        "libraries": library_versions(),
    }
    if vertices is not None:
        provenance["vertices"] = vertices
    if "vehicle" in data.meta:  # learned for an envelope: what a scenario's `model:` takes and is checked against
        provenance["vehicle"] = data.meta["vehicle"]
        provenance["step"] = data.step
    model = TSModel.from_anfis(subs, change=change, step=data.step, provenance=provenance)
    figures = score(model, data, settings.horizon)
    report: dict[str, Any] = {
        "settings": settings.to_mapping(), "dataset": data.meta, **figures,
        "timing": {**timing, "total_s": time.perf_counter() - t0,
                   "per_subsystem_s": {s: training[s]["train_s"] for s in STATE_NAMES}},
        "training": training, "membership": mf_curves(model),
        "export_check": _export_error(subs, model, data, change),
        "envelope_coverage": envelope_coverage(data, settings.envelope() or BARC),
    }
    if vertices is not None or vertex_note:
        report["vertices"] = vertices or {"note": vertex_note}
    if settings.compare_methods:
        other = "hybrid" if settings.anfis.method == "lm" else "lm"
        t1 = time.perf_counter()
        other_subs, _ = _train(data, settings, dataclasses.replace(settings.anfis, method=other,
                                                                   epochs=settings.compare_epochs))
        other_s = time.perf_counter() - t1
        other_model = TSModel.from_anfis(other_subs, change=change, step=data.step)
        methods = {settings.anfis.method: {"one_step_pct": figures["one_step_pct"]["ts"],
                                           "open_loop_rmse": figures["open_loop_rmse"]["ts"],
                                           "consistency": figures["consistency"], "train_s": timing["train_s"]},
                   other: {"one_step_pct": one_step_errors(other_model.predict, data),
                           "open_loop_rmse": open_loop_rmse(other_model.predict, data, settings.horizon),
                           "consistency": consistency(other_model, data), "train_s": other_s}}
        methods["hybrid_over_lm"] = {s: methods["hybrid"]["one_step_pct"][s] / methods["lm"]["one_step_pct"][s]
                                     for s in STATE_NAMES}
        report["methods"] = methods
    model.provenance["accuracy"] = {
        "test_set": "noise-free test runs; one-step RMSE in % of the std of the one-step change",
        "one_step_pct": figures["one_step_pct"], "open_loop_rmse": figures["open_loop_rmse"],
        "linearization_error_pct": figures["linearization_error_pct"], "spectral_radius": figures["spectral_radius"],
        "process_noise_std": figures["process_noise_std"]}
    model.provenance["consistency"] = figures["consistency"]
    return model, report


def envelope_coverage(data: Dataset, vehicle: Vehicle) -> dict[str, dict[str, float]]:
    """Per state and input, the range the data span against the envelope's bound: min, max, the envelope's
    [low, high] and the share of that range the data reach (the model is trusted only where it was learned)."""
    bounds = dict(zip((*STATE_NAMES, "delta", "a"), zip(np.r_[vehicle.x_min, vehicle.u_min].tolist(),
                                                         np.r_[vehicle.x_max, vehicle.u_max].tolist())))
    values = np.concatenate([data.states[:, :-1], data.inputs], axis=2).reshape(-1, 5)
    out = {}
    for j, (name, (low, high)) in enumerate(bounds.items()):
        lo, hi = float(values[:, j].min()), float(values[:, j].max())
        reached = max(0.0, min(hi, high) - max(lo, low)) / (high - low)
        out[name] = {"min": lo, "max": hi, "low": low, "high": high, "covered_pct": 100.0 * reached}
    return out


def _export_error(subs: list, model: TSModel, data: Dataset, change: bool) -> float:
    """Largest difference between the TS model and the ANFIS models it came from, on the test inputs."""
    zeta, _ = data.pairs("test")
    direct = np.stack([s.predict(zeta) for s in subs], axis=1) + (zeta[:, :3] if change else 0.0)
    return float(np.max(np.abs(model.predict(zeta[:, :3], zeta[:, 3:]) - direct)))
