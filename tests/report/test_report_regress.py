"""The report's regression views: metrics against the swept values, provenance, the results root's history."""
from __future__ import annotations

import html as html_lib
import re

import numpy as np
import pytest
from pages import Page, positions, values
from report_fixtures import SWEEP_BASE, SWEEP_GRID, SWEEP_LIMIT

from testbench.report import write_report
from testbench.report.html import format_number


def _cells(html: str, title: str) -> list[list[str]]:
    """The rows (header first) of the heat map with this title, as cell texts."""
    block = re.search(rf'<figure class="tb-heat" data-title="{re.escape(title)}">(.*?)</figure>', html, re.S).group(1)
    return [[html_lib.unescape(re.sub(r"<[^>]+>", "", c)) for c in re.findall(r"<t[hd][^>]*>(.*?)</t[hd]>", row)]
            for row in re.findall(r"<tr>(.*?)</tr>", block)]


def test_two_swept_keys_make_a_heat_map_with_the_limit(results):
    """The fixture sweeps estimator.d (3 values) x reference.profile (2): each cell is its run's value, coloured,
    marked ✗ where the criterion's limit is not met."""
    out, summary = results
    html = (out / "index.html").read_text(encoding="utf-8")
    runs = [r for r in summary if (r.get("sweep") or {}).get("base") == SWEEP_BASE]
    d_key, p_key = SWEEP_GRID
    rows = _cells(html, f"RMSE v̂y over {d_key} and {p_key}")
    assert rows[0] == [f"{d_key} \\ {p_key}", *SWEEP_GRID[p_key]]
    limit = SWEEP_LIMIT[2]
    for d, row in zip(SWEEP_GRID[d_key], rows[1:]):
        assert row[0] == format_number(d)
        for profile, text in zip(SWEEP_GRID[p_key], row[1:]):
            (run,) = [r for r in runs if r["sweep"]["point"] == {d_key: d, p_key: profile}]
            v = run["metrics"]["rmse_vy_hat"]
            assert text == ("✗ " if v > limit else "") + format_number(v)
    assert f"pass limit &lt;= {format_number(limit)} (✗: outside)" in html


def test_one_numeric_key_plots_the_metric_against_it(results, tmp_path):
    """With one swept key (here estimator.d, 3 values, 2 seeds) the metric is drawn over it at the median over
    the seeds, with the criterion's limit as a bound (a line per combination of the other keys: none here)."""
    import json
    import shutil

    src, summary = results
    d_key, p_key = SWEEP_GRID
    runs = [r for r in summary if (r.get("sweep") or {}).get("base") == SWEEP_BASE
            and r["sweep"]["point"][p_key] == SWEEP_GRID[p_key][0]]
    out = tmp_path / "one"
    out.mkdir()
    recs = []
    for r in runs:
        for rep in (0, 1):
            rec = json.loads(json.dumps(r))
            rec["scenario"] = f"{r['scenario']}-{rep}"
            rec["sweep"] = {**r["sweep"], "repetition": rep, "index": len(recs), "point": {d_key: r["sweep"]["point"][d_key]}}
            rec["metrics"]["rmse_vy_hat"] *= 1 + rep  # the median over the two seeds is 1.5 x
            shutil.copytree(src / r["scenario"], out / rec["scenario"])
            (out / rec["scenario"] / "metrics.json").write_text(json.dumps(rec))
            recs.append(rec)
    (out / "summary.json").write_text(json.dumps(recs))
    write_report(out)
    section = Page((out / "index.html").read_text(encoding="utf-8")).with_attr("data-sweep")[SWEEP_BASE]
    (spec,) = section.titled(f"RMSE v̂y against {d_key} (median over the seeds)")
    assert positions(spec["x"]) == pytest.approx(SWEEP_GRID[d_key])
    (line,) = spec["series"]
    expect = [1.5 * next(r["metrics"]["rmse_vy_hat"] for r in runs if r["sweep"]["point"][d_key] == d)
              for d in SWEEP_GRID[d_key]]
    assert values(line) == pytest.approx(expect, rel=1e-3)
    assert spec["bounds"] == {f"<= {SWEEP_LIMIT[2]}": SWEEP_LIMIT[2]}


def test_provenance_per_run_and_for_the_whole_run(barc_fmu, tmp_path):
    import hashlib

    from testbench.plant.build import default_fmu_path
    from testbench.scenario import load_scenario
    from testbench.suite import run_suite

    spec = {"name": "p", "duration": 1.0, "plant": {"initial": {"vx": 1.0}},
            "reference": {"type": "signals", "vx": 1.2, "omega": 0.2}, "controller": {"type": "pi", "kp_speed": 3.0}}
    run_suite([load_scenario(spec), load_scenario({**spec, "name": "q"})], tmp_path / "out", executor="inline")
    html = (tmp_path / "out" / "index.html").read_text(encoding="utf-8")
    sha = hashlib.sha256(default_fmu_path().read_bytes()).hexdigest()
    card = re.search(r'<section class="card" id="provenance">(.*?)</section>', html, re.S).group(1)
    assert f"BARC.fmu · sha256 {sha[:12]}… · BARC, FMI 2.0" in card and "not used" in card  # one value for both
    assert html.count("<summary>Provenance</summary>") == 2 and "&quot;kp_speed&quot;: 3.0" in html


def test_history_section_plots_the_runs_of_the_root(barc_fmu, tmp_path):
    from testbench.history import append_run
    from testbench.results import RunRecord, Status

    root = tmp_path / "reports"
    (root / "a").mkdir(parents=True)
    (root / "b").mkdir()
    db = root / "history.sqlite"
    append_run(db, root / "a", [RunRecord("s", Status.PASSED, metrics={"rmse_vx": 0.1})])
    append_run(db, root / "b", [RunRecord("s", Status.FAILED, metrics={"rmse_vx": 0.2}, meta={"criteria": {"rmse_vx": {"max": 0.15}}})])
    (root / "b" / "summary.json").write_text('[{"scenario": "s", "status": "failed", "metrics": {"rmse_vx": 0.2}, '
                                            '"checks": [], "criteria": {"rmse_vx": {"max": 0.15}}}]')
    write_report(root / "b")
    html = (root / "b" / "index.html").read_text(encoding="utf-8")
    page = Page(html)
    spec = page.sections["history"].plot("passed")
    assert [s["name"] for s in spec["series"]] == ["passed", "failed", "error"]
    assert np.allclose([v for v in spec["series"][0]["values"]], [1, 0]) and spec["markers"] == {"this run": 2.0}
    assert 'href="../a/index.html"' in html and "rmse_vx <code>▁█ +100.0%</code>" in html  # and the change
