"""Metrics of a trace (the names are part of the result-file contract, docs/results.md) and the pass criteria."""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from testbench.envelope import BOUND_TOL, DU_MAX, U_MAX, U_MIN, X_MAX, X_MIN
from testbench.results import Check
from testbench.trace import Trace

KNOWN_METRICS = {
    "rmse_vx": "RMS of vx - vx_ref [m/s] (steps from evaluate_from on)",
    "rmse_omega": "RMS of omega - omega_ref [rad/s]",
    "rmse_vx_hat": "RMS of vx_hat - vx [m/s]",
    "rmse_vy_hat": "RMS of vy_hat - vy [m/s]",
    "rmse_omega_hat": "RMS of omega_hat - omega [rad/s]",
    "max_abs_vy_hat_error": "largest |vy_hat - vy| [m/s]",
    "estimate_outside_envelope": "steps with an estimate (vx_hat, vy_hat, omega_hat) outside the state envelope X_d",
    "input_violations": "steps with delta or a outside the input bounds",
    "rate_violations": "steps whose input change from the previous step exceeds the rate bounds",
    "ctrl_time_ms_median": "median controller wall time per step [ms]",
    "ctrl_time_ms_p99": "99th percentile of the controller wall time per step [ms]",
    "est_time_ms_median": "median estimator wall time per step [ms]",
    "est_time_ms_p99": "99th percentile of the estimator wall time per step [ms]",
    "mpc_failures": "steps on which the MPC fell back (solver failure)",
    "mhe_failures": "steps on which the MHE fell back (solver failure)",
    "kf_failures": "steps on which the EKF/UKF fell back (rejected measurement or numerical failure)",
    "ctrl_low_speed_steps": "steps the PI law drove below the controller model's envelope (low-speed handover)",
    "est_low_speed_steps": "steps with the kinematic estimate below the estimator model's envelope",
    "stop_time_s": "time the run ended on its stop_when condition [s] (NaN: it ran its duration)",
    "lap_times_s": "times of the completed laps [s] (list)",
    "best_lap_s": "shortest completed lap [s]",
    "max_abs_ey": "largest |lateral error| to the track centre line [m]",
    "track_half_width": "half width of the track [m]",
    "rmse_vx_racing": "RMS of vx - vx_ref in racing mode [m/s]",
    "rmse_omega_racing": "RMS of omega - omega_ref in racing mode [rad/s]",
    "rmse_vx_cruise": "RMS of vx - vx_ref in cruise mode [m/s]",
    "rmse_omega_cruise": "RMS of omega - omega_ref in cruise mode [rad/s]",
    "track_violations": "steps with |lateral error| beyond the track half width",
    "min_vx": "smallest true vx [m/s]",
    "max_vx": "largest true vx [m/s]",
    "max_abs_vy": "largest true |vy| [m/s]",
    "max_abs_omega": "largest true |omega| [rad/s]",
    "wall_time_s": "wall time of the run [s]",
    "realtime_factor": "simulated time / wall time",
    "steps": "communication steps simulated",
}


def rms(err: np.ndarray) -> float:
    err = err[np.isfinite(err)]
    return float(np.sqrt(np.mean(err**2))) if err.size else float("nan")


def _ms(values: np.ndarray, q: float) -> float:
    values = values[np.isfinite(values)]
    return float(np.percentile(values, q) * 1e3) if values.size else float("nan")


def _extreme(values: np.ndarray, fn) -> float:
    values = values[np.isfinite(values)]
    return float(fn(values)) if values.size else float("nan")


def compute_metrics(trace: Trace, *, evaluate_from: float = 0.0, wall_time_s: float | None = None,
                    step: float | None = None) -> dict[str, Any]:
    """All metrics that apply to this trace (NaN where a quantity is absent, e.g. no reference)."""
    t = trace.time
    win = t >= evaluate_from - 1e-9
    u = np.column_stack([trace["delta"], trace["a"]])
    m: dict[str, Any] = {
        "rmse_vx": rms((trace["vx"] - trace["vx_ref"])[win]),
        "rmse_omega": rms((trace["omega"] - trace["omega_ref"])[win]),
        "rmse_vx_hat": rms((trace["vx_hat"] - trace["vx"])[win]),
        "rmse_vy_hat": rms((trace["vy_hat"] - trace["vy"])[win]),
        "rmse_omega_hat": rms((trace["omega_hat"] - trace["omega"])[win]),
        "input_violations": int(np.sum(np.any((u < U_MIN - BOUND_TOL) | (u > U_MAX + BOUND_TOL), axis=1))),
        "rate_violations": int(np.sum(np.any(np.abs(np.diff(u, axis=0)) > DU_MAX + BOUND_TOL, axis=1))),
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
    est = np.column_stack([trace["vx_hat"], trace["vy_hat"], trace["omega_hat"]])
    model_based = ~(trace["est_low_speed"] == 1.0) if "est_low_speed" in trace else True  # not the kinematic steps
    with np.errstate(invalid="ignore"):
        m["estimate_outside_envelope"] = int(np.sum(np.any((est < X_MIN - BOUND_TOL) | (est > X_MAX + BOUND_TOL),
                                                           axis=1) & model_based))
    m["max_abs_vy_hat_error"] = _extreme(np.abs(trace["vy_hat"] - trace["vy"])[win], np.max)
    for column, name in (("mpc_failed", "mpc_failures"), ("mhe_failed", "mhe_failures"), ("kf_failed", "kf_failures"),
                         ("ctrl_low_speed", "ctrl_low_speed_steps"), ("est_low_speed", "est_low_speed_steps")):
        if column in trace:
            m[name] = int(np.nansum(trace[column]))
    if wall_time_s is not None:
        m["wall_time_s"] = float(wall_time_s)
        if step is not None and wall_time_s > 0:
            m["realtime_factor"] = len(trace) * step / wall_time_s
    return m


OPS = {"max": ("<=", lambda v, lim: v <= lim), "min": (">=", lambda v, lim: v >= lim)}


def check_criteria(metrics: Mapping[str, Any], criteria: Mapping[str, Mapping[str, float]]) -> list[Check]:
    """One check per bound; a missing or NaN metric fails."""
    checks = []
    for metric, bounds in criteria.items():
        value = metrics.get(metric)
        for key, limit in bounds.items():
            op, test = OPS[key]
            ok = isinstance(value, (int, float)) and bool(np.isfinite(value)) and bool(test(value, limit))
            checks.append(Check(metric, op, limit, value, ok))
    return checks
