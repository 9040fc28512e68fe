"""Faults during runs: each ends its own run as `error` with the reason and the partial trace; the suite and the
report complete. Fault-injection FMUs (tests/fmus) error, output NaN, hang or segfault at a chosen time."""
from __future__ import annotations

import faulthandler
import json

import pytest
from fmus import FAULT_MODES, build_faulty_fmu

from testbench.suite import run_suite
from testbench.scenario import load_scenario
from testbench.trace import Trace


@pytest.fixture(autouse=True)
def quiet_segfault():
    """pytest's faulthandler is inherited by the forked workers and would dump the crashed worker's stack."""
    was = faulthandler.is_enabled()
    faulthandler.disable()
    yield
    if was:
        faulthandler.enable()


@pytest.fixture(scope="module")
def faulty_fmu(tmp_path_factory):
    return build_faulty_fmu(tmp_path_factory.mktemp("faulty"))


def scenario(name, fmu, mode, fault_time=0.5, **extra):
    return load_scenario({
        "name": name, "duration": 2.0, "plant": {"fmu": str(fmu), "initial": {"vx": 1.0},
                                                 "parameters": {"fault_mode": FAULT_MODES[mode], "fault_time": fault_time}},
        "reference": {"type": "signals", "vx": 1.2, "omega": 0.3}, "controller": {"type": "pi"}, **extra})


def test_every_fault_ends_only_its_own_run(faulty_fmu, tmp_path):
    runs = [scenario("ok_before", faulty_fmu, "none"), scenario("fmu_error", faulty_fmu, "error"),
            scenario("fmu_nan", faulty_fmu, "nan"), scenario("fmu_fatal", faulty_fmu, "fatal"),
            scenario("fmu_hang", faulty_fmu, "hang"), scenario("fmu_segfault", faulty_fmu, "segfault"),
            scenario("ok_after", faulty_fmu, "none")]
    results = {r.scenario: r for r in run_suite(runs, tmp_path, jobs=2, timeout=8.0)}
    assert results["ok_before"].status == results["ok_after"].status == "passed"
    assert "injected fault" in results["fmu_error"].error and "fmi2DoStep" in results["fmu_error"].error
    assert "non-finite" in results["fmu_nan"].error
    assert "Fatal" in results["fmu_fatal"].error
    assert "timeout" in results["fmu_hang"].error
    assert "SIGSEGV" in results["fmu_segfault"].error
    for name in ("fmu_error", "fmu_nan", "fmu_fatal"):
        # the steps before the fault (t < 0.5 s: 15 steps) are kept in the trace
        trace = Trace.from_csv(tmp_path / name / "trace.csv")
        assert 15 <= len(trace) <= 17 and trace.time[14] == pytest.approx(14 / 30)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [s["status"] for s in summary] == ["passed", "error", "error", "error", "error", "error", "passed"]
    html = (tmp_path / "index.html").read_text()
    assert all(name in html for name in results)


def test_inline_fault_keeps_partial_trace_and_error(faulty_fmu, tmp_path):
    results = run_suite([scenario("late", faulty_fmu, "error", fault_time=1.0)], tmp_path, executor="inline")
    trace = Trace.from_csv(tmp_path / "late" / "trace.csv")
    assert results[0].status == "error" and len(trace) in (30, 31)
    saved = json.loads((tmp_path / "late" / "metrics.json").read_text())
    assert saved["status"] == "error" and "t=1.0" in saved["error"]
    assert saved["metrics"]["steps"] == len(trace)
