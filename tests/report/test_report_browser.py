"""The report in a real browser: headless Chromium loads index.html and the page checks itself.

The page's runtime writes {scenarios, plots, rendered, errors} into div#selfcheck (window.onerror,
unhandled rejections and console.error are captured); with the hash #selfcheck it draws every plot at once.
Chromium's --dump-dom gives the resulting DOM, --enable-logging=stderr shows any console output.
"""
from __future__ import annotations

import json
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest

from testbench.report.suite import read_trace

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)")


def _chromium(url: str, profile: Path, *extra: str, size: str = "1400,2000") -> subprocess.CompletedProcess:
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars",
           f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0", "--virtual-time-budget=5000",
           f"--window-size={size}", *extra, url]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=True)


class _Dom(HTMLParser):
    """From a dumped DOM: the self-check JSON and, per figure.tb-plot, whether it holds a canvas."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.selfcheck = ""
        self.figures: list[dict] = []
        self._in_check = False
        self._depth = 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "div" and a.get("id") == "selfcheck":
            self._in_check = True
        if tag == "figure" and "tb-plot" in a.get("class", ""):
            self.figures.append({"title": a.get("data-title"), "canvas": False})
            self._depth = 1
        elif self._depth and tag == "figure":
            self._depth += 1
        if self._depth and tag == "canvas":
            self.figures[-1]["canvas"] = True

    def handle_endtag(self, tag):
        if tag == "div":
            self._in_check = False
        if self._depth and tag == "figure":
            self._depth -= 1

    def handle_data(self, data):
        if self._in_check:
            self.selfcheck += data


def _load(results_dir: Path, profile: Path, hash_: str, size: str = "1400,2000") -> tuple[dict, _Dom, str]:
    run = _chromium((results_dir / "index.html").as_uri() + hash_, profile, "--dump-dom", size=size)
    dom = _Dom()
    dom.feed(run.stdout)
    assert dom.selfcheck, "the page wrote no self-check (did its script run?)"
    return json.loads(dom.selfcheck), dom, run.stderr


def _all_rendered(page: Path, check: dict, dom: _Dom, log: str) -> None:
    assert check["errors"] == []
    assert [line for line in log.splitlines() if ":CONSOLE" in line] == []  # the page logs nothing
    n_source = page.read_text().count('<figure class="tb-plot" data-title=')
    assert check["plots"] == check["rendered"] == len(dom.figures) == n_source
    assert all(f["canvas"] for f in dom.figures), [f["title"] for f in dom.figures if not f["canvas"]]


def test_every_scenario_listed_and_every_plot_rendered(results, tmp_path):
    out, summary = results
    check, dom, log = _load(out, tmp_path / "profile", "#selfcheck")
    _all_rendered(out / "index.html", check, dom, log)
    singles = [r["scenario"] for r in summary if not r.get("sweep")]
    sweep = [r["scenario"] for r in summary if r.get("sweep")]
    assert check["scenarios"][: len(singles)] == singles and set(check["scenarios"][len(singles):]) <= set(sweep)
    assert check["runs"] == sweep  # every sweep run has its row
    full_runs = len(check["scenarios"]) - len(singles)
    strips = len([f for f in dom.figures if f["title"].endswith(" per run")])  # one per varying metric (timing!)
    # 4 scenarios with a trace and the sweep's runs in full: 9 each, +3 on the track; 3 group overlays
    assert 1 <= full_runs <= 3 and strips >= 3 and check["plots"] == (4 + full_runs) * 9 + 3 + 3 + strips


def test_identification_page_renders(identification, tmp_path):
    page, _ = identification
    run = _chromium(page.as_uri() + "#selfcheck", tmp_path / "profile", "--dump-dom")
    dom = _Dom()
    dom.feed(run.stdout)
    check = json.loads(dom.selfcheck)
    _all_rendered(page, check, dom, run.stderr)
    assert check["plots"] == 5 + 3 + 3  # MFs per input, coverage and training per sub-system


def test_link_into_a_collapsed_run_table_opens_it(large_sweep, tmp_path):
    out, records = large_sweep
    html = (out / "index.html").read_text()
    row = re.search(r'<span id="([^"]+-row)" data-run="big_sweep--150"', html).group(1)
    closed, _, _ = _load(out, tmp_path / "closed", "")
    opened, _, log = _load(out, tmp_path / "opened", "#" + row)
    assert closed["errors"] == opened["errors"] == [] and ":CONSOLE" not in log
    assert opened["opened"] == closed["opened"] + 1


def test_plots_render_lazily(results, tmp_path):
    check, _, log = _load(results[0], tmp_path / "profile", "", size="1400,1000")
    assert check["errors"] == [] and ":CONSOLE" not in log
    assert 0 < check["rendered"] < check["plots"]  # the first scenario's plots near the top only


INTERACT = """<script>
document.addEventListener("DOMContentLoaded", function () {  // runs after the report's own start()
  var out = {}, steps = [], a, b, xy, c;
  function fire(type, el, fx, fy) {
    var r = el.getBoundingClientRect();
    el.dispatchEvent(new MouseEvent(type, {bubbles: true, cancelable: true, view: window, button: 0, buttons: 1,
                                           movementX: 1, movementY: 1,  // uPlot ignores 0-distance moves
                                           clientX: r.left + fx * r.width, clientY: r.top + fy * r.height}));
  }
  steps.push(function () {
    var figs = window.tbReport.figures();
    var lines = figs.filter(function (f) {
      var section = f.fig.closest("[data-scenario]");
      return f.chart && f.chart.uplot && section && section.getAttribute("data-scenario") === "open_loop_steering_steps";
    });
    a = lines[0].chart.uplot; b = lines[1].chart.uplot;
    xy = figs.filter(function (f) { return f.chart && f.chart.view; })[0]; c = xy.fig.querySelector("canvas");
    out.full = [a.scales.x.min, a.scales.x.max];
    fire("mousedown", a.over, 0.2, 0.5); fire("mousemove", a.over, 0.5, 0.5);
  });
  steps.push(function () { fire("mouseup", a.over, 0.5, 0.5); });  // uPlot applies scales after a microtask
  steps.push(function () {
    out.zoomed = [a.scales.x.min, a.scales.x.max];
    out.peer = [b.scales.x.min, b.scales.x.max];
    fire("dblclick", a.over, 0.5, 0.5);
  });
  steps.push(function () {
    out.reset = [a.scales.x.min, a.scales.x.max];
    out.peer_reset = [b.scales.x.min, b.scales.x.max];
    a.root.querySelectorAll(".u-legend .u-series")[1].querySelector("th").click();
    out.shown = a.series[1].show;
    out.xy_full = xy.chart.view();
    fire("mousedown", c, 0.3, 0.3); fire("mousemove", c, 0.6, 0.6); fire("mouseup", c, 0.6, 0.6);
    out.xy_zoomed = xy.chart.view();
    fire("dblclick", c, 0.5, 0.5);
    out.xy_reset = xy.chart.view();
  });
  function run(i) {
    try {
      if (i < steps.length) { steps[i](); return setTimeout(function () { run(i + 1); }, 100); }
    } catch (e) { out.error = String(e && e.stack || e); }
    var d = document.createElement("pre"); d.id = "interaction"; d.textContent = JSON.stringify(out);
    document.body.appendChild(d);
  }
  run(0);
});
</script>"""


def test_zoom_reset_and_legend_toggle(results, tmp_path):
    """Synthetic mouse events: drag zooms (and the scenario's other plots follow), double click resets."""
    page = tmp_path / "interact.html"
    source = (results[0] / "index.html").read_text(encoding="utf-8")
    page.write_text(source.replace("</body>", INTERACT + "</body>"), encoding="utf-8")
    run = _chromium(page.as_uri() + "#selfcheck", tmp_path / "profile", "--dump-dom")
    got = json.loads(run.stdout.split('<pre id="interaction">', 1)[1].split("</pre>", 1)[0])
    assert "error" not in got, got.get("error")
    t_end = read_trace(results[0] / "open_loop_steering_steps" / "trace.csv")["time"][-1]
    assert got["full"] == pytest.approx([0.0, t_end], abs=1e-6)  # the runtime rebuilt the time grid
    (lo, hi), (zlo, zhi) = got["full"], got["zoomed"]
    assert lo < zlo < zhi < hi and zhi - zlo < 0.5 * (hi - lo)
    assert got["peer"] == got["zoomed"] and got["reset"] == got["peer_reset"] == got["full"]
    assert got["shown"] is False
    full, zoomed = got["xy_full"], got["xy_zoomed"]
    assert full[0] < zoomed[0] < zoomed[1] < full[1] and full[2] < zoomed[2] < zoomed[3] < full[3]
    assert got["xy_reset"] == full


def test_screenshot(results, tmp_path):
    """A PNG for a human look at the layout (not asserted on pixels)."""
    png = tmp_path / "report.png"
    _chromium((results[0] / "index.html").as_uri(), tmp_path / "profile", f"--screenshot={png}")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


LAYOUT = """<script>
document.addEventListener("DOMContentLoaded", function () { setTimeout(function () {  // after every plot is drawn
  var W = document.documentElement.clientWidth, out = {width: W, page: document.documentElement.scrollWidth,
      outside: [], overflowing: [], duplicates: []};
  function clipped(el) {
    for (var p = el.parentElement; p; p = p.parentElement)
      if (["auto", "scroll", "hidden"].indexOf(getComputedStyle(p).overflowX) >= 0) return true;
    return false;
  }
  document.querySelectorAll("body *").forEach(function (el) {
    var r = el.getBoundingClientRect();
    if (r.width && (r.left < -0.5 || r.right > W + 0.5) && !clipped(el))
      out.outside.push(el.tagName + "." + el.className);
    if (getComputedStyle(el).overflowX === "auto" && el.scrollWidth > el.clientWidth + 1) {
      var section = el.closest("section");
      var inner = el.querySelector("table");
      out.overflowing.push([section ? section.id : "", inner ? inner.className : ""]);
    }
  });
  window.tbReport.figures().forEach(function (f) {
    if (!f.chart || !f.chart.uplot) return;
    f.chart.uplot.axes.forEach(function (axis, i) {
      var labels = (axis._values || []).filter(function (v) { return v !== "" && v !== null; });
      if (new Set(labels).size !== labels.length) out.duplicates.push([f.fig.getAttribute("data-title"), i, labels]);
    });
  });
  var d = document.createElement("pre");
  d.id = "layout"; d.textContent = JSON.stringify(out); document.body.appendChild(d);
}, 500); });
</script>"""


@pytest.mark.parametrize("width", [1024, 1440])
def test_the_page_fits_the_window_and_tick_labels_differ(results, tmp_path, width):
    """At 1024 and 1440 px: nothing sticks out of the window (tables wrap, or scroll inside their card), the
    summary and the comparison table fit without scrolling, and no axis of any plot repeats a tick label (the
    sweep strip plots once showed 0.001, 0.001)."""
    page = tmp_path / "layout.html"
    page.write_text((results[0] / "index.html").read_text(encoding="utf-8").replace("</body>", LAYOUT + "</body>"),
                    encoding="utf-8")
    run = _chromium(page.as_uri() + "#selfcheck", tmp_path / "profile", "--dump-dom", size=f"{width},1200")
    got = json.loads(run.stdout.split('<pre id="layout">', 1)[1].split("</pre>", 1)[0])
    assert got["width"] == width and got["page"] == width  # no horizontal scrolling of the page
    assert got["outside"] == []
    assert [o for o in got["overflowing"] if o[0] == "summary" or "compare" in o[1]] == []
    assert got["duplicates"] == []


TIMING = """<script>
window.addEventListener("load", function () {  // after the report's start(): the first screen is drawn
  var nav = performance.getEntriesByType("navigation")[0];
  var d = document.createElement("pre"); d.id = "timing";
  d.textContent = JSON.stringify({load_ms: performance.now(), dom_ms: nav.domContentLoadedEventEnd});
  document.body.appendChild(d);
});
</script>"""


def test_a_2000_run_sweep_page_is_small_opens_fast_and_lists_every_run(huge_sweep, tmp_path):
    """Under 5 MB, open (parsed, scripts run, the first screen drawn) in under 2 s of real time in headless
    Chromium, and every run a row of the sweep's table (linked to its files, or to its section)."""
    out, names, report_s = huge_sweep
    html = (out / "index.html").read_text(encoding="utf-8")
    size = len(html.encode())
    page = out / "timed.html"  # beside index.html: the same relative links
    page.write_text(html.replace("</body>", TIMING + "</body>"), encoding="utf-8")
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={tmp_path / 'p'}",
           "--window-size=1400,1000", "--dump-dom", page.as_uri()]  # real time: no virtual time budget
    dom = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=True).stdout
    timing = json.loads(dom.split('<pre id="timing">', 1)[1].split("</pre>", 1)[0])
    print(f"2000-run sweep: page {size / 1e6:.2f} MB, report written in {report_s:.2f} s, opened in "
          f"{timing['load_ms']:.0f} ms (DOM ready {timing['dom_ms']:.0f} ms)")
    assert size < 5_000_000
    assert timing["load_ms"] < 2000
    check, _, log = _load(out, tmp_path / "check", "")
    assert check["errors"] == [] and ":CONSOLE" not in log
    assert check["runs"] == names  # every run has its row in the sweep's table, in run order
    rows = re.findall(r'<span id="[^"]+-row" data-run="([^"]+)"></span>(<a href="#[^"]+">)?', html)
    assert [r[0] for r in rows] == names
    full = {r[0] for r in rows if r[1]}  # linked to their full section: the sweep's worst runs
    assert 1 <= len(full) <= 3 and all(f'data-scenario="{n}"' in html for n in full)
    for name in names[::97]:  # the others link to their files
        assert f'href="{name}/trace.csv"' in html and f'href="{name}/metrics.json"' in html
