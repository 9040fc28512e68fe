"""The suite report: `DIR/index.html` for a results folder of `testbench run` (CONTRACTS.md, "Results").

Reads `DIR/summary.json` and each `DIR/<scenario>/trace.csv`, and writes one offline page: a sticky header
with the counts, a summary table (status, key metrics, checks, links to the files) and one section per scenario
with its checks, metrics and the paper's figures (states with references, estimates and the envelope; inputs
and their per-step changes with the bounds; controller/estimator time per step; the XY path by speed).

Optional input: `DIR/<scenario>/track.csv` with columns `X, Y` (centre line) and `X_left, Y_left, X_right,
Y_right` (borders); when present it is drawn under the XY path.
"""
from __future__ import annotations

import csv
import json
import math
import os
from datetime import datetime
from functools import partial
from pathlib import Path
from typing import Any, Mapping, Sequence
from urllib.parse import quote

import numpy as np

from testbench.envelope import DU_MAX, INPUT_NAMES, STATE_NAMES, U_MAX, U_MIN, X_MAX, X_MIN
from testbench.errors import InputError
from testbench.report.html import Html, Line, badge, escape, format_number, line_plot, render_page, table, xy_plot

TRUE, REF, HAT = "#0969da", "#1f2328", "#cf222e"
STATE_LABELS = {"vx": ("vx", "m/s"), "vy": ("vy", "m/s"), "omega": ("ω", "rad/s")}
INPUT_LABELS = {"delta": ("δ", "rad"), "a": ("a", "m/s²")}
_NONE = Html('<span class="none">—</span>')


def read_trace(path: Path) -> dict[str, np.ndarray]:
    """The columns of a trace.csv by header name; {} when the file is missing or has no header.

    Empty or non-numeric cells read as NaN, so optional and diagnostic columns need no special care.
    """
    if not path.is_file():
        return {}
    with path.open(newline="") as f:
        header = next(csv.reader(f), [])
    if not header:
        return {}
    data = np.genfromtxt(path, delimiter=",", skip_header=1, dtype=float, ndmin=2)
    if data.size == 0:
        data = np.empty((0, len(header)))
    return {name.strip(): data[:, i] for i, name in enumerate(header) if i < data.shape[1]}


def write_report(results_dir: Path) -> Path:
    """Write `results_dir/index.html` (atomically: temp file then os.replace) and return its path."""
    results_dir = Path(results_dir)
    summary_path = results_dir / "summary.json"
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("no summary.json: not a results folder of `testbench run`", file=str(results_dir)) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"invalid JSON: {exc.msg}", file=str(summary_path), line=exc.lineno) from None
    if not isinstance(summary, list):
        raise InputError("expected a JSON list of the scenarios' metrics", file=str(summary_path))

    scrub = _scrubber([results_dir.resolve(), Path.cwd().resolve()])
    folders = _folders(results_dir)
    records = [_Record(i, rec, folders, results_dir, scrub)
               for i, rec in enumerate(summary) if isinstance(rec, Mapping)]
    finished = datetime.fromtimestamp(summary_path.stat().st_mtime).astimezone().strftime("%Y-%m-%d %H:%M %Z")
    body = _summary(records) + "\n".join(r.section() for r in records)
    page = render_page("Test bench report", Html(body), subtitle=_header(records, finished))
    out = results_dir / "index.html"
    tmp = results_dir / f".index.html.{os.getpid()}.tmp"
    try:
        tmp.write_text(page, encoding="utf-8")
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


def _folders(results_dir: Path) -> dict[str, Path]:
    """Scenario name -> its folder, from the folders' metrics.json (a runner may sanitize folder names)."""
    found = {}
    for path in sorted(results_dir.glob("*/metrics.json")):
        try:
            name = json.loads(path.read_text(encoding="utf-8")).get("scenario")
        except (OSError, ValueError, AttributeError):
            continue
        if isinstance(name, str):
            found.setdefault(name, path.parent)
    return found


def _scrubber(roots: Sequence[Path]):
    """Replace absolute local paths (results folder, working directory, home) by relative ones in free text."""
    pairs = sorted({(str(r) + os.sep, "") for r in roots} | {(str(Path.home()) + os.sep, "~" + os.sep)},
                   key=lambda p: -len(p[0]))

    def scrub(text: Any) -> str:
        text = "" if text is None else str(text)
        for old, new in pairs:
            text = text.replace(old, new)
        return text

    return scrub


def _num(value: Any) -> float:
    """A metric as float (NaN when missing, null or not a number)."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


class _Record:
    """One scenario's metrics.json plus what the report derives from it."""

    def __init__(self, index: int, rec: Mapping[str, Any], folders: Mapping[str, Path], results_dir: Path,
                 scrub) -> None:
        self.rec, self.scrub = rec, scrub
        self.name = str(rec.get("scenario", f"scenario {index + 1}"))
        self.status = str(rec.get("status", "unknown"))
        self.metrics: Mapping[str, Any] = rec.get("metrics") or {}
        self.checks: list[Mapping[str, Any]] = [c for c in rec.get("checks") or [] if isinstance(c, Mapping)]
        self.anchor = f"s{index + 1}-" + "".join(ch if ch.isalnum() or ch in "-_" else "-" for ch in self.name)[:60]
        self.dir = folders.get(self.name, results_dir / self.name)
        self.href = quote(self.dir.name, safe="")
        self.index = index

    def link(self, file: str) -> Html:
        if not (self.dir / file).is_file():
            return _NONE
        return Html(f'<a href="{escape(self.href + "/" + file)}">{escape(file)}</a>')

    def failing(self) -> list[str]:
        return [
            f"{c.get('metric')} = {format_number(c.get('value'))} (needs {c.get('op')} {format_number(c.get('limit'))})"
            for c in self.checks if not c.get("passed")
        ]

    def summary_row(self) -> list[Any]:
        m = self.metrics
        counts = [_num(m.get(k)) for k in ("input_violations", "rate_violations")]
        if "track_violations" in m:
            counts.append(_num(m.get("track_violations")))
        viol = " / ".join(format_number(v) for v in counts)
        laps = [v for v in map(_num, m.get("lap_times_s") or []) if math.isfinite(v)]
        fails = self.failing()
        checks = Html(f"{sum(1 for c in self.checks if c.get('passed'))}/{len(self.checks)}" + "".join(
            f'<div class="fails">✗ {escape(f)}</div>' for f in fails)) if self.checks else _NONE
        return [
            Html(f'<a href="#{escape(self.anchor)}">{escape(self.name)}</a>'),
            badge(self.status),
            _num(m.get("rmse_vx")), _num(m.get("rmse_omega")), _num(m.get("rmse_vy_hat")),
            Html(f'<span class="{"fails" if any(v > 0 for v in counts) else ""}">{escape(viol)}</span>'),
            _num(m.get("ctrl_time_ms_median")), _num(m.get("est_time_ms_median")),
            min(laps) if laps else math.nan,
            checks,
            _num(m.get("wall_time_s")),
            Html(f"{self.link('trace.csv')} · {self.link('metrics.json')}"),
        ]

    def section(self) -> str:
        rec, scrub = self.rec, self.scrub
        blocks = " · ".join(
            f"{label} <b>{escape(scrub(rec.get(key)))}</b>"
            for key, label in (("plant", "plant"), ("estimator", "estimator"), ("controller", "controller"),
                               ("reference", "reference")) if rec.get(key)
        )
        timing = [f"{format_number(_num(rec.get('duration')))} s"] if rec.get("duration") is not None else []
        if rec.get("step"):
            timing.append(f"step {format_number(1e3 * _num(rec.get('step')))} ms")
        meta = " · ".join(p for p in (blocks, escape(" · ".join(timing)),
                                      f"{self.link('trace.csv')} · {self.link('metrics.json')}") if p)
        parts = [
            f'<section class="card" id="{escape(self.anchor)}" data-scenario="{escape(self.name)}">',
            f'<h2>{escape(self.name)} {badge(self.status)}<a class="top" href="#summary">↑ summary</a></h2>',
            f'<div class="meta">{meta}</div>',
        ]
        if rec.get("description"):
            parts.append(f'<p class="desc">{escape(scrub(rec["description"]))}</p>')
        if rec.get("tags"):
            parts.append("<div>" + "".join(f'<span class="tag">{escape(t)}</span>' for t in rec["tags"]) + "</div>")
        if rec.get("error"):
            parts.append(f'<pre class="error">{escape(scrub(rec["error"]))}</pre>')
        if self.checks:
            rows = [[c.get("metric"), c.get("op"), _num(c.get("limit")), _num(c.get("value")),
                     badge("passed" if c.get("passed") else "failed")] for c in self.checks]
            parts += ["<h3>Checks</h3>", table(["metric", "op", "limit", "value", "result"], rows,
                                               table_class="compact")]
        if self.metrics:
            parts += ["<h3>Metrics</h3>", _metrics_grid(self.metrics)]
        figures = _figures(read_trace(self.dir / "trace.csv"), read_trace(self.dir / "track.csv"), f"g{self.index}")
        if figures:
            parts += ["<h3>Signals</h3>", '<div class="plots">', *figures, "</div>"]
        else:
            parts.append('<p class="none">No trace to plot.</p>')
        parts.append("</section>")
        return "\n".join(parts)


def _header(records: Sequence[_Record], finished: str) -> Html:
    counts = {s: sum(1 for r in records if r.status == s) for s in ("passed", "failed", "error")}
    wall = sum(v for r in records if math.isfinite(v := _num(r.metrics.get("wall_time_s"))))
    pills = " ".join(badge(s, f"{n} {s}") for s, n in counts.items())
    return Html(
        f"<span>{len(records)} scenario{'s' if len(records) != 1 else ''}</span><span>{pills}</span>"
        f"<span>run finished {escape(finished)}</span>"
        f"<span>total scenario wall time {escape(format_number(wall))} s</span>"
    )


SUMMARY_HEADERS = (
    ("scenario", ""), ("status", ""),
    ("RMSE v<sub>x</sub>", "m/s"), ("RMSE ω", "rad/s"), ("RMSE v̂<sub>y</sub>", "m/s"),
    ("violations", "u / Δu / track"), ("controller", "median ms"), ("estimator", "median ms"), ("best lap", "s"),
    ("checks", "passed/total"), ("wall", "s"), ("files", ""),
)


def _summary(records: Sequence[_Record]) -> str:
    headers = [Html(f"{h}<br><small>{escape(unit)}</small>" if unit else h) for h, unit in SUMMARY_HEADERS]
    classes = [None] * 9 + ["checks", None, "nowrap"]
    return (
        '<section class="card" id="summary"><h2>Summary</h2><div class="scroll">'
        + table(headers, [r.summary_row() for r in records], classes=classes)
        + "</div></section>\n"
    )


def _metrics_grid(metrics: Mapping[str, Any]) -> Html:
    """All metrics as a compact name/value grid; lists (lap times) take a full row."""
    cells = []
    for name, value in metrics.items():
        wide = ' class="wide"' if isinstance(value, list) else ""
        cells.append(f"<div{wide}><span>{escape(name)}</span><span>{escape(format_number(value))}</span></div>")
    return Html('<div class="kv">' + "".join(cells) + "</div>")


def _has(trace: Mapping[str, np.ndarray], name: str) -> bool:
    return name in trace and bool(np.isfinite(trace[name]).any())


def _figures(trace: Mapping[str, np.ndarray], track: Mapping[str, np.ndarray], group: str) -> list[Html]:
    """The paper's figures for one trace: (a) states, (b) inputs and their changes, (c) times; plus the XY path."""
    if not _has(trace, "time"):
        return []
    t = trace["time"]
    plot = partial(line_plot, x=t, xlabel="time [s]", group=group)
    figs: list[Html] = []
    for j, state in enumerate(STATE_NAMES):
        label, unit = STATE_LABELS[state]
        styles = ((state, TRUE, False), (f"{state}_ref", REF, True), (f"{state}_hat", HAT, False))
        series = {name: Line(trace[name], color=color, dash=dash) for name, color, dash in styles if _has(trace, name)}
        if not series:
            continue
        estimated = state == "vy" and {state, f"{state}_hat"} <= set(series)
        bands = [(state, f"{state}_hat")] if estimated else []
        title = f"{label} [{unit}]" + (" — estimate vs true (shaded: error)" if estimated else "")
        figs.append(plot(title, series=series, ylabel=unit, bands=bands, bounds={"max": X_MAX[j], "min": X_MIN[j]}))
    inputs = [(j, name, *INPUT_LABELS[name]) for j, name in enumerate(INPUT_NAMES) if _has(trace, name)]
    for j, name, label, unit in inputs:
        figs.append(plot(f"{label} [{unit}]", series={name: Line(trace[name], color=TRUE, stepped=True)}, ylabel=unit,
                         bounds={"max": U_MAX[j], "min": U_MIN[j]}))
    for j, name, label, unit in inputs:
        change = Line(np.diff(trace[name], prepend=np.nan), color=TRUE, stepped=True)
        figs.append(plot(f"Δ{label} per step [{unit}]", series={f"Δ{name}": change}, ylabel=unit,
                         bounds={"+Δmax": DU_MAX[j], "−Δmax": -DU_MAX[j]}))
    times = {label: Line(trace[col] * 1e3, color=color, stepped=True)
             for col, label, color in (("ctrl_time_s", "controller", TRUE), ("est_time_s", "estimator", HAT))
             if _has(trace, col)}
    if times:
        figs.append(plot("time per step [ms]", series=times, ylabel="ms"))
    if _has(trace, "X") and _has(trace, "Y"):
        figs.append(_xy(trace, track))
    return figs


def _xy(trace: Mapping[str, np.ndarray], track: Mapping[str, np.ndarray]) -> Html:
    """The car's path coloured by speed over the track's centre line and borders (when track.csv exists)."""
    speed = None
    if _has(trace, "vx"):
        speed = np.hypot(trace["vx"], np.nan_to_num(trace["vy"])) if "vy" in trace else trace["vx"]
    extra = {
        label: (track[cx], track[cy])
        for label, cx, cy in (("track centre", "X", "Y"), ("left border", "X_left", "Y_left"),
                              ("right border", "X_right", "Y_right"))
        if _has(track, cx) and _has(track, cy)
    }
    return xy_plot("XY path (colour: speed)", trace["X"], trace["Y"], speed, color_label="m/s", extra_paths=extra,
                   name="car")
