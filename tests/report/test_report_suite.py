"""The suite report (testbench.report.suite) on a results folder built from real BARC simulations."""
from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest
from conftest import LARGE_RUNS, LARGE_SWEEP
from pages import Page, positions, values
from report_fixtures import ESCAPE_NAME, GROUP, HALF_WIDTH, SWEEP_BASE, SWEEP_GRID, SWEEP_LIMIT

from testbench.envelope import DU_MAX, U_MAX, U_MIN, X_MAX, X_MIN
from testbench.errors import InputError
from testbench.report import write_report
from testbench.report.aggregate import KEY_METRICS, metric_value, worst_index
from testbench.results import RunRecord
from testbench.report.html import downsample_minmax, format_number
from testbench.report.suite import SWEEP_FULL_RUNS, read_trace


@pytest.fixture(scope="module")
def page(results) -> tuple[str, Page]:
    html = (results[0] / "index.html").read_text(encoding="utf-8")
    return html, Page(html)


def _sweep_runs(summary: list[dict], base: str = SWEEP_BASE) -> list[dict]:
    return [r for r in summary if (r.get("sweep") or {}).get("base") == base]


def _scenario(page: Page, name: str):
    return page.with_attr("data-scenario")[name]


def _near(got: float, want: float, span: float) -> bool:
    """Equal within the plot encoding's resolution (1e-4 of the plotted span)."""
    return abs(got - want) <= 1e-4 * span + 1e-12


def test_sections_summary_rows_and_internal_links(results, page):
    _, parsed = page
    summary = results[1]
    singles = [r["scenario"] for r in summary if not r.get("sweep")]
    sweep = [r["scenario"] for r in _sweep_runs(summary)]
    shown = list(parsed.with_attr("data-scenario"))
    assert shown[: len(singles)] == singles  # every single scenario in full, in summary order
    assert 1 <= len(shown[len(singles):]) <= SWEEP_FULL_RUNS and set(shown[len(singles):]) <= set(sweep)
    rows = parsed.sections["summary"].tables[0][1:]
    assert [row[0].text for row in rows] == singles + [f"{SWEEP_BASE}sweep · 6 runs · worst values"]
    ids = {a["id"] for _, a in parsed.tags if "id" in a}
    internal = [a["href"][1:] for t, a in parsed.tags if t == "a" and a.get("href", "").startswith("#")]
    assert internal and set(internal) <= ids


def test_scenario_text_is_escaped(results, page):
    html, parsed = page
    assert ESCAPE_NAME not in html and "alert(2)</script>" not in html and "<img src=x>" not in html
    assert "<b>laps" not in html and "<tag>" not in html and "<i>with an error" not in html
    swept = SWEEP_GRID["reference.profile"][1]
    assert GROUP not in html and swept not in html  # group names and swept values too
    text = "".join(parsed.text)
    assert ESCAPE_NAME in text and "scenario failed to load: <img src=x>" in text  # shown, as text
    assert f"Comparison: {GROUP}" in text and swept in text
    assert list(parsed.with_attr("data-group")) == [GROUP]
    script_tags = [a for t, a in parsed.tags if t == "script"]
    n_plots = sum(len(s.figures) for s in parsed.sections.values())
    assert len(script_tags) == 3 + n_plots and sum(a.get("type") == "application/json" for a in script_tags) == n_plots


def test_no_absolute_local_paths(results, page):
    html, _ = page
    out = str(results[0].resolve())
    for path in {out, str(results[0]), str(Path.cwd()), str(Path.home()), "file:"}:
        assert path not in html
    assert 'while stepping circle &lt;b&gt;laps &amp; &quot;quotes&quot;/trace.csv' in html  # made relative


def test_links_point_to_existing_files(results, page):
    _, parsed = page
    hrefs = [unquote(a["href"]) for t, a in parsed.tags if t == "a" and not a["href"].startswith("#")]
    assert all((results[0] / h).is_file() for h in hrefs)
    folders = {p.parent.name for p in results[0].glob("*/trace.csv")}
    assert {h.split("/")[0] for h in hrefs if h.endswith("/trace.csv")} == folders  # every run, sweep runs too


def test_summary_header_and_failing_checks(results, page):
    _, parsed = page
    text = " ".join(parsed.text)
    assert "11 scenarios (6 in 1 sweep)" in text
    assert "5 passed" in text and "4 failed" in text and "2 error" in text and "1 regression" in text
    rmse = next(r for r in results[1] if r["scenario"] == "pi_tracking_observer")["metrics"]["rmse_omega"]
    assert f"✗ rmse_omega = {format_number(rmse)} (needs <= 0.001)" in text


def test_figures_follow_the_paper_with_the_envelope(results, page):
    out = results[0]
    figs = _scenario(page[1], "pi_tracking_observer")
    assert [f["kind"] for f in figs.figures] == ["line"] * 10 + ["xy"]  # its all-zero kf_failed is not plotted
    for j, state in enumerate(("vx", "vy", "omega")):
        spec = figs.plot(state)
        expected = [state, f"{state}_hat"] if state == "vy" else [state, f"{state}_ref", f"{state}_hat"]  # no vy_ref
        assert [s["name"] for s in spec["series"]] == expected
        assert spec["bounds"] == {"max": X_MAX[j], "min": X_MIN[j]} and spec["spans"] == [] and spec["markers"] == {}
    assert figs.plot("vy")["bands"] == [[0, 1]]
    trace = read_trace(out / "pi_tracking_observer" / "trace.csv")
    for j, name in enumerate(("delta", "a")):
        assert figs.plot(name)["bounds"] == {"max": U_MAX[j], "min": U_MIN[j]}
        rate = figs.plot(f"Δ{name}")
        assert rate["bounds"] == {"+Δmax": DU_MAX[j], "−Δmax": -DU_MAX[j]}
        du = np.diff(trace[name])
        got = values(rate["series"][0])
        span = du.max() - du.min()
        assert _near(np.nanmax(got), du.max(), span) and _near(np.nanmin(got), du.min(), span)
    for state in ("vx", "omega"):  # the tracking errors: the state minus its reference, the largest in the legend
        error = trace[state] - trace[f"{state}_ref"]
        spec = figs.plot(f"{state} − {state}_ref")
        assert spec["_title"].startswith("tracking error") and [s["name"] for s in spec["series"]] == [
            f"{state} − {state}_ref"]
        shown = downsample_minmax(trace["time"], error[:, None], 1000)[1][:, 0]
        assert values(spec["series"][0]) == pytest.approx(shown, abs=1e-4 * np.ptp(error))
        assert spec["series"][0]["idle"] == error[np.argmax(np.abs(error))] and spec["idle_label"] == "largest |error|"
    times = figs.plot("controller")
    assert [s["name"] for s in times["series"]] == ["controller", "estimator"]
    slowest = np.nanmax(values(times["series"][1]))  # min/max keeps the slowest step
    assert slowest == pytest.approx(np.nanmax(trace["est_time_s"]) * 1e3, rel=1e-3)


def test_optional_columns_are_tolerated(page):
    _, parsed = page
    open_loop = _scenario(parsed, "open_loop_steering_steps")  # no references, no estimator
    assert [s["name"] for s in open_loop.plot("vx")["series"]] == ["vx"]
    assert [s["name"] for s in open_loop.plot("controller")["series"]] == ["controller"]
    circle = next(f for f in _scenario(parsed, 'circle <b>laps & "quotes"').figures if f["kind"] == "xy")
    assert [p["name"] for p in circle["paths"]] == ["track centre", "left border", "right border", "car"]
    assert _scenario(parsed, ESCAPE_NAME).figures == []  # no folder: no plots, still listed


def test_track_laps_lateral_error_mode_and_fallbacks(results, page):
    rec = next(r for r in results[1] if r["scenario"] == 'circle <b>laps & "quotes"')
    section = _scenario(page[1], rec["scenario"])
    trace = read_trace(results[0] / rec["scenario"] / "trace.csv")
    laps = rec["metrics"]["lap_times_s"]
    header, *rows = section.table_with("lap")
    assert [c.text for c in header] == ["lap", "time [s]"]  # one row per lap (no sectors in this run)
    assert [[c.text for c in row] for row in rows] == [[str(i + 1), format_number(v)] for i, v in enumerate(laps)]
    assert [c.text for row in rows for c in row if "best" in c.classes] == [format_number(min(laps))]
    ey = section.plot("ey")
    assert ey["bounds"] == {"+half width": HALF_WIDTH, "−half width": -HALF_WIDTH}  # metrics' half width, not 0.4
    assert np.nanmax(np.abs(values(ey["series"][0]))) == pytest.approx(rec["metrics"]["max_abs_ey"], rel=1e-3)
    progress = downsample_minmax(trace["time"], trace["s"][:, None], 1000)[1][:, 0]
    assert values(section.plot("s")["series"][0]) == pytest.approx(progress, abs=1e-3)
    racing = np.flatnonzero(trace["mode"] == 1)
    span = [trace["time"][racing[0]], trace["time"][racing[-1]] + trace["time"][1]]  # held over the last step
    lines = [f for f in section.figures if f["kind"] == "line"]
    assert len(lines) == 13 and all(len(f["spans"]) == 1 and f["spans"][0] == pytest.approx(span) for f in lines)
    fallbacks = section.plot("MPC")
    assert [s["name"] for s in fallbacks["series"]] == ["MPC"]  # the circle run has no KF
    assert np.nansum(values(fallbacks["series"][0])) > 0 and np.nanmax(values(fallbacks["series"][0])) == 1


def test_baseline_overlay_and_regression_table(results, page):
    out, summary = results
    rec = next(r for r in summary if r["scenario"] == "pi_tracking_exact_observer")
    section = _scenario(page[1], rec["scenario"])
    accepted = read_trace(out / "pi_tracking_observer" / "trace.csv")  # the fixture's accepted trace
    t = accepted["time"]
    for name in ("vx", "vy", "omega", "delta", "a"):
        spec = next(f for f in section.figures if f["kind"] == "line" and "baseline" in [s["name"] for s in f["series"]]
                    and f["series"][0]["name"] == name)
        base = next(s for s in spec["series"] if s["name"] == "baseline")
        assert base["dash"] and base["style"] == ("steps" if name in ("delta", "a") else "line")
        want = downsample_minmax(t, np.column_stack([accepted[name]]), 1000)[1][:, 0]
        assert np.allclose(values(base), want, atol=1e-4 * np.ptp(want) + 1e-12)
    vy = section.plot("vy")
    assert [s["name"] for s in vy["series"]] == ["vy", "vy_hat", "baseline", "baseline vy_hat"]
    failing = {c["metric"]: c for c in rec["checks"] if c["metric"].startswith("baseline_") and not c["passed"]}
    assert "baseline_vy_hat" in failing and failing["baseline_vy_hat"]["value"] > 1
    assert vy["markers"] == {"✗ vy_hat": pytest.approx(failing["baseline_vy_hat"]["at_time"])}
    rows = section.table_with("signal")[1:]
    baseline = [c for c in rec["checks"] if c["metric"].startswith("baseline")]
    assert len(rows) == len(baseline)
    ordered = sorted(baseline, key=lambda c: (c["passed"], -c["value"]))  # regressions first, worst first
    assert [r[0].text for r in rows] == [c["metric"].removeprefix("baseline_") for c in ordered]
    assert [r[1].text for r in rows] == [format_number(c["value"]) for c in ordered]
    assert [r[3].text for r in rows] == ["failed" if not c["passed"] else "passed" for c in ordered]
    checks = section.table_with("metric")[1:]
    assert [r[0].text for r in checks] == ["rmse_vx"]  # the baseline checks are in their own table only
    row = next(r for r in page[1].sections["summary"].tables[0] if r[0].text == rec["scenario"])
    assert row[1].text == "failed regression"


def test_comparison_group_table_and_overlays(results, page):
    out, summary = results
    members = [r for r in summary if r.get("group") == GROUP]
    section = page[1].with_attr("data-group")[GROUP]
    rows = section.tables[0]  # a column per scenario, a row per block and metric (it fits the page)
    assert [c.text for c in rows[0]] == ["", "unit", *(m["scenario"] for m in members)]
    assert [r[0].text for r in rows[1:6]] == ["status", "plant", "estimator", "controller", "reference"]
    assert [c.text for c in rows[4][2:]] == [m["controller"] for m in members]
    records = [RunRecord.from_json(r) for r in members]
    shown = [m for m in KEY_METRICS if any(not math.isnan(metric_value(r, m.name)) for r in records)]
    assert [(r[0].text, r[1].text) for r in rows[6:]] == [(m.label, m.unit) for m in shown]
    for metric, row in zip(shown, rows[6:]):
        col = [metric_value(r, metric.name) for r in records]
        best = [i for i, cell in enumerate(row[2:]) if "best" in cell.classes]
        if np.ptp(col) > 0:
            assert best == [int(np.argmin(col))], metric.name
        else:
            assert best == []
    assert [f["_title"] for f in section.figures] == ["vx [m/s]", "ω [rad/s]", "v̂y [m/s]"]
    for spec, signal in zip(section.figures, ("vx", "omega", "vy_hat"), strict=True):
        assert [s["name"] for s in spec["series"]] == [m["scenario"] for m in members]
        for s, m in zip(spec["series"], members, strict=True):
            tr = read_trace(out / m["scenario"] / "trace.csv")
            want = downsample_minmax(tr["time"], tr[signal][:, None], 1000)[1][:, 0]
            assert np.allclose(values(s), want, atol=1e-4 * np.ptp(want) + 1e-12)
        assert len(set(spec["group"] for spec in section.figures)) == 1


def test_sweep_summary_row(results, page):
    runs = _sweep_runs(results[1])
    row = next(r for r in page[1].sections["summary"].tables[0] if r[0].text.startswith(SWEEP_BASE))
    passed = sum(r["status"] == "passed" for r in runs)
    fails = sum(not c["passed"] for r in runs for c in r["checks"])
    assert 0 < passed < len(runs) and row[1].text == f"{passed}/{len(runs)} passed"
    for col, name in ((2, "rmse_vx"), (3, "rmse_omega"), (4, "rmse_vy_hat"), (6, "ctrl_time_ms_median")):
        assert row[col].text == format_number(max(r["metrics"][name] for r in runs))  # the worst run's value
    assert row[9].text == f"{passed}/{len(runs)} runs✗ {SWEEP_LIMIT[0]} fails in {fails} runs"
    assert row[10].text == format_number(sum(r["metrics"]["wall_time_s"] for r in runs))


def _distribution_rows(section) -> dict[str, list]:
    return {r[0].text: r for r in section.table_with("metric")[1:]}


def test_sweep_distribution_matches_numpy(results, page):
    runs = _sweep_runs(results[1])
    section = page[1].with_attr("data-sweep")[SWEEP_BASE]
    rows = _distribution_rows(section)
    for metric in KEY_METRICS:
        v = np.array([metric_value(RunRecord.from_json(r), metric.name) for r in runs])
        if np.isnan(v).all():
            assert metric.label not in rows
            continue
        row = rows[metric.label]
        stats = [np.min(v), np.median(v), np.percentile(v, 90), np.max(v)]
        assert [c.text for c in row[2:7]] == [str(len(v)), *map(format_number, stats)], metric.name
        worst = worst_index(v, metric)
        if worst is None:
            assert row[7].text == "all equal"
        else:
            point = ", ".join(f"{k} = {v if isinstance(v, str) else format_number(v)}"
                              for k, v in runs[worst]["sweep"]["point"].items())
            assert row[7].text == runs[worst]["scenario"] + point


def test_sweep_worst_runs_are_shown_in_full_the_others_as_rows(results, page):
    runs = _sweep_runs(results[1])
    parsed = page[1]
    full = [n for n in parsed.with_attr("data-scenario") if n.startswith(SWEEP_BASE)]
    vy = [r["metrics"]["rmse_vy_hat"] for r in runs]
    assert runs[int(np.argmax(vy))]["scenario"] in full  # the criteria's metric comes first
    for name in full:
        assert "worst run of sweep" in "".join(_scenario(parsed, name).text)
    section = parsed.with_attr("data-sweep")[SWEEP_BASE]
    table = section.table_with("run")
    assert [c.text for c in table[0][1:3]] == list(SWEEP_GRID)
    assert [r[0].text for r in table[1:]] == [r["scenario"] for r in runs]
    for row, run in zip(table[1:], runs, strict=True):
        point = run["sweep"]["point"]
        assert [c.text for c in row[1:3]] == [format_number(point["estimator.d"]), point["reference.profile"]]
        assert row[3].text == run["status"]
        assert row[-1].text == "trace.csv · metrics.json"
    anchors = [a["id"] for t, a in parsed.tags if t == "span" and "data-run" in a]
    assert len(set(anchors)) == len(runs) and all(a.endswith("-row") for a in anchors)  # link targets of every run


def test_sweep_strip_plots_show_each_run_by_status(results, page):
    runs = _sweep_runs(results[1])
    section = page[1].with_attr("data-sweep")[SWEEP_BASE]
    (spec,) = section.titled("RMSE v̂y per run")
    assert positions(spec["x"]) == pytest.approx([r["sweep"]["index"] for r in runs])
    assert spec["bounds"] == {f"<= {SWEEP_LIMIT[2]}": SWEEP_LIMIT[2]}
    got = {s["name"]: values(s) for s in spec["series"]}
    assert set(got) == {r["status"] for r in runs} and all(s["style"] == "points" for s in spec["series"])
    vy = np.array([r["metrics"]["rmse_vy_hat"] for r in runs])
    for status, v in got.items():
        mine = np.array([r["status"] == status for r in runs])
        assert np.isnan(v[~mine]).all()
        assert np.allclose(v[mine], vy[mine], atol=1e-4 * np.ptp(vy))
    plotted = {f["_title"].removesuffix(" per run") for f in section.figures}
    records = [RunRecord.from_json(r) for r in runs]
    constant = {m.label for m in KEY_METRICS if np.ptp([metric_value(r, m.name) for r in records] or [0]) == 0}
    assert not plotted & constant  # constant metrics (all 0 violations) get no plot


def test_sweep_runs_outside_groups(results, page):
    """The sweep runs carry a group of their own; a sweep is compared in its section, not as a group."""
    assert any(r.get("group") and r.get("sweep") for r in results[1])
    assert list(page[1].with_attr("data-group")) == [GROUP]


def test_minimal_trace_and_missing_summary(tmp_path):
    with pytest.raises(InputError, match="summary.json"):
        write_report(tmp_path)
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "trace.csv").write_text("time,vx,delta\n0,1.0,0\n0.0333,,0.01\n0.0667,1.1,nan\n")
    rec = {"scenario": "s", "status": "passed", "error": None, "metrics": {"rmse_vx": None}, "checks": []}
    (tmp_path / "s" / "metrics.json").write_text(json.dumps(rec))
    (tmp_path / "summary.json").write_text(json.dumps([rec]))
    (tmp_path / "index.html").write_text("old")
    out = write_report(tmp_path)
    figs = _scenario(Page(out.read_text()), "s").figures
    assert [f["series"][0]["name"] for f in figs] == ["vx", "delta", "Δdelta"]
    assert figs[0]["series"][0]["values"] == [1, None, 1.1]
    assert sorted(os.listdir(tmp_path)) == ["index.html", "s", "summary.json"]  # replaced, no temp file left


def test_page_size_budget(results):
    """11 runs (4 of 120 s), a group, a baseline and a sweep stay under 1.2 MB (13 plots a run on a track) thanks to
    min/max downsampling and showing only the sweep's worst runs in full."""
    size = (results[0] / "index.html").stat().st_size
    trace_bytes = sum(p.stat().st_size for p in results[0].glob("*/*.csv"))
    assert size < 1_200_000 and size < trace_bytes / 3
    assert re.search(r"uPlot \(v1\.\d+\.\d+\)", (results[0] / "index.html").read_text())


def test_large_sweep_is_one_summary_row_and_stays_small(large_sweep):
    out, records = large_sweep
    html = (out / "index.html").read_text(encoding="utf-8")
    parsed = Page(html)
    assert len(html.encode()) < 650_000  # 3 runs in full (with their tracking errors), 200 table rows
    rows = parsed.sections["summary"].tables[0][1:]
    assert [r[0].text for r in rows] == [records[0]["scenario"], f"{LARGE_SWEEP}sweep · {LARGE_RUNS} runs · worst values"]
    assert len(parsed.with_attr("data-scenario")) == 1 + SWEEP_FULL_RUNS
    section = parsed.with_attr("data-sweep")[LARGE_SWEEP]
    assert len(section.table_with("run")) == 1 + LARGE_RUNS
    assert re.search(r"<details><summary>all 200 runs</summary>", html)  # collapsed
    assert "&lt;p17&gt;" in html and "<p17>" not in html
    runs = records[1:]
    row = _distribution_rows(section)["RMSE vx"]
    v = [r["metrics"]["rmse_vx"] for r in runs]
    assert [c.text for c in row[3:7]] == [format_number(f(v)) for f in (np.min, np.median,
                                                                        lambda a: np.percentile(a, 90), np.max)]
    assert "repetition" in [c.text for c in section.table_with("run")[0]]


def test_missing_or_mismatched_baseline_is_a_regression(tmp_path):
    """The runner's checks when there is no accepted trace, or one of another length (testbench.baseline)."""
    checks = {"a": [{"metric": "baseline", "op": "exists", "limit": "trace.csv", "value": None, "passed": False}],
              "b": [{"metric": "baseline_length", "op": "==", "limit": 300, "value": 299, "passed": False}]}
    summary = [{"scenario": k, "status": "failed", "error": None, "metrics": {}, "checks": c, "sweep": None}
               for k, c in checks.items()]
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    parsed = Page(write_report(tmp_path).read_text())
    assert "2 regressions" in " ".join(parsed.text)
    for name, signal, text in (("a", "baseline", "no accepted trace"), ("b", "length", "299 rows, accepted 300")):
        (row,) = _scenario(parsed, name).table_with("signal")[1:]
        assert [c.text for c in row] == [signal, text, "—", "failed"]


def test_truth_reference_and_estimate_are_told_apart_and_captions_say_what_is_shaded(page):
    figs = _scenario(page[1], "pi_tracking_observer")
    styles = {s["name"]: s["dash"] for s in figs.plot("vx")["series"]}
    assert styles == {"vx": False, "vx_ref": True, "vx_hat": "dot"}  # solid, dashed, dotted
    titles = [f["_title"] for f in figs.figures]
    assert titles[:2] == ["vx [m/s]", "vy [m/s] — estimate (dotted) vs true (shaded: estimation error)"]
    circle = [f["_title"] for f in _scenario(page[1], 'circle <b>laps & "quotes"').figures]
    assert circle[:2] == ["vx [m/s] (shaded: racing mode)", "vy [m/s] (shaded: racing mode)"]
    everywhere = [f["_title"] for section in page[1].sections.values() for f in section.figures]
    assert [t for t in everywhere if t.count("shaded") > 1] == []  # once "(shaded: error) (shaded: racing mode)"


def test_every_metric_and_check_shows_its_unit(page):
    from testbench.metrics import unit_of

    section = _scenario(page[1], "pi_tracking_observer")
    checks = section.table_with("metric")
    assert [c.text for c in checks[0]] == ["metric", "op", "limit", "value", "unit", "result"]
    assert [(r[0].text, r[4].text) for r in checks[1:]] == [(r[0].text, unit_of(r[0].text)) for r in checks[1:]]
    assert {r[0].text: r[4].text for r in checks[1:]}["rmse_vx"] == "m/s"
    grid = page[0].split('data-scenario="pi_tracking_observer"', 1)[1].split('<div class="kv">', 1)[1].split(
        "</div></div>", 1)[0]
    shown = dict(re.findall(r"<span>([a-z_0-9]+)</span><span>[^<]*(?: <small>([^<]*)</small>)?</span>", grid))
    assert shown["rmse_vx"] == "m/s" and shown["rate_violations"] == "steps" and shown["realtime_factor"] == "×"
    assert all(unit == unit_of(name) for name, unit in shown.items())


def test_the_xy_plot_draws_the_path_and_the_cones(tmp_path):
    """A run with path.csv and cones.csv (an ISO 3888-2 run): the reference path under the car's path, the cones as
    dots (those hit in red), and a second, laterally stretched view of the course."""
    from testbench.report.figures import CONE, CONE_HIT, RunViews, run_figures

    t = np.arange(90) / 30.0
    trace = {"time": t, "X": 1.5 * t, "Y": 0.1 * np.sin(t), "psi": np.zeros_like(t), "vx": np.full_like(t, 1.5),
             "vy": np.zeros_like(t)}
    cones = {"X": np.array([1.0, 1.0, 2.0]), "Y": np.array([-0.1, 0.1, 0.2]), "hit": np.array([0.0, 1.0, 0.0])}
    views = RunViews(path={"X": 1.5 * t, "Y": np.zeros_like(t)}, cones=cones, half_width=None)
    figs = [json.loads(f.split('<script type="application/json">', 1)[1].split("</script>", 1)[0])
            for f in run_figures(trace, views) if "tb-plot" in f]
    xy, course = [f for f in figs if f["kind"] == "xy"]
    names = [p["name"] for p in xy["paths"]]
    assert names == ["reference path", "car", "cones", "cones hit"] and xy["paths"][0]["dash"] is True
    dots = {p["name"]: p for p in xy["paths"] if p.get("points")}
    assert dots["cones"]["x"] == [1, 2] and dots["cones"]["color"] == CONE
    assert dots["cones hit"]["y"] == [0.1] and dots["cones hit"]["color"] == CONE_HIT
    assert xy["equal"] is True and course["equal"] is False and course["paths"] == xy["paths"]


def test_a_run_that_ended_on_its_stop_condition_says_so(tmp_path):
    record = {"scenario": "stop", "status": "passed", "error": None, "metrics": {"stop_time_s": 3.4667},
              "checks": [], "stopped": {"time": 3.4667, "condition": "vx < 0.001 from t = 2 s for 1 s"}}
    (tmp_path / "summary.json").write_text(json.dumps([record]))
    html = write_report(tmp_path).read_text(encoding="utf-8")
    assert "ended early at t = 3.467 s on its stop condition: vx &lt; 0.001 from t = 2 s for 1 s" in html
    assert "<span>stop_time_s</span><span>3.467 <small>s</small></span>" in html


def test_the_lap_table_has_a_column_per_sector_with_the_best_of_each():
    from testbench.report.suite import _lap_table

    html = _lap_table({"lap_times_s": [10.0, 9.5], "sector_times_s": [3.0, 3.5, 3.5, 3.25, 3.0, 3.25]})
    page = Page(f'<section id="x">{html}</section>')
    header, *rows = page.sections["x"].table_with("lap")
    assert [c.text for c in header] == ["lap", "time [s]", "sector 1 [s]", "sector 2 [s]", "sector 3 [s]"]
    assert [[c.text for c in row] for row in rows] == [["1", "10", "3", "3.5", "3.5"], ["2", "9.5", "3.25", "3", "3.25"]]
    assert [[c.text for c in row if "best" in c.classes] for row in rows] == [["3"], ["9.5", "3", "3.25"]]
    assert _lap_table({"lap_times_s": []}) is None
