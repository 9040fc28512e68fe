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
from html import unescape
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from conftest import LONG_NAMES, WIDE_COLUMNS, WIDE_ROWS
from pages import Page, positions

from testbench.report.html import format_number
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
    # 4 scenarios with a trace and the sweep's runs in full: 9 each, +2 tracking errors but in the open-loop run,
    # +3 on the track; 3 group overlays
    closed_loop = 3 + full_runs
    assert 1 <= full_runs <= 3 and strips >= 3
    assert check["plots"] == (4 + full_runs) * 9 + 2 * closed_loop + 3 + 3 + strips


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


# ---------------------------------------------------------------- readability, measured in the browser

def _measure(page: Path, tmp_path: Path, body: str, width: int, height: int = 1200) -> dict:
    """Run the JS function `body` in a copy of `page` (beside it: the same links) once every plot is drawn, at
    a window `width` px wide, and return what it returned (JSON)."""
    probe = page.parent / f"measure-{width}.html"
    script = ("<script>document.addEventListener('DOMContentLoaded', function () { setTimeout(function () {"
              "var out; try { out = (function () {" + body + "})(); } catch (e) { out = {error: String(e.stack || e)}; }"
              "var d = document.createElement('pre'); d.id = 'measure'; d.textContent = JSON.stringify(out);"
              "document.body.appendChild(d); }, 500); });</script>")
    probe.write_text(page.read_text(encoding="utf-8").replace("</body>", script + "</body>"), encoding="utf-8")
    run = _chromium(probe.as_uri() + "#selfcheck", tmp_path / f"profile-{width}", "--dump-dom", size=f"{width},{height}")
    got = json.loads(unescape(run.stdout.split('<pre id="measure">', 1)[1].split("</pre>", 1)[0]))
    assert "error" not in got, got.get("error")
    return got


HEAT = """
return Array.prototype.map.call(document.querySelectorAll("figure.tb-heat"), function (fig) {
  var box = fig.querySelector(".scroll"), note = fig.querySelector(".heat-off");
  function hidden() {  // the columns with a failing cell that lie (partly) outside the scroll box
    var b = box.getBoundingClientRect(), out = {};
    fig.querySelectorAll("td.outside").forEach(function (td) {
      var r = td.getBoundingClientRect();
      if (r.left < b.left - 0.5 || r.right > b.right + 0.5) out[td.cellIndex] = 1;
    });
    return Object.keys(out).length;
  }
  var shown = !!note && !note.hidden && note.getBoundingClientRect().height > 0;
  var m = {title: fig.getAttribute("data-title"), failing: fig.querySelectorAll("td.outside").length,
           hidden: hidden(), note: shown ? note.textContent : null, hint: fig.querySelector(".hint").textContent,
           overflows: box.scrollWidth > box.clientWidth + 1};
  if (shown) { note.click(); m.hidden_after_click = hidden(); }
  return m;
});
"""


@pytest.mark.parametrize("width", [1024, 1440])
def test_a_failing_heat_map_column_is_never_hidden_silently(wide_sweep, tmp_path, width):
    """A heat map of 24 columns, failing in the last two: at 1024 and 1440 px every failing column is in view,
    or a note above the map says how many are out of view (a click scrolls to them); the hint names them."""
    maps = _measure(wide_sweep / "index.html", tmp_path, HEAT, width)
    (omega,) = [m for m in maps if m["title"].startswith("RMSE ω")]
    assert omega["failing"] == 2 * len(WIDE_ROWS)  # ✗ in every row of the last two columns
    for m in maps:
        if m["hidden"]:
            assert m["note"] is not None and m["note"].startswith(f"✗ {m['hidden']} failing column")
            assert "out of view →" in m["note"] and m["hidden_after_click"] < m["hidden"]
        else:
            assert m["note"] is None
    if width == 1024:
        assert omega["overflows"] and omega["hidden"] == 2  # the case the note is for
    assert omega["hint"].endswith(f"✗ in controller.kp_yaw = {format_number(WIDE_COLUMNS[-2])}, "
                                  f"{format_number(WIDE_COLUMNS[-1])}")


ERRORS = """
var out = {};
window.tbReport.figures().forEach(function (f) {
  var section = f.fig.closest("[data-scenario]"), u = f.chart && f.chart.uplot;
  if (!u || !section || section.getAttribute("data-scenario") !== "pi_tracking_observer") return;
  out[f.fig.getAttribute("data-title")] = {y: [u.scales.y.min, u.scales.y.max],
    legend: Array.prototype.map.call(u.root.querySelectorAll(".u-legend .u-series"), function (tr) {
      return [tr.querySelector(".u-label").textContent, tr.querySelector(".u-value").textContent]; })};
});
return out;
"""


def test_tracking_errors_are_plotted_on_their_own_scale(results, tmp_path):
    """vx − vx_ref and ω − ω_ref get plots whose y axis spans the error (on vx's axis, which spans the envelope,
    an error of a few cm/s is a line's width); the legend shows the largest error with its sign."""
    out, _ = results
    trace = read_trace(out / "pi_tracking_observer" / "trace.csv")
    plots = _measure(out / "index.html", tmp_path, ERRORS, 1440)
    for state, title in (("vx", "vx [m/s]"), ("omega", "ω [rad/s]")):
        error = trace[state] - trace[f"{state}_ref"]
        (name,) = [t for t in plots if t.startswith("tracking error") and "_ref [" in t and t.split()[2] ==
                   title.split()[0]]
        lo, hi = plots[name]["y"]
        assert lo <= np.nanmin(error) and np.nanmax(error) <= hi and hi - lo < 1.3 * np.ptp(error)
        state_lo, state_hi = plots[title]["y"]
        assert state_hi - state_lo > 3 * (hi - lo)  # the state's own plot: the error is much smaller there
        largest = error[np.nanargmax(np.abs(error))]
        assert plots[name]["legend"][0] == ["time [s]", "largest |error|"]
        assert plots[name]["legend"][1][0] == f"{state} − {state}_ref"
        assert float(plots[name]["legend"][1][1]) == pytest.approx(largest, rel=1e-3)


LEGENDS = """
var out = [];
window.tbReport.figures().forEach(function (f) {
  var u = f.chart && f.chart.uplot;
  if (!u) return;
  var cells = function () { return Array.prototype.map.call(u.root.querySelectorAll(".u-legend .u-value"),
                                                            function (td) { return td.textContent; }); };
  var section = f.fig.closest("[data-scenario]");
  out.push({title: f.fig.getAttribute("data-title"), scenario: section && section.getAttribute("data-scenario"),
            idle: cells()});
});
var u = window.tbReport.figures().filter(function (f) { return f.chart && f.chart.uplot; })[1].chart.uplot;
u.setCursor({left: u.bbox.width / uPlot.pxRatio / 2, top: 10});
var hovered = Array.prototype.map.call(u.root.querySelectorAll(".u-legend .u-value"), function (td) { return td.textContent; });
u.setCursor({left: -10, top: -10});
return {plots: out, hovered: hovered, at: u.cursor.idx, x: u.data[0].length,
        left: Array.prototype.map.call(u.root.querySelectorAll(".u-legend .u-value"), function (td) { return td.textContent; })};
"""


def test_legends_show_values_when_not_hovered(results, tmp_path):
    """Off the plot, a legend shows each series' last value ("end") or worst one (sweep strips), not "--"; at the
    cursor it shows the values there."""
    out, summary = results
    got = _measure(out / "index.html", tmp_path, LEGENDS, 1440)
    assert got["plots"] and all("--" not in p["idle"] for p in got["plots"]), [p for p in got["plots"] if "--" in p["idle"]]
    trace = read_trace(out / "pi_tracking_observer" / "trace.csv")
    (vx,) = [p for p in got["plots"] if p["scenario"] == "pi_tracking_observer" and p["title"] == "vx [m/s]"]
    assert vx["idle"][0] == "end"
    assert [float(v) for v in vx["idle"][1:]] == pytest.approx([trace[c][-1] for c in ("vx", "vx_ref", "vx_hat")], rel=1e-3)
    sweep = [r for r in summary if r.get("sweep")]
    (strip,) = [p for p in got["plots"] if p["title"] == "RMSE v̂y per run"]
    failed = [r["metrics"]["rmse_vy_hat"] for r in sweep if r["status"] == "failed"]
    assert strip["idle"][0] == "worst" and float(strip["idle"][2]) == pytest.approx(max(failed), rel=1e-3)
    assert got["at"] is None and got["left"] == got["plots"][1]["idle"]  # the cursor left: the end values again
    assert got["hovered"] != got["left"] and "--" not in got["hovered"]


TICKS = """
return window.tbReport.figures().filter(function (f) { return f.chart && f.chart.uplot; }).map(function (f) {
  return {title: f.fig.getAttribute("data-title"), splits: f.chart.uplot.axes.map(function (a) { return a._splits; })};
});
"""


def _integral(values) -> bool:
    a = np.asarray([np.nan if v is None else v for v in values], dtype=float)
    return bool(np.isfinite(a).any()) and bool(np.all(a[np.isfinite(a)] % 1 == 0))


def test_integer_data_get_integer_ticks(results, wide_sweep, one_run_history, tmp_path):
    """Run indices, history ids, counts and 0/1 flags are ticked at integers (not at 2.5, 7.5); the check is made
    from the plotted data, every plot of three pages."""
    checked = 0
    for folder in (results[0], wide_sweep, one_run_history):
        specs = {f["_title"]: f for s in Page((folder / "index.html").read_text(encoding="utf-8")).sections.values()
                 for f in s.figures if f["kind"] == "line"}
        for plot in _measure(folder / "index.html", tmp_path / folder.name, TICKS, 1024):
            spec = specs[plot["title"]]
            ys = [v for s in spec["series"] for v in s["values"]]
            distinct = {v for v in ys if v is not None}
            for axis, integral in ((0, _integral(positions(spec["x"]))), (1, _integral(ys) and len(distinct) > 1)):
                if integral:
                    checked += 1
                    assert all(float(v).is_integer() for v in plot["splits"][axis]), (plot["title"], axis, plot["splits"])
    assert checked >= 10  # strips per run, fallback flags, the history's ids and counts


ONE_RUN = """
var f = window.tbReport.figures().filter(function (f) { return f.fig.closest("#history"); })[0], u = f.chart.uplot;
var ctx = u.ctx, found = {};
u.series.forEach(function (s, i) {
  if (!i) return;
  var x = Math.round(u.valToPos(u.data[0][0], "x", true)), y = Math.round(u.valToPos(u.data[i][0], "y", true));
  var px = ctx.getImageData(x - 3, y - 3, 7, 7).data, colour = s._stroke || s.stroke, hits = 0;
  var want = /^#/.test(colour) ? [1, 3, 5].map(function (k) { return parseInt(colour.slice(k, k + 2), 16); }) : null;
  for (var k = 0; k < px.length; k += 4)
    if (want && Math.abs(px[k] - want[0]) < 40 && Math.abs(px[k + 1] - want[1]) < 40 && Math.abs(px[k + 2] - want[2]) < 40) hits++;
  found[s.label] = hits;
});
return {title: f.fig.getAttribute("data-title"), pixels: found, x: [u.scales.x.min, u.scales.x.max],
        legend: Array.prototype.map.call(u.root.querySelectorAll(".u-legend .u-series"), function (tr) {
          return [tr.querySelector(".u-label").textContent, tr.querySelector(".u-value").textContent]; })};
"""


def test_a_one_run_history_draws_its_point(one_run_history, tmp_path):
    """A history of one run: its counts are drawn as dots (a line through one point draws nothing) with the
    values in the legend, on an x range around the run."""
    got = _measure(one_run_history / "index.html", tmp_path, ONE_RUN, 1024)
    assert got["pixels"]["passed"] >= 6  # the dot of 1 passed in the series' green
    assert got["x"][0] < 1 < got["x"][1]
    assert got["title"] == "runs of the one testbench run so far in this results root"
    assert got["legend"] == [["run (history id)", "latest"], ["passed", "1"], ["failed", "0"], ["error", "0"]]


MID_WORD = """
var names = %s, out = {breaks: [], untitled: [], overflowing: [], texts: []};
document.querySelectorAll("main a, main h2, main th, main .u-label").forEach(function (el) {
  var text = el.textContent;
  var name = names.filter(function (n) { return text.indexOf(n) >= 0; })[0];
  if (!name) return;
  if (el.tagName === "A") out.texts.push(text);
  var walker = document.createTreeWalker(el, NodeFilter.SHOW_TEXT), node, last = null, prev = "";
  while ((node = walker.nextNode())) {  // a line break between two letters of a word: the word was cut
    for (var i = 0; i < node.textContent.length; i++) {
      var r = document.createRange(); r.setStart(node, i); r.setEnd(node, i + 1);
      var rect = r.getClientRects()[0], ch = node.textContent[i];
      if (!rect) continue;
      if (last !== null && rect.top > last + 2 && /[a-z0-9]/i.test(prev) && /[a-z0-9]/i.test(ch)) out.breaks.push([name, i]);
      last = rect.top; prev = ch;
    }
  }
  el.querySelectorAll(".cut").forEach(function (cut) {  // a cut piece: the full name is the tooltip
    if (cut.scrollWidth > cut.clientWidth && (!cut.closest("[title]") || cut.closest("[title]").title !== name))
      out.untitled.push(name);
  });
});
document.querySelectorAll("#summary .scroll, .card.compare .scroll").forEach(function (box) {
  if (box.scrollWidth > box.clientWidth + 1) out.overflowing.push(box.closest("section").id);
});
return out;
"""


@pytest.mark.parametrize("width", [1024, 1440])
def test_long_names_wrap_between_words_and_tables_fit(long_names, tmp_path, width):
    """Scenario names of long words: in the summary, the comparison table and the plots' legends they wrap after
    '_', '-', '.' only, never inside a word; a word too long for its column is cut with '…' and the full name is
    the tooltip (the link's text stays the whole name), so the summary and the comparison fit the page."""
    names = sorted(LONG_NAMES.values())
    got = _measure(long_names / "index.html", tmp_path, MID_WORD % json.dumps(names), width)
    assert got["breaks"] == [] and got["untitled"] == [] and got["overflowing"] == []
    assert set(got["texts"]) >= set(names)  # every name linked with its full text
