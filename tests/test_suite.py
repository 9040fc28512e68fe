"""Suites on the real BARC FMU: result files, output folders, duplicate names."""
from __future__ import annotations

import json
import time
import xml.etree.ElementTree as ET

import pytest
from scenarios_data import PI

from testbench.errors import InputError
from testbench.suite import load_suite, prepare_out_dir, run_suite


def test_suite_files(barc_fmu, tmp_path):
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "a.yaml").write_text(json.dumps(PI))
    (tmp_path / "s" / "b.yaml").write_text(json.dumps({**PI, "name": "fails", "criteria": {"rmse_vx": {"max": 1e-9}}}))
    (tmp_path / "s" / "base.yaml").write_text(json.dumps({**PI, "name": "base", "abstract": True}))
    scenarios = load_suite([tmp_path / "s"])
    assert [s.name for s in scenarios] == ["pi_short", "fails"]  # abstract files are skipped
    out = prepare_out_dir(tmp_path / "out", overwrite=False)
    results = run_suite(scenarios, out)
    assert [r.status for r in results] == ["passed", "failed"]
    summary = json.loads((out / "summary.json").read_text())
    assert [s["scenario"] for s in summary] == ["pi_short", "fails"]
    assert summary[1]["checks"][0] == {"metric": "rmse_vx", "op": "<=", "limit": 1e-9,
                                       "value": results[1].metrics["rmse_vx"], "passed": False}
    suite = ET.parse(out / "junit.xml").getroot()
    assert suite.get("tests") == "2" and suite.get("failures") == "1"
    assert suite.find("testcase[@name='fails']/failure") is not None
    assert (out / "index.html").stat().st_size > 1000
    with pytest.raises(InputError, match="already holds results"):
        prepare_out_dir(out, overwrite=False)
    assert prepare_out_dir(out, overwrite=True) == out and not (out / "summary.json").exists()


def test_default_out_dir_is_new_and_latest_points_to_it(tmp_path):
    first = prepare_out_dir(None, False, reports=tmp_path)
    second = prepare_out_dir(None, False, reports=tmp_path)
    assert first != second and first.is_dir() and second.is_dir()
    assert (tmp_path / "latest").resolve() == second.resolve()


def test_duplicate_names_are_refused(barc_fmu, tmp_path):
    for n in ("a", "b"):
        (tmp_path / f"{n}.yaml").write_text(json.dumps(PI))
    with pytest.raises(InputError, match="also used by"):
        load_suite([tmp_path])


def test_junit_names_sweep_runs_by_their_values(barc_fmu, tmp_path):
    from scenarios_data import SWEEP

    from testbench.scenario import expand, load_scenario

    run_suite(expand(load_scenario({**SWEEP, "duration": 1.0}))[:4], tmp_path, executor="inline")
    cases = ET.parse(tmp_path / "junit.xml").getroot().findall("testcase")
    assert cases[3].get("name") == "sweep--001-001 [mu=0.08 noise.scale=100 seed=1]"
    props = {p.get("name"): p.get("value") for p in cases[3].find("properties")}
    assert props == {"plant.parameters.mu": "0.08", "noise.scale": "100.0", "repetition": "1"}


def test_suite_files_are_not_rewritten_after_every_run(barc_fmu, tmp_path, monkeypatch):
    """Writing summary.json and junit.xml after each of N runs costs O(N^2): at most every few seconds, and
    always at the end (each run's own files at once)."""
    import testbench.suite as suite
    from scenarios_data import SWEEP

    from testbench.scenario import expand, load_scenario

    writes = []
    real = suite.SuiteFiles.write
    monkeypatch.setattr(suite.SuiteFiles, "write",
                        lambda self, *why: (writes.append(len(self.records())), real(self, *why)))
    started = time.monotonic()
    run_suite(expand(load_scenario({**SWEEP, "duration": 1.0})), tmp_path, jobs=2)
    elapsed = time.monotonic() - started
    assert writes[-1] == 8 and len(writes) <= 1 + elapsed / suite.SUITE_FILES_EVERY_S
    assert len(list(tmp_path.glob("*/metrics.json"))) == 8


def test_the_report_of_a_suite_is_the_one_made_from_its_files(barc_fmu, tmp_path, monkeypatch):
    """The workers make each run's plots from the trace in memory (`prepare`); the page the suite writes is
    the one `python -m testbench.report` makes afterwards from the result files alone: a comparison group, a
    track, a regression against a baseline and a sweep included."""
    from scenarios_data import SWEEP

    from testbench.report import suite as report_suite
    from testbench.report import write_report
    from testbench.scenario import expand, load_scenario

    given = {}

    def keep(out_dir, prepared=None):
        given.update(prepared or {})
        return write_report(out_dir, prepared)

    monkeypatch.setattr(report_suite, "write_report", keep)

    racing = {"name": "racing", "duration": 4.0, "plant": {"initial": {"vx": 0.5}}, "group": "g",
              "reference": {"type": "racing", "track": "oval", "cruise_speed": 1.0}, "controller": {"type": "pi"}}
    specs = [{**PI, "group": "g"}, racing, {**PI, "name": "tight", "criteria": {"rmse_vx": {"max": 1e-9}}}]
    scenarios = [load_scenario(s) for s in specs] + expand(load_scenario({**SWEEP, "duration": 1.0}))[:3]
    baseline = tmp_path / "baseline"
    run_suite(scenarios, tmp_path / "accepted", baseline=baseline, update_baseline=True)
    faster = {**specs[0], "reference": {**PI["reference"], "vx": 1.6}}
    changed = [load_scenario(faster)] + scenarios[1:]  # pi_short regresses against its baseline
    out = tmp_path / "out"
    given.clear()
    records = run_suite(changed, out, jobs=2, baseline=baseline)
    assert set(given) == {"pi_short", "racing", "tight"}  # made in the workers; the sweep's runs by the report
    assert given["tight"].columns is None and set(given["racing"].columns) == {"time", "vx", "omega", "vy_hat"}
    assert any(c.metric.startswith("baseline_") and not c.passed for c in records[0].checks)
    made = (out / "index.html").read_text(encoding="utf-8")
    assert made.count('class="plots"') >= 4  # three runs' signals and the group's overlays
    assert write_report(out).read_text(encoding="utf-8") == made


def test_a_fault_in_making_a_runs_report_part_leaves_the_run_as_it_ended(barc_fmu, tmp_path, monkeypatch):
    """`prepare` failing (a fault of the report's plots) does not change the run's status: the report makes
    that run's section from its files."""
    from testbench.report import suite as report_suite
    from testbench.scenario import load_scenario

    def broken(*args):
        raise ValueError("a plotting bug")

    monkeypatch.setattr(report_suite, "prepare", broken)
    records = run_suite([load_scenario(PI)], tmp_path, executor="inline")
    assert [r.status for r in records] == ["passed"]
    assert 'class="plots"' in (tmp_path / "index.html").read_text(encoding="utf-8")
