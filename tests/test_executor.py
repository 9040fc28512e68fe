"""Parallel and distributed runs give the serial results; resume keeps what was computed; sweeps expand."""
from __future__ import annotations

import json

import numpy as np
import pytest

from testbench.executor import iter_results
from testbench.runner import run_suite
from testbench.scenario import expand, load_scenario

SWEEP = {
    "name": "sweep", "duration": 2.0, "seed": 11, "plant": {"initial": {"vx": 1.0}},
    "reference": {"type": "signals", "vx": 1.4, "omega": {"type": "sine", "amplitude": 0.6, "frequency": 0.5}},
    "controller": {"type": "pi"},
    "sweep": {"grid": {"plant.parameters.mu": [0.08, 0.12], "noise.scale": [1.0, 100.0]}, "seeds": 2},
}


def runs():
    return expand(load_scenario(SWEEP))


def test_sweep_expansion_names_seeds_and_values():
    scs = runs()
    assert [s.name for s in scs] == [f"sweep--{p:03d}-{r:03d}" for p in range(4) for r in range(2)]
    assert len({s.seed for s in scs}) == 8
    assert [s.parameters["mu"] for s in scs] == [0.08] * 4 + [0.12] * 4
    assert scs[2].noise_std["vx"] == pytest.approx(1e-2) and scs[0].noise_std["vx"] == pytest.approx(1e-3)
    assert scs[3].sweep_point == {"base": "sweep", "index": 3, "repetition": 1,
                                  "point": {"plant.parameters.mu": 0.08, "noise.scale": 100.0}}
    # adding repetitions keeps the names, points and seeds of the existing runs
    more = {s.name: s for s in expand(load_scenario({**SWEEP, "sweep": {**SWEEP["sweep"], "seeds": 3}}))}
    for s in scs:
        assert more[s.name].seed == s.seed and more[s.name].sweep_point["point"] == s.sweep_point["point"]


def test_bad_sweep_key_is_an_input_error():
    from testbench.errors import InputError

    with pytest.raises(InputError, match="unknown key"):
        expand(load_scenario({**SWEEP, "sweep": {"grid": {"plant.paramters.mu": [1.0]}}}))


def test_bad_sweep_value_is_found_before_running(barc_fmu, tmp_path):
    import json as _json

    from testbench.errors import InputError
    from testbench.runner import load_suite

    path = tmp_path / "s.yaml"
    path.write_text(_json.dumps({**SWEEP, "sweep": {"grid": {"controller.kp_speed": [1.0, "abc"]}}}))
    with pytest.raises(InputError, match="kp_speed"):
        load_suite([path])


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
