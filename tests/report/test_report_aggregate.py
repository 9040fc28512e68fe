"""The numbers of the aggregate views (testbench.report.aggregate) against numpy and by their definitions."""
from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from testbench.report.aggregate import (
    KeyMetric,
    best_mask,
    distribution,
    metric_value,
    present,
    worst_index,
    worst_value,
)

from testbench.results import Check, RunRecord, Status

LOW, HIGH = KeyMetric("rmse", "rmse"), KeyMetric("speed", "speed", higher_is_better=True)


def rec(metrics=None, checks=()):
    return RunRecord("r", Status.PASSED, metrics=metrics or {},
                     checks=[Check(c["metric"], "<=", 1.0, c["value"], True) for c in checks])


@settings(max_examples=80, deadline=None)
@given(arrays(np.float64, st.integers(0, 300), elements=st.floats(-1e6, 1e6) | st.just(math.nan)))
def test_distribution_equals_numpy_on_the_finite_values(v):
    d = distribution(v)
    fin = v[np.isfinite(v)]
    assert d["n"] == fin.size
    if not fin.size:
        assert all(math.isnan(d[k]) for k in ("min", "median", "p90", "max"))
        return
    assert (d["min"], d["median"], d["p90"], d["max"]) == (np.min(fin), np.median(fin), np.percentile(fin, 90),
                                                           np.max(fin))


def test_worst_and_best_follow_the_direction_of_the_metric():
    v = [0.3, math.nan, 0.9, 0.1, 0.9]
    assert worst_index(v, LOW) == 2 and worst_value(v, LOW) == 0.9  # first of the tied worst
    assert worst_index(v, HIGH) == 3 and worst_value(v, HIGH) == 0.1
    assert best_mask(v, LOW).tolist() == [False, False, False, True, False]
    assert best_mask(v, HIGH).tolist() == [False, False, True, False, True]  # ties are all best
    assert worst_index([0, 0, 0], LOW) is None and not best_mask([0, 0, 0], LOW).any()  # nobody stands out
    assert worst_index([math.nan] * 3, LOW) is None and math.isnan(worst_value([], LOW))
    assert worst_index([1.0, math.inf], LOW) == 1  # a baseline that could not be compared is the worst
    assert not best_mask([2.0, math.nan], LOW).any()  # one value: nothing to compare


def test_derived_metrics():
    laps = rec({"lap_times_s": [7.5, 6.25, None, 7.0]})
    assert metric_value(laps, "best_lap_s") == 6.25
    assert metric_value(rec({"best_lap_s": 6.0, "lap_times_s": [5.0]}), "best_lap_s") == 6.0  # its own
    assert math.isnan(metric_value(rec({"lap_times_s": []}), "best_lap_s"))
    checks = [{"metric": "rmse_vx", "value": 9.0}, {"metric": "baseline_vx", "value": 0.2},
              {"metric": "baseline_vy_hat", "value": 3.1}]
    assert metric_value(rec(checks=checks), "baseline_worst") == 3.1
    assert metric_value(rec(checks=[{"metric": "baseline", "value": None}]), "baseline_worst") == math.inf
    assert math.isnan(metric_value(rec(checks=checks[:1]), "baseline_worst"))
    assert math.isnan(metric_value(rec({"rmse_vx": "n/a", "input_violations": True}), "rmse_vx"))
    assert math.isnan(metric_value(rec({"input_violations": True}), "input_violations"))


def test_present_lists_the_metrics_some_record_has():
    records = [rec({"rmse_vx": 0.1, "rmse_omega": None}), rec({"mpc_failures": 0})]
    assert [m.name for m in present(records)] == ["rmse_vx", "mpc_failures"]
    assert [m.name for m in present([])] == []
