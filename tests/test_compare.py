"""testbench compare OLD NEW on two real results folders: status changes, deltas, regressions, new and missing."""
from __future__ import annotations

import json
import subprocess
import sys

from scenarios_data import PI

from testbench.compare import _is_timing, compare
from testbench.scenario import load_scenario
from testbench.suite import run_suite

BASE = {**PI, "duration": 3.0}


def results(tmp_path, name, scenarios):
    out = tmp_path / name
    run_suite([load_scenario(s) for s in scenarios], out, executor="inline")
    return out


def cli(*args):
    return subprocess.run([sys.executable, "-m", "testbench", "compare", *map(str, args)], capture_output=True,
                          text=True, timeout=300)


def test_compare_flags_regressions_and_lists_new_and_missing(barc_fmu, tmp_path):
    same = {**BASE, "name": "same"}
    worse = {**BASE, "name": "worse", "reference": {**BASE["reference"], "vx": 1.3}}
    old = results(tmp_path, "old", [same, worse, {**BASE, "name": "gone"}])
    new = results(tmp_path, "new", [same, {**worse, "reference": {**BASE["reference"], "vx": 1.6},
                                           "criteria": {"rmse_vx": {"max": 0.05}}}, {**BASE, "name": "added"}])
    cmp = compare(old, new)
    assert cmp.new == ["added"] and cmp.missing == ["gone"]
    by = {c.name: c for c in cmp.changes}
    assert not by["same"].regressed and all(_is_timing(d.metric) for d in by["same"].changed)  # same results
    w = by["worse"]
    assert w.status_worse and w.old.status == "passed" and w.new.status == "failed"
    d = next(d for d in w.deltas if d.metric == "rmse_vx")
    old_v = json.loads((old / "worse" / "metrics.json").read_text())["metrics"]["rmse_vx"]
    new_v = json.loads((new / "worse" / "metrics.json").read_text())["metrics"]["rmse_vx"]
    assert (d.old, d.new, d.change) == (old_v, new_v, new_v - old_v) and d.relative == (new_v - old_v) / old_v
    assert d.worse and not any(x.worse for x in w.deltas if "time" in x.metric)  # timing is never flagged
    done = cli(old, new, "--out", tmp_path / "cmp")
    assert done.returncode == 1, done.stderr
    assert "1 regressed" in done.stdout and "passed -> failed" in done.stdout and "REGRESSED" in done.stdout
    assert "new: added" in done.stdout and "missing: gone" in done.stdout
    assert cmp.regressed and compare(old, new, allow_missing=True).regressed  # 'worse' regressed either way
    page = (tmp_path / "cmp" / "compare.html").read_text()
    assert 'data-scenario="worse"' in page and '"name":"old"' in page and '"name":"new"' in page  # overlays
    # the other way round its status improved; against itself nothing changed
    back = compare(new, old)
    assert [c.name for c in back.changes if c.new.status != c.old.status and not c.status_worse] == ["worse"]
    same_dir = cli(old, old, "--out", tmp_path / "cmp3")
    assert same_dir.returncode == 0 and "0 regressed, 0 improved" in same_dir.stdout


def test_tolerance_decides_what_regressed(barc_fmu, tmp_path):
    old = results(tmp_path, "old", [BASE])
    new = results(tmp_path, "new", [{**BASE, "reference": {**BASE["reference"], "vx": 1.32}}])
    d = next(d for d in compare(old, new, rtol=0.0).changes[0].deltas if d.metric == "rmse_vx")
    assert d.relative > 0
    assert compare(old, new, rtol=0.0).regressions and not compare(old, new, rtol=2 * d.relative).regressions


def test_bad_input_exits_2(tmp_path):
    (tmp_path / "empty").mkdir()
    for args in ((tmp_path / "nope", tmp_path / "empty"), (tmp_path / "empty", tmp_path / "empty")):
        done = cli(*args)
        assert done.returncode == 2 and "Traceback" not in done.stderr and done.stderr.startswith("error: ")


def test_a_missing_scenario_is_a_regression_unless_allowed(barc_fmu, tmp_path):
    """A CI gate must not pass because the suite shrank: OLD's runs that NEW lacks fail the comparison, unless
    --allow-missing says NEW leaves them out on purpose; new scenarios are no regression."""
    one, two = {**BASE, "name": "one"}, {**BASE, "name": "two"}
    old = results(tmp_path, "old", [one, two])
    new = results(tmp_path, "new", [one])
    shrunk = cli(old, new, "--out", tmp_path / "c1")
    assert shrunk.returncode == 1, shrunk.stdout + shrunk.stderr
    assert "1 missing; 0 regressed" in shrunk.stdout and "missing: two" in shrunk.stdout
    assert "1 missing scenario in NEW: a regression (pass --allow-missing" in shrunk.stdout
    assert "Missing scenarios (only in OLD): a regression" in (tmp_path / "c1" / "compare.html").read_text()
    allowed = cli(old, new, "--out", tmp_path / "c2", "--allow-missing")
    assert allowed.returncode == 0, allowed.stdout + allowed.stderr
    assert "missing: two" in allowed.stdout and "allowed (--allow-missing)" in allowed.stdout
    grown = cli(new, old, "--out", tmp_path / "c3")  # a scenario added is no regression
    assert grown.returncode == 0 and "1 new, 0 missing" in grown.stdout, grown.stdout
