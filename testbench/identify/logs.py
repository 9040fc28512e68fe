"""Identification data from recorded logs (`testbench identify --data`, settings `data:`; docs/logs.md).

Each recording is read and resampled to the model's step (`testbench.logs`); its segments (inside the vehicle
envelope, no gaps) are smoothed by the iterated RTS smoother over the physics model
(`testbench.estimator.smoother`), which also reconstructs `vy` where it is not measured; the smoothed segments
are cut into windows of `window` steps (the remainder of a segment shorter than a window is not used). Whole
recordings go to train / check / test in the order given (`split` fractions, at least one recording each): the
model is judged on recordings it never saw. With fewer than three recordings each is split by time instead (its
first, middle and last stretches of windows; the report says so).

The `Dataset`'s true states are the smoothed ones, its measured states the resampled measurements (vy: the
smoothed one where not measured); the model is trained on the `train_on` ones.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from testbench.errors import InputError
from testbench.estimator.smoother import noise_level, smooth
from testbench.identify.dataset import Dataset, _sha256
from testbench.identify.recordings import DataSettings
from testbench.logs import LogFile, LogFormat, Recording, join, read_files
from testbench.vehicle import Vehicle

STATES = ("vx", "vy", "omega")
LOG_SUFFIXES = (".csv", ".csv.gz", ".mf4", ".mdf")

MIN_TRAIN_STEPS = 3000
"""Fewer training samples than this draw a warning (the default model has 32 rules of 6 coefficients each)."""
MIN_EXCITATION = 0.05
"""A state (or input) whose std on the training data is below this fraction of its envelope range draws a
warning: too little excitation to learn its effect."""


def recording_files(entry: Sequence[str | Path], base: Path) -> list[Path]:
    """The files of one recording: each entry a file or a folder of log files (relative paths: to `base`)."""
    out: list[Path] = []
    for item in entry:
        path = Path(item) if Path(item).is_absolute() else base / item
        if path.is_dir():
            found = sorted(p for p in path.iterdir() if p.name.lower().endswith(LOG_SUFFIXES))
            if not found:
                raise InputError("a recording folder without log files (.csv, .csv.gz, .mf4)", file=str(path))
            out += found
        else:
            out.append(path)
    return out


def _joined(tables: Sequence[LogFile], fmt: LogFormat, step: float, envelope: Vehicle, k: int) -> Recording:
    try:
        return join(tables, fmt, step, envelope, name=f"{k + 1}:{tables[0].path.parent.name}")
    except InputError as exc:
        if exc.file is None:
            raise InputError(exc.message, file=", ".join(str(t.path) for t in tables), key=exc.key) from None
        raise


ALIGN_STEP = 0.005
"""Resolution of the input-latency search [s]."""
RESPONDS = {"a": (0, 0.2), "delta": (2, 0.0)}
"""The state an input's latency is judged on and the span [s] of its change (0: one step): a drives vx, which
integrates it (over that span its change is much larger than the speed's noise, one step's is not); delta drives
omega, which follows it within a step or two (a sum over a longer span would blur its timing)."""


def _response_residual(recordings: Sequence[Recording], state: int, span: float) -> float:
    """RMS residual of one state's change over `span` [s] (at least a step), by least squares on the state at
    its start, the sums of u and vx delta over the span and 1 (the inputs' timing, not the model's form, decides
    it)."""
    rows, target = [], []
    for rec in recordings:
        x, u = rec.states(), rec.inputs()
        m = max(1, round(span / rec.step))
        for a, b in rec.segments:
            if b - a <= m:
                continue
            xs, us = x[a:b], u[a:b]
            seen = np.isfinite(xs).all(axis=0)
            feats = np.column_stack([us, xs[:, 0] * us[:, 0]])
            summed = np.cumsum(np.vstack([np.zeros((1, feats.shape[1])), feats]), axis=0)
            window = summed[m:len(xs)] - summed[:len(xs) - m]
            rows.append(np.hstack([xs[:-m][:, seen], window, np.ones((len(xs) - m, 1))]))
            target.append(xs[m:, state] - xs[:-m, state])
    if not rows:
        return math.inf
    a_mat, y = np.vstack(rows), np.concatenate(target)
    coef = np.linalg.lstsq(a_mat, y, rcond=None)[0]
    return float(np.sqrt(np.mean((a_mat @ coef - y) ** 2)))


def find_delays(tables: Sequence[Sequence[LogFile]], fmt: LogFormat, step: float, envelope: Vehicle,
                longest: float) -> dict[str, dict[str, Any]]:
    """The latency of each input without a given `delay`: the delay in [0, longest] whose resampled log
    explains its state's change best (`_response_residual`), a, then delta with a's found delay.
    A command acts later than its stamp through the actuators' lag and the bus; the model is learned from the
    data with the command shifted by it (and a controller using the model does not know of it)."""
    found: dict[str, dict[str, Any]] = {}
    delay = dict(fmt.delay)
    for signal, (state, span) in RESPONDS.items():
        if signal in fmt.delay or longest <= 0:
            continue
        candidates = np.arange(0.0, longest + 1e-12, ALIGN_STEP)
        costs = []
        for d in candidates:
            shifted = dataclasses.replace(fmt, delay={**delay, signal: float(d)})
            costs.append(_response_residual([_joined(t, shifted, step, envelope, k) for k, t in enumerate(tables)],
                                            state, span))
        best = int(np.argmin(costs))
        delay[signal] = float(candidates[best])
        found[signal] = {"delay_s": delay[signal], "residual_at_0": costs[0], "residual": costs[best],
                         "searched_s": [0.0, float(candidates[-1])], "step_s": ALIGN_STEP}
    return found


def smooth_recording(rec: Recording, data: DataSettings) -> tuple[list[np.ndarray], list[np.ndarray], dict]:
    """The smoothed states and their posterior std per segment of a recording, and what was used."""
    measured = rec.states()
    noise = np.array([data.noise_std.get(s, math.nan) for s in STATES])
    for j, s in enumerate(STATES):
        if not math.isfinite(noise[j]):
            parts = [noise_level(measured[a:b, j]) for a, b in rec.segments]
            noise[j] = float(np.median(parts)) if parts else 0.0
    means, stds = [], []
    for a, b in rec.segments:
        done = smooth(measured[a:b], rec.inputs()[a:b], rec.step, noise, np.asarray(data.process_std))
        means.append(done.states)
        stds.append(done.std)
    return means, stds, {"noise_std": {s: float(v) for s, v in zip(STATES, noise) if rec.measures_vy or s != "vy"}}


def _parts(n: int, split: Sequence[float]) -> dict[str, list[int]] | None:
    """Recording indices per part; None for fewer than 3 recordings (then each is split by time)."""
    if n < 3:
        return None
    n_test = max(1, round(split[2] * n))
    n_check = max(1, round(split[1] * n))
    n_train = n - n_test - n_check
    if n_train < 1:
        n_train, n_check = 1, n - 1 - n_test
    order = list(range(n))
    return {"train": order[:n_train], "check": order[n_train:n_train + n_check], "test": order[n_train + n_check:]}


def dataset_from_logs(data: DataSettings, base: Path, step: float, split: Sequence[float], horizon: int,
                      envelope: Vehicle | None = None) -> Dataset:
    """The identification `Dataset` of the recordings (module docstring), with what the report says of them in
    its `meta` (`logs`: per recording its files, streams, alignment, segments; the vy method; warnings)."""
    if data.window < horizon + 2:
        raise InputError(f"data.window ({data.window}) must be at least the horizon + 2 ({horizon + 2})",
                         key="data.window")
    envelope = envelope or Vehicle()
    fmt = data.log_format()
    tables = [read_files(recording_files(entry, base), fmt) for entry in data.logs]
    parts = _parts(len(tables), split)
    delays = find_delays([tables[k] for k in parts["train"]] if parts else tables, fmt, step, envelope, data.align)
    fmt = dataclasses.replace(fmt, delay={**fmt.delay, **{s: d["delay_s"] for s, d in delays.items()}})
    recordings = [_joined(t, fmt, step, envelope, k) for k, t in enumerate(tables)]
    states, measured, inputs, owner = [], [], [], []
    described, vy_std = [], []
    for k, rec in enumerate(recordings):
        means, stds, used = smooth_recording(rec, data)
        raw, u = rec.states(), rec.inputs()
        windows = 0
        for (a, b), mean, std in zip(rec.segments, means, stds):
            meas = raw[a:b].copy()
            if not rec.measures_vy:
                meas[:, 1] = mean[:, 1]
                vy_std.append(std[:, 1])
            for i in range(0, b - a - data.window, data.window):
                states.append(mean[i:i + data.window + 1])
                measured.append(meas[i:i + data.window + 1])
                inputs.append(u[a + i:a + i + data.window])
                owner.append(k)
                windows += 1
        described.append({**rec.describe(), **used, "windows": windows,
                          "part": next(p for p, ks in parts.items() if k in ks) if parts else "split by time"})
    owner_arr = np.array(owner, dtype=int)
    if parts:
        index = {p: np.flatnonzero(np.isin(owner_arr, ks)) for p, ks in parts.items()}
    else:
        index = _split_by_time(owner_arr, split)
    empty = [p for p, idx in index.items() if len(idx) == 0]
    if empty:
        names = ", ".join(str(recordings[k].files[0].parent) for k in (parts[empty[0]] if parts else
                                                                        range(len(recordings))))
        raise InputError(f"the {empty[0]} data ({names}) have no segment of {data.window + 1} steps inside "
                         "the vehicle envelope", key="data.logs")
    x = np.stack(states)
    meta: dict[str, Any] = {
        "source": "logs", "logs": described, "step": step,
        "trajectories": len(x), "steps": data.window,
        "samples": {p: int(len(idx) * data.window) for p, idx in index.items()},
        "train_on": data.train_on, "noise_std": None, "seed": None,
        "held_out": "by recording" if parts else "by time within each recording (fewer than 3 recordings): the "
                    "first, middle and last stretches; the input latency is found on all of them",
        "vy": _vy_note(recordings, vy_std),
        "time_alignment": {"input_delay_s": dict(fmt.delay), "found": delays,
                           "files": {rec.name: rec.describe()["alignment"] for rec in recordings}},
    }
    made = Dataset(states=x, measured=x if data.train_on == "smoothed" else np.stack(measured),
                   inputs=np.stack(inputs), parts=index, step=step, meta=meta)
    meta["warnings"] = data_warnings(made, envelope)
    return made


def _split_by_time(owner: np.ndarray, split: Sequence[float]) -> dict[str, np.ndarray]:
    """Window indices per part when recordings are too few to hold out whole: each recording's windows in time
    order, its first `split[0]` for training, the next `split[1]` for checking, the rest for testing."""
    out: dict[str, list[int]] = {"train": [], "check": [], "test": []}
    for k in np.unique(owner):
        mine = np.flatnonzero(owner == k)
        at = np.arange(len(mine)) / len(mine)
        for idx, f in zip(mine, at):
            out["train" if f < split[0] else "check" if f < split[0] + split[1] else "test"].append(int(idx))
    return {p: np.array(v, dtype=int) for p, v in out.items()}


def _vy_note(recordings: Sequence[Recording], vy_std: Sequence[np.ndarray]) -> dict[str, Any]:
    if all(r.measures_vy for r in recordings):
        return {"method": "measured"}
    spread = np.concatenate(vy_std) if vy_std else np.array([math.nan])
    return {"method": "reconstructed: iterated RTS smoother over the BARC physics model (RK4 at the step), from "
                      "the measured vx, omega and the inputs",
            "posterior_std_median": float(np.median(spread)), "posterior_std_p95": float(np.percentile(spread, 95)),
            "trust": "the posterior std measures how well the model and data determine vy, not the model's error "
                     "for this car: a car far from the BARC equations gets a biased vy"}


def data_warnings(data: Dataset, envelope: Vehicle) -> list[str]:
    """What the data cannot support: too few training samples, too little excitation of a state or input."""
    zeta, _ = data.pairs("train", measured=False)
    out = []
    if len(zeta) < MIN_TRAIN_STEPS:
        out.append(f"only {len(zeta)} training samples (fewer than {MIN_TRAIN_STEPS}): the model's rules are "
                   "poorly determined")
    ranges = {"vx": envelope.speed[1] - envelope.speed[0], "vy": 2 * envelope.lateral_speed, "omega": 2 * envelope.yaw_rate,
              "delta": 2 * envelope.steer, "a": envelope.accel[1] - envelope.accel[0]}
    for j, name in enumerate(("vx", "vy", "omega", "delta", "a")):
        sd = float(np.std(zeta[:, j]))
        if sd < MIN_EXCITATION * ranges[name]:
            out.append(f"{name} is hardly excited in the training data (std {sd:.3g}, under "
                       f"{100 * MIN_EXCITATION:g} % of its envelope range {ranges[name]:.3g})")
    lo, hi = envelope.speed
    edges = np.linspace(lo, hi, 5)
    counts, _ = np.histogram(zeta[:, 0], bins=edges)
    for i, c in enumerate(counts):
        if c < 0.02 * len(zeta):
            out.append(f"few samples ({int(c)}) at vx in [{edges[i]:.2f}, {edges[i + 1]:.2f}] m/s: the model is "
                       "an extrapolation there")
    return out


def identification_logs(settings: Any, logs: Sequence[str] | None, base: Path) -> Dataset:
    """The dataset of `testbench identify --data LOG ...` / settings `data:`: the settings' data block (paths
    relative to the settings file, `base`), its recordings replaced by `logs` (paths as given) when given."""
    values = dict(settings.data or {})
    if logs:
        values["logs"] = [[str(Path(p).resolve())] for p in logs]
    if not values.get("logs"):
        raise InputError("no recordings: give --data LOG ... or data.logs in the settings", key="data.logs")
    data = DataSettings.from_mapping(values)
    with threadpool_limits(1):  # as the training: the model file must not depend on the machine's thread count
        made = dataset_from_logs(data, base, settings.loop_step, settings.split, settings.horizon,
                                 Vehicle.from_mapping(getattr(settings, "vehicle", None)))
    made.meta["plant"] = {"kind": "logs", "recordings": [[{"file": f.name, "sha256": _sha256(f)} for f in
                                                         recording_files(entry, base)] for entry in data.logs]}
    return made
