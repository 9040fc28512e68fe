"""The `replay` reference: one recording played open loop through the plant, to validate a plant FMU against a car.

`reference: {type: replay, log: [FILE, ...], time: ..., signals: ..., scale: ...}` with
`controller: {type: open-loop}`: the recording is read and resampled to the step (`testbench.logs`; the files
relative to the scenario file); its `delta` and `a` are the plant's inputs, its `vx` and `omega` the trace's
`vx_ref` and `omega_ref`, so `rmse_vx` and `rmse_omega` measure the plant against the car, and the plant starts
from the recording's first sample (vx, at least 0; omega; vy where measured, else 0; `plant.initial`
overrides).

Metrics: `fit_vx_pct`, `fit_omega_pct`, the normalized RMS fit 100 (1 - ||y - y_log|| / ||y_log - mean(y_log)||)
(100: exact, 0: no better than the log's mean), from `evaluate_from` on.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from testbench.blocks import BlockContext, settings_from
from testbench.errors import InputError
from testbench.logs import LogReading, Recording, normalized, read_recording


@dataclass(frozen=True)
class ReplaySettings(LogReading):
    """The recording's files and how to read them (as the identification settings' `data:` block)."""

    log: tuple[str, ...] = ()
    """The recording's files (one per topic, or one CSV / MDF4 file)."""
    start: float = 0.0
    """Where in the recording the replay starts [s from its first step]."""


@dataclass
class Replay:
    """Rows [delta, a, vx, omega] of the recording from `start`; past its end the last row is held."""

    recording: Recording
    first: int
    step: float
    columns: tuple[str, ...] = ("delta", "a", "vx_ref", "omega_ref")
    """Its rows: the plant inputs an open-loop controller applies, then the recorded states they are judged on."""
    info: dict[str, float] = field(default_factory=dict)
    metric_names: tuple[str, ...] = ("fit_vx_pct", "fit_omega_pct")

    def __post_init__(self) -> None:
        v = self.recording.values
        self._rows = np.column_stack([v["delta"], v["a"], v["vx"], v["omega"]])[self.first:]

    @property
    def initial(self) -> dict[str, float]:
        """The plant's initial state: the recording's first sample (vy 0 where it is not measured; a speed below 0,
        the noise of a car at rest, is 0)."""
        vx, vy, omega = self.recording.states()[self.first]
        return {"vx": max(float(vx), 0.0), "vy": float(vy) if np.isfinite(vy) else 0.0, "omega": float(omega)}

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None:
        pass

    def make_step(self, t: float, plant: Mapping[str, float], n: int) -> np.ndarray:
        k = round(t / self.step)
        return self._rows[np.minimum(np.arange(k, k + n), len(self._rows) - 1)]  # fancy indexing: a new array

    def metrics(self, trace: Any, evaluate_from: float = 0.0) -> dict[str, Any]:
        rows = trace.time >= evaluate_from - 1e-9
        return {f"fit_{s}_pct": fit_pct(trace[s][rows], trace[f"{s}_ref"][rows]) for s in ("vx", "omega")}


def fit_pct(y: np.ndarray, ref: np.ndarray) -> float:
    """Normalized RMS fit of y to ref in % (100: exact; 0: as good as ref's mean; negative: worse)."""
    spread = float(np.linalg.norm(ref - np.mean(ref))) if len(ref) else 0.0
    if spread == 0.0:
        return float("nan")
    return float(100.0 * (1.0 - np.linalg.norm(y - ref) / spread))


def replay_reference(settings: Mapping[str, Any], context: BlockContext) -> Replay:
    """`reference: {type: replay, log: [...], ...}`; the recording must last the scenario's duration."""
    s = settings_from(ReplaySettings, normalized(settings), "reference")
    if not s.log:
        raise InputError("a replay needs the recording's files: log: [FILE, ...]", key="reference.log")
    fmt = s.log_format("reference")
    files = [context.read_file(f, "reference.log") for f in s.log]
    recording = read_recording(files, fmt, context.step)
    first = round(s.start / context.step)
    steps = round(context.duration / context.step)
    available = len(recording.time) - first
    if available < steps:
        raise InputError(f"the recording has {available * context.step:.6g} s from start {s.start:g} s "
                         f"({available} steps of {context.step:g} s), the scenario lasts {context.duration:g} s: "
                         f"set duration to at most {available * context.step:.6g}", key="reference.log")
    return Replay(recording, first, context.step)
