"""Metrics of a trace (the names are part of the result-file contract, docs/results.md) and the pass criteria.

- `METRICS`: every metric the bench computes, with its unit and meaning (the report shows the units).
- `compute_metrics`: the metrics of a trace, step responses included (`step_responses`).
- Criteria: `metric: {max, min}` on the whole run, or on a window of it (`from`, `to` in s, a planner `mode`):
  `Criterion` parses them; a windowed criterion's metric is computed on the window's rows and recorded under
  its `key` (`rmse_vx[5..20 s]`). `check_criteria` gives one check per bound.
"""
from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from testbench.envelope import BOUND_TOL
from testbench.results import Check
from testbench.trace import Trace, step_of
from testbench.vehicle import Vehicle


@dataclass(frozen=True)
class MetricInfo:
    """What a metric means and its unit ('' for a pure number)."""

    unit: str
    meaning: str


STEP_SIGNALS = {"vx": "m/s", "omega": "rad/s"}
"""Signals with a reference column (`<signal>_ref`) whose steps get step-response metrics."""

METRICS: dict[str, MetricInfo] = {
    "rmse_vx": MetricInfo("m/s", "RMS of vx - vx_ref (steps from evaluate_from on)"),
    "rmse_omega": MetricInfo("rad/s", "RMS of omega - omega_ref"),
    "rmse_vx_hat": MetricInfo("m/s", "RMS of vx_hat - vx"),
    "rmse_vy_hat": MetricInfo("m/s", "RMS of vy_hat - vy"),
    "rmse_omega_hat": MetricInfo("rad/s", "RMS of omega_hat - omega"),
    "rmse_vx_meas": MetricInfo("m/s", "RMS of vx_meas - vx (the measurement noise the estimate is compared with)"),
    "rmse_omega_meas": MetricInfo("rad/s", "RMS of omega_meas - omega"),
    "vx_hat_over_meas": MetricInfo("", "rmse_vx_hat / rmse_vx_meas (below 1: the estimate of vx beats its measurement)"),
    "omega_hat_over_meas": MetricInfo("", "rmse_omega_hat / rmse_omega_meas"),
    "steady_error_vx": MetricInfo("m/s", "largest |mean of vx - vx_ref| over the last second of each stretch of at "
                                         "least 3 s with a constant vx_ref, after a ramp too (a steady speed offset)"),
    "max_abs_vy_hat_error": MetricInfo("m/s", "largest |vy_hat - vy|"),
    "estimate_outside_envelope": MetricInfo("steps", "steps with a model-based estimate outside the envelope X_d"),
    "input_violations": MetricInfo("steps", "steps with delta or a outside the input bounds"),
    "rate_violations": MetricInfo("steps", "steps whose input change from the previous step exceeds the rate bounds"),
    "ctrl_time_ms_median": MetricInfo("ms", "median controller wall time per step"),
    "ctrl_time_ms_p99": MetricInfo("ms", "99th percentile of the controller wall time per step"),
    "est_time_ms_median": MetricInfo("ms", "median estimator wall time per step"),
    "est_time_ms_p99": MetricInfo("ms", "99th percentile of the estimator wall time per step"),
    "mpc_failures": MetricInfo("steps", "steps on which the MPC fell back (solver failure)"),
    "mhe_failures": MetricInfo("steps", "steps on which the MHE fell back (solver failure)"),
    "kf_failures": MetricInfo("steps", "steps on which the EKF/UKF fell back (rejected measurement, numerical failure)"),
    "ctrl_low_speed_steps": MetricInfo("steps", "steps the PI law drove below the controller model's envelope"),
    "est_low_speed_steps": MetricInfo("steps", "steps with the kinematic estimate below the estimator's envelope"),
    "lap_times_s": MetricInfo("s", "times of the completed laps (list)"),
    "sector_times_s": MetricInfo("s", "times of the sectors of the completed laps, lap by lap (list)"),
    "laps_completed": MetricInfo("", "laps completed (crossings of the start line by progress)"),
    "best_lap_s": MetricInfo("s", "shortest completed lap"),
    "max_abs_ey": MetricInfo("m", "largest |lateral error| to the track centre line"),
    "track_half_width": MetricInfo("m", "half width of the track"),
    "rmse_vx_racing": MetricInfo("m/s", "RMS of vx - vx_ref in racing mode"),
    "rmse_omega_racing": MetricInfo("rad/s", "RMS of omega - omega_ref in racing mode"),
    "rmse_vx_cruise": MetricInfo("m/s", "RMS of vx - vx_ref in cruise mode"),
    "rmse_omega_cruise": MetricInfo("rad/s", "RMS of omega - omega_ref in cruise mode"),
    "track_violations": MetricInfo("steps", "steps with the lateral error on or beyond a border (the track's local "
                                            "widths left and right)"),
    "min_border_distance": MetricInfo("m", "smallest distance of the car's centre inside the nearer border (< 0: "
                                           "outside)"),
    "max_lateral_error": MetricInfo("m", "largest |lateral error| to the reference path"),
    "rmse_lateral_error": MetricInfo("m", "RMS of the lateral error to the reference path"),
    "cones_hit": MetricInfo("cones", "cones of the ISO 3888-2 course the car's body touched"),
    "lane_violations": MetricInfo("steps", "steps with a corner of the car's body outside the ISO 3888-2 lane"),
    "entry_speed": MetricInfo("m/s", "speed at the entry gate of the ISO 3888-2 course"),
    "exit_speed": MetricInfo("m/s", "speed at the exit gate of the ISO 3888-2 course"),
    "min_vx": MetricInfo("m/s", "smallest true vx"),
    "max_vx": MetricInfo("m/s", "largest true vx"),
    "max_abs_vy": MetricInfo("m/s", "largest true |vy|"),
    "max_abs_omega": MetricInfo("rad/s", "largest true |omega|"),
    "distance_m": MetricInfo("m", "distance driven (length of the X, Y path)"),
    "final_lateral_offset_m": MetricInfo("m", "|distance| of the last position from the line through the first "
                                              "along the first heading (a straight run's drift to the side)"),
    "max_abs_lateral_offset_m": MetricInfo("m", "largest |distance| of a position from the line through the first "
                                                "position along the first heading"),
    "final_heading_error_rad": MetricInfo("rad", "|psi - psi_0 - integral of omega_ref| at the last row (the "
                                                 "heading the reference's yaw rate gives; psi_0 on a straight)"),
    "stop_time_s": MetricInfo("s", "time the run ended on its stop_when condition (NaN: it ran its duration)"),
    "wall_time_s": MetricInfo("s", "wall time of the run"),
    "realtime_factor": MetricInfo("×", "simulated time / wall time"),
    "steps": MetricInfo("steps", "communication steps simulated"),
}
for _signal, _unit in STEP_SIGNALS.items():
    METRICS.update({
        f"{_signal}_steps": MetricInfo("steps", f"steps of {_signal}_ref (a jump, then constant for >= 1 s)"),
        f"{_signal}_rise_time_s": MetricInfo("s", f"longest 10-90 % rise time of {_signal} over its reference steps"),
        f"{_signal}_overshoot_pct": MetricInfo("%", f"largest overshoot of {_signal} over its reference steps"),
        f"{_signal}_settling_time_s": MetricInfo("s", f"longest time for {_signal} to stay within 2 % of a step"),
        f"{_signal}_steady_state_error": MetricInfo(_unit, f"largest |reference - {_signal}| at the end of a step"),
    })
KNOWN_METRICS = {name: info.meaning for name, info in METRICS.items()}
"""Name -> meaning, the metrics a criterion may name without a block declaring it."""


def unit_of(key: str) -> str:
    """The unit of a metric or a windowed metric key (`rmse_vx[5..20 s]`); '' when unknown."""
    info = METRICS.get(key.split("[", 1)[0])
    return info.unit if info else ""


def rms(err: np.ndarray) -> float:
    err = err[np.isfinite(err)]
    return float(np.sqrt(np.mean(err**2))) if err.size else float("nan")


def steady_error(t: np.ndarray, value: np.ndarray, ref: np.ndarray, win: np.ndarray, hold: float = 3.0,
                 last: float = 1.0) -> float:
    """Largest |mean(value - ref)| over the final `last` seconds of each stretch (inside `win`) of at least
    `hold` seconds where ref stays constant; NaN when there is no such stretch."""
    ok = win & np.isfinite(ref) & np.isfinite(value)
    change = np.flatnonzero(~ok[1:] | ~ok[:-1] | (np.abs(np.diff(ref)) > 1e-9)) + 1
    errors = [abs(float(np.mean(value[tail] - ref[tail])))
              for rows in np.split(np.arange(len(t)), change)
              if len(rows) > 1 and ok[rows[0]] and t[rows[-1]] - t[rows[0]] >= hold - 1e-9
              for tail in [rows[t[rows] >= t[rows[-1]] - last + 1e-9]]]
    return max(errors) if errors else float("nan")


def _ms(values: np.ndarray, q: float) -> float:
    values = values[np.isfinite(values)]
    return float(np.percentile(values, q) * 1e3) if values.size else float("nan")


def _extreme(values: np.ndarray, fn) -> float:
    values = values[np.isfinite(values)]
    return float(fn(values)) if values.size else float("nan")


# ------------------------------------------------------------------------------------------- step responses

MIN_HOLD = 1.0
"""A reference step must be followed by at least this long [s] of constant reference to be measured."""
SETTLING_BAND = 0.02
"""Settling band: within 2 % of the step size."""


def reference_steps(t: np.ndarray, ref: np.ndarray, min_hold: float = MIN_HOLD) -> list[tuple[int, int]]:
    """The steps of a reference: (k, end) with a jump between rows k - 1 and k, the reference constant before
    it (rows k - 2, k - 1, when there is a row k - 2) and on rows k .. end - 1, which span at least `min_hold`
    seconds (ramps and their ends, sines and short blips are not steps)."""
    ok = np.isfinite(ref)
    moved = np.abs(np.diff(ref)) > 1e-9 * np.maximum(1.0, np.abs(ref[1:]))
    change = np.flatnonzero(moved) + 1
    bounds = np.append(change, len(ref))
    return [(int(k), int(end)) for k, end in itertools.pairwise(bounds)
            if ok[k - 1] and ok[k] and (k < 2 or not moved[k - 2]) and t[end - 1] - t[k] >= min_hold - 1e-9]


def _first_crossing(t: np.ndarray, z: np.ndarray, level: float) -> float:
    """The first time z reaches `level` (rising), interpolated between rows; NaN if it never does."""
    above = np.flatnonzero(z >= level)
    if not above.size:
        return math.nan
    i = int(above[0])
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (level - z[i - 1]) / (z[i] - z[i - 1]) * (t[i] - t[i - 1]))


def step_response(t: np.ndarray, y: np.ndarray, r0: float, r1: float) -> dict[str, float]:
    """Rise time (10 % to 90 % of the step), overshoot [% of the step], settling time (from the step until the
    response stays within 2 % of the step size around r1, the crossing interpolated), steady-state error
    (|r1 - mean of y over the last 10 % of the rows|) of the response y on rows t (t[0]: the step)."""
    z = (y - r0) / (r1 - r0)
    outside = np.flatnonzero(~(np.abs(z - 1.0) <= SETTLING_BAND))
    if not outside.size:
        settling = 0.0
    elif outside[-1] == len(z) - 1:
        settling = math.nan  # not settled by the end of the step
    else:
        i = int(outside[-1])
        edge = 1.0 + math.copysign(SETTLING_BAND, z[i] - 1.0)
        settling = float(t[i] + (edge - z[i]) / (z[i + 1] - z[i]) * (t[i + 1] - t[i]) - t[0])
    tail = y[-max(1, len(y) // 10):]
    return {"rise_time_s": _first_crossing(t, z, 0.9) - _first_crossing(t, z, 0.1),
            "overshoot_pct": 100.0 * max(0.0, float(np.nanmax(z)) - 1.0),
            "settling_time_s": settling,
            "steady_state_error": abs(r1 - float(np.nanmean(tail)))}


def response_end(k: int, end: int, rows: int, preview: int) -> int:
    """The end of the rows that show the response to the step at row k: `end`, the next change of the
    reference, less the rows a controller that previews `preview` rows (t_j .. t_j + (preview - 1) h) may already
    have spent on that change: it sees row `end` at step end - preview + 1, and its input then moves the state of
    the next row. A step held to the end of the run is not cut; at least two rows are kept."""
    if end >= rows:
        return end
    return max(k + 2, end - max(preview - 2, 0))


def step_responses(trace: Trace, preview: int = 1) -> dict[str, Any]:
    """Per signal of STEP_SIGNALS with reference steps: their count and the worst of each step measure over
    them (the longest rise and settling time, NaN if one never rose or settled; the largest overshoot and
    steady-state error). Each step's response ends before a controller previewing `preview` reference rows could
    act on the next change (`response_end`)."""
    t = trace.time
    out: dict[str, Any] = {}
    for signal in STEP_SIGNALS:
        ref, y = trace[f"{signal}_ref"], trace[signal]
        found = [step_response(t[k:stop], y[k:stop], float(ref[k - 1]), float(ref[k]))
                 for k, end in reference_steps(t, ref) for stop in [response_end(k, end, len(t), preview)]]
        if not found:
            continue
        out[f"{signal}_steps"] = len(found)
        for name in ("rise_time_s", "overshoot_pct", "settling_time_s", "steady_state_error"):
            values = np.array([s[name] for s in found])
            out[f"{signal}_{name}"] = float(np.max(values)) if not np.isnan(values).any() else math.nan
    return out


# ------------------------------------------------------------------------------------------------ metrics

def heading_drift(t: np.ndarray, x: np.ndarray, y: np.ndarray, psi: np.ndarray,
                  omega_ref: np.ndarray) -> dict[str, float]:
    """How far a run drifts from its first heading: the signed distance of each position from the line through
    the first one along psi_0, and the last heading against psi_0 plus the reference yaw rate's integral (held
    over each step). NaN where a value is not finite (no reference yaw rate: no heading error)."""
    nan = float("nan")
    if not len(t) or not np.isfinite([x[0], y[0], psi[0]]).all():
        return dict.fromkeys(("final_lateral_offset_m", "max_abs_lateral_offset_m", "final_heading_error_rad"), nan)
    offset = np.abs(np.cos(psi[0]) * (y - y[0]) - np.sin(psi[0]) * (x - x[0]))
    turned = float(np.sum(omega_ref[:-1] * np.diff(t)))
    return {"final_lateral_offset_m": float(offset[-1]) if np.isfinite(offset[-1]) else nan,
            "max_abs_lateral_offset_m": _extreme(offset, np.max),
            "final_heading_error_rad": abs(float(psi[-1] - psi[0] - turned)) if math.isfinite(turned) else nan}


def compute_metrics(trace: Trace, *, evaluate_from: float = 0.0, wall_time_s: float | None = None,
                    step: float | None = None, preview: int = 1, vehicle: Vehicle | None = None,
                    flags: Mapping[str, str] | None = None) -> dict[str, Any]:
    """All metrics that apply to this trace (NaN where a quantity is absent, e.g. no reference); `preview`: the
    reference rows the controller saw per step (its step responses end before it could see the next change);
    `vehicle`: the bounds the input, rate and envelope counts check (default BARC's) at `step` (default: the
    trace's step); `flags`: flag column -> the metric counting its steps (the blocks' declared `info_columns`,
    `testbench.columns.counted`), for the columns the trace has."""
    t = trace.time
    vehicle = vehicle or Vehicle()
    u_min, u_max, x_min, x_max = vehicle.u_min, vehicle.u_max, vehicle.x_min, vehicle.x_max
    du_max = vehicle.du_max(step if step is not None else step_of(t))
    win = t >= evaluate_from - 1e-9
    u = np.column_stack([trace["delta"], trace["a"]])
    m: dict[str, Any] = {
        "rmse_vx": rms((trace["vx"] - trace["vx_ref"])[win]),
        "rmse_omega": rms((trace["omega"] - trace["omega_ref"])[win]),
        "rmse_vx_hat": rms((trace["vx_hat"] - trace["vx"])[win]),
        "rmse_vy_hat": rms((trace["vy_hat"] - trace["vy"])[win]),
        "rmse_omega_hat": rms((trace["omega_hat"] - trace["omega"])[win]),
        "rmse_vx_meas": rms((trace["vx_meas"] - trace["vx"])[win]),
        "rmse_omega_meas": rms((trace["omega_meas"] - trace["omega"])[win]),
        "steady_error_vx": steady_error(t, trace["vx"], trace["vx_ref"], win),
        "input_violations": int(np.sum(np.any((u < u_min - BOUND_TOL) | (u > u_max + BOUND_TOL), axis=1))),
        "rate_violations": int(np.sum(np.any(np.abs(np.diff(u, axis=0)) > du_max + BOUND_TOL, axis=1))),
        "ctrl_time_ms_median": _ms(trace["ctrl_time_s"], 50),
        "ctrl_time_ms_p99": _ms(trace["ctrl_time_s"], 99),
        "est_time_ms_median": _ms(trace["est_time_s"], 50),
        "est_time_ms_p99": _ms(trace["est_time_s"], 99),
        "steps": len(trace),
        "min_vx": _extreme(trace["vx"], np.min),
        "max_vx": _extreme(trace["vx"], np.max),
        "max_abs_vy": _extreme(np.abs(trace["vy"]), np.max),
        "max_abs_omega": _extreme(np.abs(trace["omega"]), np.max),
    }
    path = np.hypot(np.diff(trace["X"]), np.diff(trace["Y"]))
    if len(trace) and np.isfinite(path).all():
        m["distance_m"] = float(np.sum(path))
    m.update(heading_drift(t, trace["X"], trace["Y"], trace["psi"], trace["omega_ref"]))
    for sig in ("vx", "omega"):
        meas = m[f"rmse_{sig}_meas"]
        m[f"{sig}_hat_over_meas"] = m[f"rmse_{sig}_hat"] / meas if meas > 0 else float("nan")
    est = np.column_stack([trace["vx_hat"], trace["vy_hat"], trace["omega_hat"]])
    model_based = ~(trace["est_low_speed"] == 1.0) if "est_low_speed" in trace else True  # not the kinematic steps
    with np.errstate(invalid="ignore"):
        m["estimate_outside_envelope"] = int(np.sum(np.any((est < x_min - BOUND_TOL) | (est > x_max + BOUND_TOL),
                                                           axis=1) & model_based))
    m["max_abs_vy_hat_error"] = _extreme(np.abs(trace["vy_hat"] - trace["vy"])[win], np.max)
    for column, name in (flags or {}).items():
        if column in trace:
            m[name] = int(np.nansum(trace[column]))
    m.update(step_responses(trace, preview))
    if wall_time_s is not None:
        m["wall_time_s"] = float(wall_time_s)
        if step is not None and wall_time_s > 0:
            m["realtime_factor"] = len(trace) * step / wall_time_s
    return m


# ------------------------------------------------------------------------------------------------ criteria

@dataclass(frozen=True)
class Window:
    """The rows a windowed criterion looks at: from <= t <= to (s), and the planner mode (by name), if given."""

    start: float | None = None
    end: float | None = None
    mode: str | None = None

    def label(self) -> str:
        """'racing, 5..20 s' (the parts given; an open end as '…')."""
        span = "" if self.start is None and self.end is None else (
            f"{'' if self.start is None else f'{self.start:g}'}..{'' if self.end is None else f'{self.end:g}'} s")
        return ", ".join(p for p in (self.mode, span) if p)

    def rows(self, trace: Trace, modes: Sequence[str] = ()) -> np.ndarray:
        """The window's rows of `trace`; `modes` names the values of its `mode` column (0, 1, ...)."""
        t = trace.time
        keep = np.ones(len(t), dtype=bool)
        if self.start is not None:
            keep &= t >= self.start - 1e-9
        if self.end is not None:
            keep &= t <= self.end + 1e-9
        if self.mode is not None:
            mode = trace["mode"] if "mode" in trace else np.full(len(t), np.nan)
            keep &= mode == float(list(modes).index(self.mode))
        return keep


@dataclass(frozen=True)
class Criterion:
    """`metric` within `bounds` ({"max": x} and/or {"min": x}), on the whole run or on a `window` of it."""

    metric: str
    bounds: Mapping[str, float]
    window: Window | None = None

    @property
    def key(self) -> str:
        """The name its value is recorded under: the metric, or `metric[window]` (`rmse_vx[racing, 5..20 s]`)."""
        return self.metric if self.window is None else f"{self.metric}[{self.window.label()}]"


def parse_criteria(criteria: Mapping[str, Any]) -> list[Criterion]:
    """The scenario's `criteria`: metric -> {max, min, from, to, mode} or a list of such (one per window)."""
    out = []
    for metric, spec in criteria.items():
        for item in spec if isinstance(spec, list) else [spec]:
            bounds = {k: float(item[k]) for k in ("max", "min") if k in item}
            windowed = any(k in item for k in ("from", "to", "mode"))
            window = Window(item.get("from"), item.get("to"), item.get("mode")) if windowed else None
            out.append(Criterion(metric, bounds, window))
    return out


OPS = {"max": ("<=", lambda v, lim: v <= lim), "min": (">=", lambda v, lim: v >= lim)}


def check_criteria(metrics: Mapping[str, Any], criteria: Mapping[str, Any] | Sequence[Criterion]) -> list[Check]:
    """One check per bound, on the value recorded under each criterion's key; a missing or NaN metric fails."""
    checks = []
    for criterion in parse_criteria(criteria) if isinstance(criteria, Mapping) else criteria:
        value = metrics.get(criterion.key)
        for key, limit in criterion.bounds.items():
            op, test = OPS[key]
            ok = isinstance(value, (int, float)) and bool(np.isfinite(value)) and bool(test(value, limit))
            checks.append(Check(criterion.key, op, limit, value, ok))
    return checks
