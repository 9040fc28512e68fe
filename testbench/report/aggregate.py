"""The numbers behind the report's aggregate views: key metrics, their distribution over a sweep, worst and best.

Pure functions over run records (`testbench.results.RunRecord`); the HTML is built in `suite`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np

from testbench.columns import columns_from_json
from testbench.report.html import Values
from testbench.results import Check, RunRecord

BASELINE_PREFIX = "baseline"
"""Checks added by `testbench.baseline` are named `baseline` (no accepted trace), `baseline_length` and
`baseline_<signal>` (value: worst deviation in units of the tolerance)."""


@dataclass(frozen=True)
class KeyMetric:
    """A metric the aggregate tables show, with its plain-text label, unit and which direction is better."""

    name: str
    label: str
    unit: str = ""
    higher_is_better: bool = False

    def worse(self, a: float, b: float) -> bool:
        """True when value a is strictly worse than value b."""
        return a < b if self.higher_is_better else a > b


KEY_METRICS: tuple[KeyMetric, ...] = (
    KeyMetric("rmse_vx", "RMSE vx", "m/s"),
    KeyMetric("rmse_omega", "RMSE ω", "rad/s"),
    KeyMetric("rmse_vy_hat", "RMSE v̂y", "m/s"),
    KeyMetric("input_violations", "u violations", "steps"),
    KeyMetric("rate_violations", "Δu violations", "steps"),
    KeyMetric("track_violations", "track violations", "steps"),
    KeyMetric("max_abs_ey", "max |ey|", "m"),
    KeyMetric("best_lap_s", "best lap", "s"),
    KeyMetric("ctrl_time_ms_median", "controller median", "ms"),
    KeyMetric("est_time_ms_median", "estimator median", "ms"),
    KeyMetric("mpc_failures", "MPC failures", "steps"),
    KeyMetric("mhe_failures", "MHE failures", "steps"),
    KeyMetric("kf_failures", "KF failures", "steps"),
    KeyMetric("baseline_worst", "baseline deviation", "× tolerance"),
)
"""In display order (`key_metrics` adds the failure counts the blocks declare). `best_lap_s` falls back to the
shortest of `lap_times_s`; `baseline_worst` is derived from the baseline checks (see `metric_value`)."""


_LOWER = KeyMetric("any", "any")
"""A lower-is-better metric (the worst of several values is their max)."""


def _float(value: Any) -> float:
    """A value as float; NaN when missing, null, boolean or not a number."""
    if isinstance(value, bool):
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def baseline_checks(record: RunRecord) -> list[Check]:
    """The checks of a record that compare its trace with the accepted baseline."""
    return [c for c in record.checks if c.metric.startswith(BASELINE_PREFIX)]


def metric_value(record: RunRecord, name: str) -> float:
    """A metric of a record as float (NaN when absent or not a number).

    Derived names: `best_lap_s` is the record's own value or else the shortest finite lap of `lap_times_s`;
    `baseline_worst` is the largest value of its `baseline_<signal>` checks (inf for a missing baseline or a
    length mismatch: the trace cannot be compared at all).
    """
    metrics = record.metrics
    if name == "baseline_worst":
        checks = baseline_checks(record)
        if not checks:
            return math.nan
        values = [_float(c.value) if c.metric not in ("baseline", "baseline_length") else math.inf for c in checks]
        return worst_value(values, _LOWER)
    value = _float(metrics.get(name))
    if name == "best_lap_s" and math.isnan(value):
        laps = [v for v in map(_float, metrics.get("lap_times_s") or []) if math.isfinite(v)]
        value = min(laps) if laps else math.nan
    return value


def key_metrics(records: Iterable[RunRecord]) -> tuple[KeyMetric, ...]:
    """`KEY_METRICS` and, before the baseline deviation, the count of every failure flag the records' blocks
    declare (metrics.json's `columns`) that it does not list."""
    listed = {m.name for m in KEY_METRICS}
    declared: dict[str, KeyMetric] = {}
    for record in records:
        for name, column in (columns_from_json(record.meta.get("columns")) or {}).items():
            if column.kind == "failure" and column.metric and column.metric not in listed:
                declared.setdefault(column.metric, KeyMetric(column.metric, f"{column.label or name} failures",
                                                             "steps"))
    return (*KEY_METRICS[:-1], *declared.values(), KEY_METRICS[-1])


def present(records: Iterable[RunRecord], metrics: Sequence[KeyMetric] | None = None) -> list[KeyMetric]:
    """The key metrics (default: `key_metrics` of the records) with a value (not NaN) in at least one record
    (columns worth showing)."""
    records = list(records)
    return [m for m in (key_metrics(records) if metrics is None else metrics)
            if any(not math.isnan(metric_value(r, m.name)) for r in records)]


def distribution(values: Sequence[float]) -> dict[str, float]:
    """Count, min, median, 90th percentile and max of the finite values (NaN statistics when there are none).

    The percentile is numpy's default (linear interpolation between the order statistics).
    """
    a = np.asarray(values, dtype=float)
    a = a[np.isfinite(a)]
    if not a.size:
        return {"n": 0, "min": math.nan, "median": math.nan, "p90": math.nan, "max": math.nan}
    return {"n": int(a.size), "min": float(a.min()), "median": float(np.median(a)),
            "p90": float(np.percentile(a, 90)), "max": float(a.max())}


def worst_value(values: Values, metric: KeyMetric) -> float:
    """The worst value, NaN ignored (NaN when there is none); an infinite value (e.g. a baseline that could not
    be compared) is the worst for lower-is-better."""
    a = np.asarray(values, dtype=float)
    a = a[~np.isnan(a)]
    if not a.size:
        return math.nan
    return float(a.min() if metric.higher_is_better else a.max())


def worst_index(values: Sequence[float], metric: KeyMetric) -> int | None:
    """Index of the worst value (the first one on ties, NaN ignored); None when there is no value or all
    values are equal (no run stands out)."""
    a = np.asarray(values, dtype=float)
    ok = ~np.isnan(a)
    if not ok.any() or np.unique(a[ok]).size == 1:
        return None
    return int(np.flatnonzero(ok & (a == worst_value(a, metric)))[0])


def best_mask(values: Values, metric: KeyMetric) -> np.ndarray:
    """True where a value is the best of the column (ties included); all False when they are all equal."""
    a = np.asarray(values, dtype=float)
    ok = np.isfinite(a)
    if ok.sum() < 2 or np.ptp(a[ok]) == 0:
        return np.zeros(a.shape, dtype=bool)
    best = a[ok].max() if metric.higher_is_better else a[ok].min()
    return ok & (a == best)
