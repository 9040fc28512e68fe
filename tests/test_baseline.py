"""Baselines: identical runs pass, a changed plant is a regression, small timing shifts are tolerated."""
from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np

from testbench.results import Check
from testbench.baseline import BaselineSettings, compare
from testbench.suite import run_suite
from testbench.scenario import load_scenario
from testbench.trace import Trace

BASE = {"name": "b", "duration": 3.0, "noise": "none", "plant": {"initial": {"vx": 1.0}},
        "reference": {"type": "signals", "vx": 1.2, "omega": {"type": "step", "final": 0.5, "time": 1.0}},
        "controller": {"type": "pi"}}


def test_tube_tolerates_a_small_shift_but_not_a_change():
    t = np.arange(90) / 30
    step = np.where(t >= 1.0, 1.0, 0.0)
    accepted = Trace({"time": t, "vx": step})
    settings = BaselineSettings({"vx": (1e-3, 0.0)}, time_tolerance=0.1)
    shifted = Trace({"time": t, "vx": np.where(t >= 1.0 + 2 / 30, 1.0, 0.0)})  # 2 steps late, inside 0.1 s
    assert compare(shifted, accepted, settings, 1 / 30)[0].passed
    late = Trace({"time": t, "vx": np.where(t >= 1.2, 1.0, 0.0)})
    check = compare(late, accepted, settings, 1 / 30)[0]
    assert not check.passed and 1.0 < check.at_time < 1.25


def test_offset_is_measured_in_tolerances():
    t = np.arange(30) / 30
    accepted = Trace({"time": t, "vx": np.ones(30)})
    check = compare(Trace({"time": t, "vx": np.ones(30) + 3e-3}), accepted, BaselineSettings({"vx": (1e-3, 0.0)}),
                    1 / 30)[0]
    assert abs(check.value - 3.0) < 1e-9 and not check.passed


def test_suite_baseline_pass_then_regression(barc_fmu, tmp_path):
    base_dir, out = tmp_path / "baseline", tmp_path / "out"
    run_suite([load_scenario(BASE)], out, executor="inline", baseline=base_dir, update_baseline=True)
    assert (base_dir / "b" / "trace.csv").exists()
    same = run_suite([load_scenario(BASE)], tmp_path / "o2", executor="inline", baseline=base_dir)
    assert same[0].status == "passed" and any(c.metric == "baseline_vx" for c in same[0].checks)
    rougher = {**BASE, "plant": {**BASE["plant"], "parameters": {"mu": 0.2}}}  # the PI needs 0.98 m/s^2 more
    worse = run_suite([load_scenario(rougher)], tmp_path / "o3", executor="inline", baseline=base_dir)
    assert worse[0].status == "failed"
    failed = {c.metric for c in worse[0].checks if not c.passed}
    assert "baseline_a" in failed
    case = ET.parse(tmp_path / "o3" / "junit.xml").getroot().find("testcase/failure")
    assert case is not None and "baseline_" in case.get("message")
    assert (tmp_path / "o3" / "b" / "baseline.csv").exists()  # for the report's overlay
    missing = run_suite([load_scenario({**BASE, "name": "new"})], tmp_path / "o4", executor="inline",
                        baseline=base_dir)
    assert missing[0].status == "failed"
    assert json.loads((tmp_path / "o4" / "new" / "metrics.json").read_text())["checks"][0]["metric"] == "baseline"


def test_scenario_tolerances_override_per_key_and_zero_tolerance_is_exact():
    settings = BaselineSettings.from_scenario({"signals": {"vx": {"abs": 1e-4}, "X": {"rel": 0.0, "abs": 0.0}}})
    assert settings.signals["vx"] == (1e-4, 1e-2)  # rel keeps its default
    t = np.arange(10) / 30
    zero = Trace({"time": t, "X": np.zeros(10)})
    assert compare(zero, zero, settings, 1 / 30)[0] == Check("baseline_X", "<=", 1.0, 0.0, True, None)
    moved = Trace({"time": t, "X": np.full(10, 1e-9)})
    assert not compare(moved, zero, settings, 1 / 30)[0].passed
