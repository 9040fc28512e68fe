"""Regression against accepted baselines: each new trace must stay in a tube around the accepted one.

The tube of a signal is the accepted trace's min/max over +-`time_tolerance` (so a small timing shift of an
edge is not a regression), widened by `abs + rel * |accepted|`. A check's value is the largest deviation outside
the tube in units of the tolerance (0 = inside); it passes at <= 1.
"""
from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from testbench.atomic import write_text
from testbench.results import Check, RunResult
from testbench.trace import Trace

DEFAULT_TOLERANCES: dict[str, tuple[float, float]] = {
    "vx": (2e-3, 1e-2), "vy": (2e-3, 5e-2), "omega": (5e-3, 1e-2),
    "X": (0.02, 0.0), "Y": (0.02, 0.0), "psi": (0.02, 0.0),
    "vy_hat": (2e-3, 5e-2), "delta": (5e-3, 0.0), "a": (5e-2, 0.0),
}
"""Signal -> (absolute, relative) tolerance; a scenario's `baseline.signals` overrides or adds entries."""
DEFAULT_TIME_TOLERANCE = 0.1
BASELINE_COPY = "baseline.csv"
"""The accepted trace copied beside the new one, so the report can overlay them offline."""


@dataclass(frozen=True)
class BaselineSettings:
    signals: Mapping[str, tuple[float, float]]
    time_tolerance: float = DEFAULT_TIME_TOLERANCE

    @classmethod
    def from_scenario(cls, spec: Mapping[str, Any] | None) -> "BaselineSettings":
        spec = spec or {}
        signals = dict(DEFAULT_TOLERANCES)
        for name, tol in spec.get("signals", {}).items():
            default_abs, default_rel = DEFAULT_TOLERANCES.get(name, (0.0, 0.0))
            signals[name] = (float(tol.get("abs", default_abs)), float(tol.get("rel", default_rel)))
        return cls(signals, float(spec.get("time_tolerance", DEFAULT_TIME_TOLERANCE)))


def compare(new: Trace, accepted: Trace, settings: BaselineSettings, step: float) -> list[Check]:
    """One check per signal present in both traces."""
    checks = []
    if len(new) != len(accepted):
        return [Check("baseline_length", "==", len(accepted), len(new), False)]
    k = int(round(settings.time_tolerance / step))
    for name, (tol_abs, tol_rel) in settings.signals.items():
        if name not in new or name not in accepted:
            continue
        base, got = accepted[name], new[name]
        both_nan = np.isnan(base) & np.isnan(got)
        lower = minimum_filter1d(np.nan_to_num(base, nan=np.inf), 2 * k + 1, mode="nearest")
        upper = maximum_filter1d(np.nan_to_num(base, nan=-np.inf), 2 * k + 1, mode="nearest")
        tol = tol_abs + tol_rel * np.abs(np.nan_to_num(base))
        outside = np.maximum(np.maximum(lower - got, got - upper), 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):  # a zero tolerance: inside is 0, outside is inf
            scaled = np.where(outside > 0, outside / tol, 0.0)
        ratio = np.where(both_nan, 0.0, np.where(np.isnan(got) ^ np.isnan(base), np.inf, scaled))
        worst_at = int(np.argmax(ratio)) if ratio.size else 0
        worst = float(ratio[worst_at]) if ratio.size else 0.0
        checks.append(Check(f"baseline_{name}", "<=", 1.0, worst, worst <= 1.0,
                            float(new.time[worst_at]) if worst > 1.0 else None))
    return checks


def check_against(result: RunResult, baseline_dir: Path, settings: BaselineSettings, step: float,
                  out_dir: Path) -> None:
    """Add baseline checks to a result (missing baseline = failed check) and copy the accepted trace beside it."""
    accepted_path = baseline_dir / result.scenario / "trace.csv"
    if not accepted_path.is_file():
        result.checks.append(Check("baseline", "exists", str(accepted_path.name), None, False))
    elif result.trace is not None:
        accepted = Trace.from_csv(accepted_path)
        result.checks.extend(compare(result.trace, accepted, settings, step))
        write_text(out_dir / result.scenario / BASELINE_COPY, accepted_path.read_text())
    result.decide()


def accept(out_dir: Path, names: list[str], baseline_dir: Path) -> None:
    """Make the results in `out_dir` the accepted baselines (trace.csv and metrics.json per scenario)."""
    for name in names:
        target = baseline_dir / name
        target.mkdir(parents=True, exist_ok=True)
        for file in ("trace.csv", "metrics.json"):
            if (out_dir / name / file).exists():
                tmp = target / f".{file}.tmp"
                shutil.copyfile(out_dir / name / file, tmp)
                tmp.replace(target / file)
