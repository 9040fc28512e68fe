"""The suite report (testbench.report.suite) on a results folder built from real BARC simulations."""
from __future__ import annotations

import json
import os
import re
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest
from report_fixtures import ESCAPE_NAME

from testbench.envelope import DU_MAX, U_MAX, U_MIN, X_MAX, X_MIN
from testbench.errors import InputError
from testbench.report import write_report
from testbench.report.html import format_number
from testbench.report.suite import read_trace


class _Page(HTMLParser):
    """Collects the sections (data-scenario), their figures' JSON payloads, all text and all start tags."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.sections: dict[str, list[dict]] = {}
        self.text: list[str] = []
        self.tags: list[tuple[str, dict]] = []
        self._section: str | None = None
        self._json = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        if tag == "section" and "data-scenario" in a:
            self._section = a["data-scenario"]
            self.sections[self._section] = []
        self._json = tag == "script" and a.get("type") == "application/json"

    def handle_data(self, data):
        if self._json:
            self.sections[self._section].append(json.loads(data))
        else:
            self.text.append(data)

    def handle_endtag(self, tag):
        self._json = False


@pytest.fixture(scope="module")
def page(results) -> tuple[str, _Page]:
    html = (results[0] / "index.html").read_text(encoding="utf-8")
    parsed = _Page()
    parsed.feed(html)
    return html, parsed


def _plot(figs: list[dict], first_series: str) -> dict:
    (spec,) = [f for f in figs if f["kind"] == "line" and f["series"][0]["name"] == first_series]
    return spec


def test_every_scenario_has_a_section_and_a_summary_row(results, page):
    _, parsed = page
    names = [r["scenario"] for r in results[1]]
    assert list(parsed.sections) == names
    anchors = {a["href"][1:] for t, a in parsed.tags if t == "a" and a.get("href", "").startswith("#s")} - {"summary"}
    ids = {a["id"] for t, a in parsed.tags if t == "section" and "data-scenario" in a}
    assert anchors == ids and len(ids) == len(names)


def test_scenario_text_is_escaped(page):
    html, parsed = page
    assert ESCAPE_NAME not in html and "alert(2)</script>" not in html and "<img src=x>" not in html
    assert "<b>laps" not in html and "<tag>" not in html and "<i>with an error" not in html
    text = "".join(parsed.text)
    assert ESCAPE_NAME in text and "scenario failed to load: <img src=x>" in text  # shown, as text
    script_tags = [a for t, a in parsed.tags if t == "script"]
    n_plots = sum(len(f) for f in parsed.sections.values())
    assert len(script_tags) == 3 + n_plots and sum(a.get("type") == "application/json" for a in script_tags) == n_plots


def test_no_absolute_local_paths(results, page):
    html, _ = page
    out = str(results[0].resolve())
    for path in {out, str(results[0]), str(Path.cwd()), str(Path.home()), "file:"}:
        assert path not in html
    assert 'while stepping circle &lt;b&gt;laps &amp; &quot;quotes&quot;/trace.csv' in html  # made relative


def test_links_point_to_existing_files(results, page):
    _, parsed = page
    hrefs = [a["href"] for t, a in parsed.tags if t == "a" and not a["href"].startswith("#")]
    assert len(hrefs) == 2 * 2 * 4  # trace.csv + metrics.json, in the table and the section, 4 folders
    assert all((results[0] / unquote(h)).is_file() for h in hrefs)


def test_summary_header_and_failing_checks(results, page):
    _, parsed = page
    text = " ".join(parsed.text)
    assert "5 scenarios" in text and "2 passed" in text and "1 failed" in text and "2 error" in text
    rmse = next(r for r in results[1] if r["scenario"] == "pi_tracking_observer")["metrics"]["rmse_omega"]
    assert f"✗ rmse_omega = {format_number(rmse)} (needs <= 0.001)" in text


def test_figures_follow_the_paper_with_the_envelope(results, page):
    out = results[0]
    _, parsed = page
    figs = parsed.sections["pi_tracking_observer"]
    assert [f["kind"] for f in figs] == ["line"] * 8 + ["xy"]
    for j, state in enumerate(("vx", "vy", "omega")):
        spec = _plot(figs, state)
        expected = [state, f"{state}_hat"] if state == "vy" else [state, f"{state}_ref", f"{state}_hat"]  # no vy_ref
        assert [s["name"] for s in spec["series"]] == expected
        assert spec["bounds"] == {"max": X_MAX[j], "min": X_MIN[j]}
    assert _plot(figs, "vy")["bands"] == [[0, 1]]
    trace = read_trace(out / "pi_tracking_observer" / "trace.csv")
    for j, name in enumerate(("delta", "a")):
        assert _plot(figs, name)["bounds"] == {"max": U_MAX[j], "min": U_MIN[j]}
        rate = _plot(figs, f"Δ{name}")
        assert rate["bounds"] == {"+Δmax": DU_MAX[j], "−Δmax": -DU_MAX[j]}
        du = np.diff(trace[name])
        got = np.array([v for v in rate["series"][0]["values"] if v is not None])
        span = du.max() - du.min()
        assert abs(got.max() - du.max()) <= 1e-4 * span and abs(got.min() - du.min()) <= 1e-4 * span
    times = _plot(figs, "controller")
    assert [s["name"] for s in times["series"]] == ["controller", "estimator"]
    slowest = np.nanmax(np.array(times["series"][1]["values"], dtype=float))  # min/max keeps the slowest step
    assert slowest == pytest.approx(np.nanmax(trace["est_time_s"]) * 1e3, rel=1e-3)


def test_optional_columns_are_tolerated(results, page):
    _, parsed = page
    open_loop = parsed.sections["open_loop_steering_steps"]  # no references, no estimator
    assert [s["name"] for s in _plot(open_loop, "vx")["series"]] == ["vx"]
    assert [s["name"] for s in _plot(open_loop, "controller")["series"]] == ["controller"]
    circle = next(f for f in parsed.sections['circle <b>laps & "quotes"'] if f["kind"] == "xy")
    assert [p["name"] for p in circle["paths"]] == ["track centre", "left border", "right border", "car"]
    assert parsed.sections[ESCAPE_NAME] == []  # no folder: no plots, still listed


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
    parsed = _Page()
    parsed.feed(out.read_text())
    figs = parsed.sections["s"]
    assert [f["series"][0]["name"] for f in figs] == ["vx", "delta", "Δdelta"]
    assert figs[0]["series"][0]["values"] == [1, None, 1.1]
    assert sorted(os.listdir(tmp_path)) == ["index.html", "s", "summary.json"]  # replaced, no temp file left


def test_page_size_budget(results):
    """4 scenarios of 120 s (3600 rows each) stay well under a megabyte thanks to min/max downsampling."""
    size = (results[0] / "index.html").stat().st_size
    trace_bytes = sum(p.stat().st_size for p in results[0].glob("*/trace.csv"))
    assert size < 900_000 and size < trace_bytes / 2
    assert re.search(r"uPlot \(v1\.\d+\.\d+\)", (results[0] / "index.html").read_text())
