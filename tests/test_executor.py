"""Parallel and distributed runs give the serial results; resume keeps what was computed; sweeps expand."""
from __future__ import annotations

import json

import numpy as np
import pytest
from scenarios_data import SWEEP

from testbench.executor import iter_results
from testbench.scenario import expand, load_scenario
from testbench.suite import run_suite


def runs():
    return expand(load_scenario(SWEEP))


def _by_name(results):
    return {r.scenario: r for _, r in results}


@pytest.mark.parametrize("executor, jobs", [("process", 2), ("process", 1)])
def test_workers_equal_inline(barc_fmu, executor, jobs):
    scs = runs()[:4]
    inline = _by_name(iter_results(scs, executor="inline"))
    other = _by_name(iter_results(scs, executor=executor, jobs=jobs))
    assert set(inline) == set(other)
    for name, r in inline.items():
        assert r.status == other[name].status == "passed"
        for col in ("vx", "vy", "omega", "X", "vx_meas", "delta", "a"):
            np.testing.assert_array_equal(r.trace[col], other[name].trace[col])


def test_dask_local_cluster_equals_inline(barc_fmu):
    pytest.importorskip("distributed")
    scs = runs()[:3]
    inline = _by_name(iter_results(scs, executor="inline"))
    dask = _by_name(iter_results(scs, executor="dask", jobs=2))
    for name, r in inline.items():
        np.testing.assert_array_equal(r.trace["vx"], dask[name].trace["vx"])
        assert r.metrics["rmse_vx"] == dask[name].metrics["rmse_vx"]


def test_resume_keeps_results_with_the_same_inputs(barc_fmu, tmp_path):
    scs = runs()[:3]
    first = run_suite(scs, tmp_path, executor="inline")
    (tmp_path / scs[2].name / "metrics.json").unlink()  # as if the suite was stopped before the last run
    stamp = {s.name: (tmp_path / s.name / "metrics.json").stat().st_mtime_ns for s in scs[:2]}
    again = run_suite(scs, tmp_path, executor="inline", resume=True)
    assert [r.status for r in again] == [r.status for r in first]
    assert {s.name: (tmp_path / s.name / "metrics.json").stat().st_mtime_ns for s in scs[:2]} == stamp
    assert (tmp_path / scs[2].name / "metrics.json").exists()
    # changed inputs are run again
    changed = [expand(load_scenario({**SWEEP, "duration": 1.0}))[0]]
    run_suite(changed, tmp_path, executor="inline", resume=True)
    assert json.loads((tmp_path / changed[0].name / "metrics.json").read_text())["metrics"]["steps"] == 30
