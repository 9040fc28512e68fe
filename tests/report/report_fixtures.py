"""FIXTURE DATA for the report tests: a results folder built from real BARC simulations, not by the runner.

Each scenario drives `testbench.plant.barc.BarcPlant` at the 1/30 s step with a simple input law (open-loop
manoeuvre, PI speed/yaw tracking with a model-based vy observer, path following on a circle that ends in a
plant error), records the trace columns of docs/results.md and writes metrics.json / summary.json in the runner's
format. The plant uses 4 RK4 sub-steps per step (instead of 34) to keep the fixture fast.

Besides single scenarios the folder holds what the report aggregates:
- a comparison group: the two PI scenarios (inexact and exact observer model) share a `group`;
- a baseline: the exact-observer run is checked by `testbench.baseline.compare` against the inexact-observer
  run as its accepted trace (as if the observer model had changed since), copied beside it as baseline.csv:
  vy_hat regresses, the other signals stay inside their tolerance;
- a track run: the circle scenario has track.csv, laps, the planner-like columns `ey`, `s`, `mode` (racing
  after 40 % of the run, faster) and an `mpc_failed` flag on the steps where its command was clipped;
- a sweep of 6 short PI runs (`sweep` metadata as `testbench.scenario.expand` writes it) over the observer's
  tyre-force parameter d and a speed profile with a name that needs escaping.

Run as a script to build a folder by hand: `python tests/report/report_fixtures.py OUT [--duration 120]`.
"""
from __future__ import annotations

import argparse
import itertools
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from testbench.envelope import BOUND_TOL, DU_MAX, PAPER_NOISE_VARIANCE, STEP, U_MAX, U_MIN
from testbench.baseline import BaselineSettings, compare
from testbench.plant.barc import BarcParameters, BarcPlant, PlantError, rk4_step
from testbench.trace import Trace

COLUMNS = ("time", "vx", "vy", "omega", "X", "Y", "psi", "vx_meas", "omega_meas", "vx_hat", "vy_hat", "omega_hat",
           "vx_ref", "omega_ref", "delta", "a", "ctrl_time_s", "est_time_s", "ey", "s", "mode", "mpc_failed",
           "kf_failed")
PARAMS = BarcParameters().with_values({"max_internal_step": STEP / 4})
OBSERVER = PARAMS.with_values({"max_internal_step": STEP / 2})
"""The observer's model: the plant's equations with 2 RK4 sub-steps per sample (cheaper than the plant's 4,
still close to exact: h * 37 1/s, the fastest lateral mode at 1 m/s, is 0.6 per sub-step)."""
RADIUS, HALF_WIDTH = 1.5, 0.45  # not the report's default 0.4: metrics say it
ESCAPE_NAME = "<script>alert(1)</script>"
"""A scenario name that must come out escaped (it has no folder: '/' cannot be in a directory name)."""
GROUP = 'observer <model> & "d"'
"""The comparison group of the two PI scenarios (a name that must come out escaped)."""
SWEEP_BASE = "sweep_observer_d"
SWEEP_GRID = {"estimator.d": [6.5, 7.76, 9.0], "reference.profile": ["slow", '<fast> & "q"']}
SWEEP_LIMIT = ("rmse_vy_hat", "<=", 0.002)

Law = Callable[[float, dict[str, float], np.ndarray, np.ndarray], tuple[np.ndarray, dict[str, float]]]


def _limit(u: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
    """Clip an input to the rate bounds around u_prev and to the input bounds."""
    return np.clip(np.clip(u, u_prev - DU_MAX, u_prev + DU_MAX), U_MIN, U_MAX)


def _open_loop(t: float, s: dict, x_hat: np.ndarray, u_prev: np.ndarray):
    """Steering steps of +-0.06 rad every 5 s (deliberately faster than the rate bound), slow throttle wave."""
    delta = 0.06 * (1 if int(t // 5) % 2 else -1) * (t >= 5)
    a = PARAMS.mu * PARAMS.g + 0.06 + 0.2 * np.sin(2 * np.pi * t / 30)
    return np.array([delta, a]), {"vx_ref": np.nan, "omega_ref": np.nan}


class _Pi:
    """PI speed control with friction feed-forward and kinematic yaw-rate steering plus P feedback."""

    def __init__(self, speed_offset: float = 0.0) -> None:
        self.integral, self.speed_offset = 0.0, speed_offset

    def __call__(self, t: float, s: dict, x_hat: np.ndarray, u_prev: np.ndarray):
        vx_ref = 1.0 + self.speed_offset + 0.5 * min(int(t // 20), 2) + (0.4 if t >= 85 else 0.0)
        omega_ref = (0.8 if t < 85 else 1.4) * np.sin(2 * np.pi * t / 12)
        err = vx_ref - x_hat[0]
        self.integral += err * STEP
        a = PARAMS.mu * PARAMS.g + 2.0 * err + 0.5 * self.integral
        delta = omega_ref * (PARAMS.lf + PARAMS.lr) / max(x_hat[0], 0.3) + 0.1 * (omega_ref - x_hat[2])
        return _limit(np.array([delta, a]), u_prev), {"vx_ref": vx_ref, "omega_ref": omega_ref}


class _Circle:
    """Path following on a circle of radius RADIUS (centre (0, RADIUS)) at 1.2 m/s, 1.5 m/s in racing mode
    (from `race_at` on), then full braking; at rest its steering law divides by zero (NaN: the plant refuses it).
    Columns like the racing planner's: ey, s (arc length in the lap),
    mode; mpc_failed marks the steps whose command the rate or input bounds clipped."""

    def __init__(self, race_at: float, brake_at: float) -> None:
        self.race_at, self.brake_at, self.integral = race_at, brake_at, 0.0

    def __call__(self, t: float, s: dict, x_hat: np.ndarray, u_prev: np.ndarray):
        dx, dy = s["X"], s["Y"] - RADIUS
        theta = np.arctan2(dy, dx)
        ey = np.hypot(dx, dy) - RADIUS
        epsi = (s["psi"] - theta - np.pi / 2 + np.pi) % (2 * np.pi) - np.pi
        racing = t >= self.race_at
        vx_ref = (1.5 if racing else 1.2) if t < self.brake_at else 0.0
        err = vx_ref - s["vx"]
        self.integral += err * STEP
        a = PARAMS.mu * PARAMS.g + 2.0 * err + 0.5 * self.integral if t < self.brake_at else U_MIN[1]
        delta = np.arctan((PARAMS.lf + PARAMS.lr) / RADIUS) + 0.8 * ey - 1.0 * epsi
        if s["vx"] == 0.0:
            delta = np.nan
        u = np.array([delta, a])
        limited = _limit(u, u_prev)
        return limited, {"vx_ref": vx_ref, "omega_ref": vx_ref / RADIUS, "ey": ey,
                         "s": RADIUS * ((theta + np.pi / 2) % (2 * np.pi)), "mode": float(racing),
                         "mpc_failed": float(np.any(limited != u))}


def _simulate(law: Law, duration: float, observer: BarcParameters | None,
              seed: int) -> tuple[dict[str, np.ndarray], str | None]:
    """Run the closed (or open) loop; returns the trace columns and the plant error message, if any.

    observer: the model parameters of the vy observer (None: the law sees the true state, no estimator).
    """
    rng = np.random.default_rng(seed)
    std = np.sqrt([PAPER_NOISE_VARIANCE["vx"], PAPER_NOISE_VARIANCE["omega"]])
    plant = BarcPlant(PARAMS, {"vx": 1.0})
    n = round(duration / STEP)
    rows = np.full((n, len(COLUMNS)), np.nan)
    col = {c: i for i, c in enumerate(COLUMNS)}
    u_prev, y_prev, vy_hat, error = np.array([0.0, 0.0]), None, 0.0, None
    for k in range(n):
        t = k * STEP
        s = plant.outputs()
        y = np.array([s["vx"], s["omega"]]) + std * rng.standard_normal(2)
        t0 = time.perf_counter()
        if observer is not None:
            # reduced-order observer: vy predicted by the model from the last measured vx, omega and input
            if y_prev is not None:
                vy_hat = rk4_step(np.array([y_prev[0], vy_hat, y_prev[1]]), u_prev, STEP, observer)[1]
            x_hat, y_prev = np.array([y[0], vy_hat, y[1]]), y
        else:
            x_hat = np.array([s["vx"], s["vy"], s["omega"]])
        t1 = time.perf_counter()
        u, extra = law(t, s, x_hat, u_prev)
        t2 = time.perf_counter()
        row = rows[k]
        row[[col[c] for c in ("time", "vx", "vy", "omega", "X", "Y", "psi")]] = [t, *s.values()]
        row[[col["vx_meas"], col["omega_meas"]]] = y
        if observer is not None:
            row[[col["vx_hat"], col["vy_hat"], col["omega_hat"]]] = x_hat
            row[col["est_time_s"]] = t1 - t0
            row[col["kf_failed"]] = 0.0  # the observer never falls back: an all-zero flag is not plotted
        row[[col["delta"], col["a"]]] = u
        row[col["ctrl_time_s"]] = t2 - t1
        for name, value in extra.items():
            row[col[name]] = value
        try:
            plant.do_step(t, STEP, u)
        except PlantError as exc:
            rows, error = rows[: k + 1], f"PlantError: {exc}"
            break
        u_prev = u
    return {c: rows[:, i] for c, i in col.items()}, error


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    d = a - b
    d = d[np.isfinite(d)]
    return float(np.sqrt(np.mean(d**2))) if d.size else float("nan")


def _metrics(tr: dict[str, np.ndarray], wall: float) -> dict:
    u = np.column_stack([tr["delta"], tr["a"]])
    du = np.diff(u, axis=0)
    ms = {k: tr[f"{k}_time_s"][np.isfinite(tr[f"{k}_time_s"])] * 1e3 for k in ("ctrl", "est")}
    m = {
        "rmse_vx": _rmse(tr["vx"], tr["vx_ref"]),
        "rmse_omega": _rmse(tr["omega"], tr["omega_ref"]),
        "rmse_vy_hat": _rmse(tr["vy_hat"], tr["vy"]),
        "input_violations": int(np.any((u < U_MIN - BOUND_TOL) | (u > U_MAX + BOUND_TOL), axis=1).sum()),
        "rate_violations": int(np.any(np.abs(du) > DU_MAX + BOUND_TOL, axis=1).sum()),
        "wall_time_s": wall,
        "realtime_factor": len(tr["time"]) * STEP / wall,
    }
    for k, v in ms.items():
        m[f"{k}_time_ms_median"] = float(np.median(v)) if v.size else None
        m[f"{k}_time_ms_p99"] = float(np.percentile(v, 99)) if v.size else None
    if np.isfinite(tr["ey"]).any():
        theta = np.unwrap(np.arctan2(tr["Y"] - RADIUS, tr["X"]))
        turns = np.arange(1, int((theta[-1] - theta[0]) // (2 * np.pi)) + 1)
        laps = np.searchsorted(theta - theta[0], 2 * np.pi * turns)
        m["lap_times_s"] = np.diff(np.concatenate([[0.0], tr["time"][laps]])).round(4).tolist()
        m["max_abs_ey"] = float(np.nanmax(np.abs(tr["ey"])))
        m["track_violations"] = int((np.abs(tr["ey"]) > HALF_WIDTH).sum())
        m["track_half_width"] = HALF_WIDTH
    for flag, name in (("mpc_failed", "mpc_failures"), ("kf_failed", "kf_failures")):
        if np.isfinite(tr[flag]).any():
            m[name] = int(np.nansum(tr[flag]))
    return m


def _checks(metrics: dict, limits: list[tuple[str, str, float]]) -> list[dict]:
    ops = {"<=": np.less_equal, ">=": np.greater_equal}
    return [{"metric": k, "op": op, "limit": lim, "value": metrics[k], "passed": bool(ops[op](metrics[k], lim))}
            for k, op, lim in limits]


def _write_track(folder: Path) -> None:
    phi = np.linspace(-np.pi / 2, 1.5 * np.pi, 241)
    cols = {}
    for suffix, r in (("", RADIUS), ("_left", RADIUS - HALF_WIDTH), ("_right", RADIUS + HALF_WIDTH)):
        cols[f"X{suffix}"], cols[f"Y{suffix}"] = r * np.cos(phi), RADIUS + r * np.sin(phi)
    np.savetxt(folder / "track.csv", np.column_stack(list(cols.values())), delimiter=",", header=",".join(cols),
               comments="", fmt="%.6g")


@dataclass
class _Spec:
    """One fixture scenario: its input law, observer model, checks and the metadata a runner would record."""

    name: str
    law: Law
    observer: BarcParameters | None
    checks: list[tuple[str, str, float]]
    description: str
    tags: list[str]
    controller: str
    reference: str
    track: bool = False
    group: str | None = None
    sweep: dict | None = None


def _specs(duration: float) -> list[_Spec]:
    return [
        _Spec("open_loop_steering_steps", _open_loop, None, [("input_violations", "<=", 0)],
              "Open-loop steering steps and a throttle wave.", ["open-loop", "manoeuvre"], "open-loop", "steps"),
        _Spec("pi_tracking_observer", _Pi(), OBSERVER.with_values({"d": 7.0}),
              [("rmse_vx", "<=", 0.2), ("rmse_omega", "<=", 1e-3), ("rate_violations", "<=", 0)],
              "PI speed/yaw tracking, racing mode after 85 s, vy observer with a 10 % tyre-force error.",
              ["closed-loop", "estimator"], "pi", "profile", group=GROUP),
        _Spec('circle <b>laps & "quotes"', _Circle(race_at=0.4 * duration, brake_at=0.8 * duration), None,
              [("track_violations", "<=", 0)],
              "Path following on a circle, faster in racing mode, then full braking until the law fails at rest "
              "<i>with an error</i>.", ["track", "<tag>"], "circle-follow", "circle", track=True),
        _Spec("pi_tracking_exact_observer", _Pi(), OBSERVER, [("rmse_vx", "<=", 0.5)],
              "Same as pi_tracking_observer with the exact model in the observer.", ["closed-loop"], "pi", "profile",
              group=GROUP),
    ]


def _sweep_specs() -> list[_Spec]:
    """The runs of the sweep, in the order and with the metadata of `testbench.scenario.expand`."""
    points = [dict(zip(SWEEP_GRID, values)) for values in itertools.product(*SWEEP_GRID.values())]
    return [
        _Spec(f"{SWEEP_BASE}--{i:03d}", _Pi(speed_offset=0.0 if p["reference.profile"] == "slow" else 0.6),
              OBSERVER.with_values({"d": p["estimator.d"]}), [SWEEP_LIMIT],
              "PI tracking with the vy observer's tyre-force parameter d swept around the plant's 7.76 N.",
              ["sweep"], "pi", "profile", group="sweep runs are compared in their sweep",
              sweep={"base": SWEEP_BASE, "index": i, "point": p, "repetition": 0})
        for i, p in enumerate(points)
    ]


def _run(out: Path, spec: _Spec, duration: float, seed: int) -> tuple[dict, dict[str, np.ndarray]]:
    """Simulate one spec, write its trace.csv (and track.csv) and metrics.json; returns (record, trace)."""
    folder = out / spec.name
    folder.mkdir(exist_ok=True)
    t0 = time.perf_counter()
    trace, error = _simulate(spec.law, duration, spec.observer, seed)
    wall = time.perf_counter() - t0
    _write_csv(folder / "trace.csv", trace)
    if spec.track:
        _write_track(folder)
    metrics = _metrics(trace, wall)
    checks = _checks(metrics, spec.checks)
    status = "error" if error else ("passed" if all(c["passed"] for c in checks) else "failed")
    if error:  # an absolute path, as a runner's message may hold: the report must not show it
        error += f"\n  while stepping {folder.resolve() / 'trace.csv'}"
    rec = {"scenario": spec.name, "status": status, "error": error, "metrics": metrics, "checks": checks,
           "description": spec.description, "tags": spec.tags, "group": spec.group, "plant": "BARC.fmu",
           "estimator": "vy-observer" if spec.observer else "none", "controller": spec.controller,
           "reference": spec.reference, "duration": duration, "step": STEP, "seed": seed, "sweep": spec.sweep}
    (folder / "metrics.json").write_text(json.dumps(rec, indent=1))
    return rec, trace


def _write_csv(path: Path, trace: dict[str, np.ndarray]) -> None:
    np.savetxt(path, np.column_stack([trace[c] for c in COLUMNS]), delimiter=",", header=",".join(COLUMNS),
               comments="", fmt="%.9g")


def _check_baseline(out: Path, rec: dict, trace: dict, accepted: dict) -> None:
    """What the runner's `--baseline` does: real baseline checks, status update, baseline.csv beside the trace."""
    rec["checks"] += [c.to_json() for c in compare(Trace(trace), Trace(accepted), BaselineSettings.from_scenario(None),
                                                     STEP)]
    if rec["status"] == "passed" and not all(c["passed"] for c in rec["checks"]):
        rec["status"] = "failed"
    _write_csv(out / rec["scenario"] / "baseline.csv", accepted)
    (out / rec["scenario"] / "metrics.json").write_text(json.dumps(rec, indent=1))


def build_results(out: Path, duration: float = 120.0) -> list[dict]:
    """Write a results folder (4 simulated scenarios, 1 that errors before running, a sweep of 6 runs of
    duration / 6) and return summary.json."""
    out.mkdir(parents=True, exist_ok=True)
    runs = {spec.name: _run(out, spec, duration, seed) for seed, spec in enumerate(_specs(duration))}
    _check_baseline(out, *runs["pi_tracking_exact_observer"], accepted=runs["pi_tracking_observer"][1])
    summary = [rec for rec, _ in runs.values()]
    summary.append({"scenario": ESCAPE_NAME, "status": "error", "error": "scenario failed to load: <img src=x>",
                    "metrics": {}, "checks": [], "description": "</script><script>alert(2)</script>",
                    "tags": ["<script>"], "group": None, "plant": "BARC.fmu", "estimator": "", "controller": "",
                    "reference": "", "duration": None, "step": STEP, "sweep": None})
    summary += [_run(out, spec, duration / 6, 100 + i)[0] for i, spec in enumerate(_sweep_specs())]
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--duration", type=float, default=120.0)
    args = parser.parse_args()
    build_results(args.out, args.duration)
    print(args.out)
