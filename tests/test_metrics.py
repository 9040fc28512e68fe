"""Metrics and criteria against hand-computed values on a small synthetic trace."""
from __future__ import annotations

import numpy as np
import pytest

from testbench.metrics import check_criteria, compute_metrics
from testbench.trace import COLUMNS, Trace


def trace(**cols):
    n = len(next(iter(cols.values())))
    base = {k: np.full(n, np.nan) for k in COLUMNS}
    base["time"] = np.arange(n) / 30
    base.update({k: np.asarray(v, float) for k, v in cols.items()})
    return Trace(base)


def test_tracking_errors_and_window():
    tr = trace(vx=[1, 1, 1, 2], vx_ref=[0, 1, 1, 1], omega=[0, 0, 0, 0], omega_ref=[0, 0.3, 0.4, np.nan])
    m = compute_metrics(tr)
    assert m["rmse_vx"] == pytest.approx(np.sqrt(2 / 4))
    assert m["rmse_omega"] == pytest.approx(np.sqrt((0.09 + 0.16) / 3))  # NaN references do not count
    late = compute_metrics(tr, evaluate_from=1 / 30)
    assert late["rmse_vx"] == pytest.approx(np.sqrt(1 / 3))


def test_violations_count_steps():
    delta = [0.0, 0.05, 0.11, 0.249, 0.2491, 0.2]
    a = [0.0, 0.5, 1.0, 4.0, 4.0, 4.2]
    m = compute_metrics(trace(delta=delta, a=a))
    assert m["input_violations"] == 2  # 0.2491 rad, 4.2 m/s^2
    assert m["rate_violations"] == 2  # 0.05 -> 0.11 (0.06 rad), 0.11 -> 0.249 (0.139 rad)


def test_timing_estimates_and_failures():
    n = 200
    tr = trace(ctrl_time_s=np.linspace(1e-4, 2e-4, n), vy=np.zeros(n), vy_hat=np.full(n, 0.01))
    base = {k: tr[k] for k in tr.columns}
    base["mpc_failed"] = np.r_[np.ones(3), np.zeros(n - 3)]
    m = compute_metrics(Trace(base), wall_time_s=2.0, step=1 / 30)
    assert m["ctrl_time_ms_median"] == pytest.approx(0.15)
    assert m["rmse_vy_hat"] == pytest.approx(0.01) and m["max_abs_vy_hat_error"] == pytest.approx(0.01)
    assert m["mpc_failures"] == 3 and "mhe_failures" not in m
    assert m["realtime_factor"] == pytest.approx(n / 30 / 2.0)
    assert np.isnan(m["est_time_ms_median"])


def test_criteria_checks():
    checks = check_criteria({"rmse_vx": 0.04, "rate_violations": 0, "rmse_omega": float("nan")},
                            {"rmse_vx": {"max": 0.05, "min": 0.045}, "rate_violations": {"max": 0},
                             "rmse_omega": {"max": 1.0}, "max_abs_ey": {"max": 0.4}})
    assert [(c.metric, c.op, c.passed) for c in checks] == [
        ("rmse_vx", "<=", True), ("rmse_vx", ">=", False), ("rate_violations", "<=", True),
        ("rmse_omega", "<=", False), ("max_abs_ey", "<=", False)]


def test_trace_csv_round_trip(tmp_path):
    tr = trace(vx=[1.0, 1.0 + 1e-15, np.nan], delta=[0.1, 0.2, 0.3])
    tr.to_csv(tmp_path / "t.csv")
    back = Trace.from_csv(tmp_path / "t.csv")
    assert back.columns == tr.columns
    for k in tr.columns:
        np.testing.assert_array_equal(back[k], tr[k])


def test_estimate_outside_the_envelope_counts_steps():
    tr = trace(vx_hat=[1.0, 2.8, 1.0, np.nan], vy_hat=[0.0, 0.0, -0.13, 0.0], omega_hat=[0.0, 0.0, 0.0, 0.0])
    assert compute_metrics(tr)["estimate_outside_envelope"] == 2
