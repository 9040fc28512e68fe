"""The suite report: `DIR/index.html` for a results folder of `testbench run` (docs/results.md).

Reads `DIR/summary.json` and each `DIR/<scenario>/trace.csv` (`testbench run` hands it instead what its workers
`prepare`d of each run from the trace in memory: the same page, made in parallel), and writes one offline page:
- a sticky header with the counts (and regressions against baselines);
- a summary table: one row per scenario, and one aggregated row per sweep (passed/total, worst metrics);
- per comparison group (metrics.json `group`, two or more scenarios outside sweeps): a table of the blocks
  and key metrics side by side, the best value per column highlighted, and overlays of vx, ω and v̂y;
- per sweep (runs sharing `sweep.base`): the distribution of each key metric (min / median / p90 / max, the
  worst run linked, a strip plot over the run index), a table of all runs (swept values, status, metrics,
  links to their files); only the worst runs get a full section, so a 200-run sweep stays small;
- per scenario: checks, metrics, laps, the regression table against the baseline and the figures of
  `figures.run_figures`.

Optional files per scenario folder: `track.csv` and `path.csv` (drawn under the XY path), `cones.csv` (the
ISO 3888-2 cones, on the XY path) and `baseline.csv` (the accepted trace, drawn dashed over the states and
inputs). Every number shown has its unit (metrics: `testbench.metrics.unit_of`).
"""
from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence
from urllib.parse import quote

import numpy as np

from testbench.atomic import write_text
from testbench.columns import columns_from_json
from testbench.errors import InputError
from testbench.history import HISTORY_FILE, SPARK_MIN_SPAN, scenario_trends, suite_trend, trend
from testbench.metrics import unit_of
from testbench.results import Check, RunRecord, Status
from testbench.vehicle import Vehicle
from testbench.report.aggregate import (
    KEY_METRICS,
    KeyMetric,
    baseline_checks,
    best_mask,
    distribution,
    metric_value,
    present,
    worst_index,
    worst_value,
)
from testbench.report.figures import (
    DEFAULT_HALF_WIDTH,
    OVERLAY_COLUMNS,
    Columns,
    RunViews,
    overlay_figures,
    read_trace,
    run_figures,
)
from testbench.report.html import (
    Cell,
    Html,
    Line,
    badge,
    breakable,
    escape,
    format_number,
    heat_map,
    line_plot,
    render_page,
    slug,
    table,
)

__all__ = ["Prepared", "prepare", "read_trace", "write_report"]

SWEEP_FULL_RUNS = 3
"""Runs of a sweep shown with a full section (the worst ones); the others are rows of the sweep's run table."""
SWEEP_OPEN_RUNS = 30
"""A sweep's run table starts expanded up to this many runs, collapsed above."""
STATUS_ORDER = ("passed", "unknown", "failed", "error")
"""From best to worst: the status of a sweep is that of its worst run."""
LAP = KeyMetric("lap", "lap", "s")
_KEY = {m.name: m for m in KEY_METRICS}
_NONE = Html('<span class="none">—</span>')


def write_report(results_dir: Path, prepared: Mapping[str, Prepared] | None = None) -> Path:
    """Write `results_dir/index.html` (atomically: temp file then rename) and return its path. `prepared`: by
    scenario name, what `prepare` made of the runs whose results are in the folder now (else read from their
    files)."""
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
    listed = list(_records(summary))
    not_run = [rec for rec in listed if rec.status == Status.SKIPPED]
    records = [_Record(i, rec, folders, results_dir, scrub)
               for i, rec in enumerate(rec for rec in listed if rec.status != Status.SKIPPED)]
    for r in records:
        r.prepared = (prepared or {}).get(r.name)
    history = results_dir.parent / HISTORY_FILE
    if history.is_file():
        for r in records:
            r.history = history
    items = list(_items(records))
    groups = _groups(records)
    finished = datetime.fromtimestamp(summary_path.stat().st_mtime).astimezone().strftime("%Y-%m-%d %H:%M %Z")
    body = "\n".join([_unfinished(not_run, len(listed)), _summary(items), _suite_provenance(records),
                      _history(history, results_dir), *(g.section() for g in groups),
                      *(item.sections() for item in items)])
    page = render_page("Test bench report", Html(body), subtitle=_header(records, items, finished, len(not_run)))
    out = results_dir / "index.html"
    write_text(out, page)
    return out


@dataclass(frozen=True, eq=False)
class Prepared:
    """What the report shows of a run outside a sweep, made where its trace is in memory (the worker that ran
    it: the suite's process then neither reads the trace back nor encodes its plots): the Signals part of its
    section, and for a run in a comparison group the trace columns the group overlays."""

    signals: str
    columns: Mapping[str, np.ndarray] | None


def prepare(record: RunRecord, folder: Path, trace: Columns) -> Prepared | None:
    """`Prepared` of a run whose files are in `folder` (its trace: `trace`); None for a sweep run (only a
    sweep's worst runs get a section: the report makes those once it knows them)."""
    if _sweep_of(record.meta) is not None:
        return None
    grouped = _group_of(record.meta) is not None
    return Prepared(_signals(record, folder, trace),
                    {k: trace[k] for k in OVERLAY_COLUMNS if k in trace} if grouped else None)


def _sweep_of(meta: Mapping[str, Any]) -> Mapping[str, Any] | None:
    """A sweep run's `sweep` entry (its base and point), None outside a sweep."""
    sweep = meta.get("sweep")
    return sweep if isinstance(sweep, Mapping) and "base" in sweep else None


def _group_of(meta: Mapping[str, Any]) -> str | None:
    """The comparison group of a run outside a sweep, None when it has none."""
    group = meta.get("group")
    return str(group) if group not in (None, "") and _sweep_of(meta) is None else None


def _regressions(rec: RunRecord) -> list[Check]:
    """The run's failed checks against its baseline."""
    return [c for c in baseline_checks(rec) if not c.passed]


def _views(rec: RunRecord, folder: Path) -> RunViews:
    """What a run's figures show besides its trace: its folder's track, baseline, path and cones, the signals
    that regressed and the info columns its blocks declared (None for a result that records none)."""
    hw = _num(rec.metrics.get("track_half_width"))
    regressions = {c.metric.removeprefix("baseline_"): _num(c.at_time) for c in _regressions(rec)
                   if c.metric.startswith("baseline_") and math.isfinite(_num(c.at_time))}
    path = read_trace(folder / "path.csv")
    half_width = hw if math.isfinite(hw) and hw > 0 else None if path else DEFAULT_HALF_WIDTH
    return RunViews(track=read_trace(folder / "track.csv"), baseline=read_trace(folder / "baseline.csv"),
                    regressions=regressions, half_width=half_width, path=path, cones=read_trace(folder / "cones.csv"),
                    vehicle=run_vehicle(rec.meta), step=_step(rec.meta),
                    columns=columns_from_json(rec.meta.get("columns")))


def run_vehicle(meta: Mapping[str, Any]) -> Vehicle:
    """The vehicle a run was checked against, as its metrics.json records it (`provenance.settings.vehicle`);
    BARC's for a result that records none (written before the bench recorded it, or a run never built)."""
    settings = (meta.get("provenance") or {}).get("settings") or {}
    try:
        return Vehicle.from_mapping(settings.get("vehicle"))
    except (ValueError, TypeError, AttributeError):
        return Vehicle()


def _step(meta: Mapping[str, Any]) -> float | None:
    """The run's step as metrics.json records it (None if absent)."""
    step = meta.get("step")
    return float(step) if isinstance(step, (int, float)) and step > 0 else None


def _signals(rec: RunRecord, folder: Path, trace: Columns) -> str:
    """The Signals part of a run's section. Its plots' cursor group is named after the run (names are unique
    in a suite), so the same HTML serves wherever it is made."""
    group = "g" + hashlib.sha1(rec.scenario.encode(), usedforsecurity=False).hexdigest()[:12]
    figures = run_figures(trace, _views(rec, folder), group)
    if not figures:
        return '<p class="none">No trace to plot.</p>'
    return "\n".join(["<h3>Signals</h3>", '<div class="plots">', *figures, "</div>"])


def _records(summary: Sequence[Any]) -> Iterator[RunRecord]:
    """The run records of summary.json (an entry that is not one is left out)."""
    for entry in summary:
        try:
            yield RunRecord.from_json(entry)
        except ValueError:
            continue


def _folders(results_dir: Path) -> dict[str, Path]:
    """Scenario name -> its folder, from the folders' metrics.json (a runner may sanitize folder names)."""
    found: dict[str, Path] = {}
    for path in sorted(results_dir.glob("*/metrics.json")):
        try:
            name = json.loads(path.read_text(encoding="utf-8")).get("scenario")
        except (OSError, ValueError, AttributeError):
            continue
        if isinstance(name, str):
            found.setdefault(name, path.parent)
    return found


def _scrubber(roots: Sequence[Path]) -> Callable[[Any], str]:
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


def _value_text(value: Any) -> str:
    """A swept value as text: strings as they are, numbers compact, mappings as JSON."""
    if isinstance(value, str):
        return value
    if isinstance(value, Mapping):
        return json.dumps(value, sort_keys=True)
    return format_number(value)


def _link(href: str, text: Any) -> Html:
    return Html(f'<a href="{escape(href)}">{escape(text)}</a>')


def _worst_status(statuses: Sequence[str]) -> str:
    return max(statuses, key=lambda s: STATUS_ORDER.index(s) if s in STATUS_ORDER else 1, default="unknown")


# ------------------------------------------------------------------------------------------- one scenario

class _Record:
    """One run's record plus what the report derives from it."""

    def __init__(self, index: int, rec: RunRecord, folders: Mapping[str, Path], results_dir: Path,
                 scrub: Callable[[Any], str]) -> None:
        self.rec, self.scrub, self.index = rec, scrub, index
        self.meta = rec.meta
        self.name = rec.scenario
        self.status = str(rec.status)
        self.metrics: Mapping[str, Any] = rec.metrics
        self.checks: list[Check] = rec.checks
        self.anchor = f"s{index + 1}-" + slug(self.name)
        self.dir = folders.get(self.name, results_dir / self.name)
        self.href = quote(self.dir.name, safe="")
        self.sweep = _sweep_of(self.meta)
        self.group = _group_of(self.meta)
        self.baseline = baseline_checks(rec)
        self.regressions = _regressions(rec)
        self.full = self.sweep is None
        """Shown with a full section (every scenario outside a sweep, and a sweep's worst runs)."""
        self.note: Html | str = ""
        """Why a sweep run is shown in full."""

    @property
    def target(self) -> str:
        """The anchor a link to this run goes to: its section, or its row in the sweep's run table."""
        return self.anchor if self.full else f"{self.anchor}-row"

    def value(self, name: str) -> float:
        return metric_value(self.rec, name)

    def point(self) -> Mapping[str, Any]:
        """The values a sweep run set, by dotted key ({} outside a sweep)."""
        point = (self.sweep or {}).get("point")
        return point if isinstance(point, Mapping) else {}

    def point_text(self) -> str:
        return ", ".join(f"{k} = {_value_text(v)}" for k, v in self.point().items())

    def link(self, file: str) -> Html:
        if not (self.dir / file).is_file():
            return _NONE
        return _link(self.href + "/" + file, file)

    def files(self) -> Html:
        return Html(f"{self.link('trace.csv')} · {self.link('metrics.json')}")

    def failing(self) -> list[str]:
        return [f"{c.metric} = {format_number(c.value)} (needs {c.op} {format_number(c.limit)})"
                for c in self.checks if not c.passed]

    def status_cell(self) -> Html:
        regression = " " + badge("failed", "regression") if self.regressions else ""
        return Html(badge(self.status) + regression)

    def checks_cell(self) -> Html:
        if not self.checks:
            return _NONE
        return Html(f"{sum(1 for c in self.checks if c.passed)}/{len(self.checks)}" + "".join(
            f'<div class="fails">✗ {escape(f)}</div>' for f in self.failing()))

    # the summary table's cells (see SUMMARY_COLUMNS)
    def title_cell(self) -> Html:
        return _link(f"#{self.anchor}", breakable(self.name))

    def metric_cell(self, name: str) -> float:
        return self.value(name)

    def violations_cell(self) -> Html:
        return _violations([self])

    def wall_cell(self) -> float:
        return _num(self.metrics.get("wall_time_s"))

    def signals(self) -> str:
        """The Signals part of the section: prepared where the run executed, else from its files."""
        if self.prepared is not None:
            return self.prepared.signals
        return _signals(self.rec, self.dir, read_trace(self.dir / "trace.csv"))

    def overlay_columns(self) -> Columns:
        """The trace columns a comparison group overlays."""
        if self.prepared is not None and self.prepared.columns is not None:
            return self.prepared.columns
        return read_trace(self.dir / "trace.csv")

    def meta_line(self, files: bool = True) -> str:
        """Blocks, duration and step (and links to the run's files)."""
        rec, scrub = self.meta, self.scrub
        blocks = " · ".join(
            f"{label} <b>{escape(scrub(rec.get(key)))}</b>"
            for key, label in (("plant", "plant"), ("estimator", "estimator"), ("controller", "controller"),
                               ("reference", "reference")) if rec.get(key)
        )
        timing = [f"{format_number(_num(rec.get('duration')))} s"] if rec.get("duration") is not None else []
        if rec.get("step"):
            timing.append(f"step {format_number(1e3 * _num(rec.get('step')))} ms")
        return " · ".join(p for p in (blocks, escape(" · ".join(timing)), self.files() if files else "") if p)

    def section(self) -> str:
        rec, scrub = self.meta, self.scrub
        parts = [
            f'<section class="card" id="{escape(self.anchor)}" data-scenario="{escape(self.name)}">',
            f'<h2>{escape(self.name)} {self.status_cell()}<a class="top" href="#summary">↑ summary</a></h2>',
            f'<div class="meta">{self.meta_line()}</div>',
        ]
        if self.note:
            parts.append(f'<div class="meta">{self.note}</div>')
        stopped = rec.get("stopped")
        if isinstance(stopped, Mapping):
            parts.append(f'<div class="meta">ended early at t = {escape(format_number(_num(stopped.get("time"))))} s '
                         f'on its stop condition: {escape(scrub(stopped.get("condition")))}</div>')
        if rec.get("description"):
            parts.append(f'<p class="desc">{escape(scrub(rec["description"]))}</p>')
        if rec.get("tags"):
            parts.append("<div>" + "".join(f'<span class="tag">{escape(t)}</span>' for t in rec["tags"]) + "</div>")
        if self.rec.error:
            parts.append(f'<pre class="error">{escape(scrub(self.rec.error))}</pre>')
        criteria = [c for c in self.checks if c not in self.baseline]
        if criteria:
            rows = [[c.metric, c.op, _num(c.limit), _num(c.value), unit_of(c.metric),
                     badge("passed" if c.passed else "failed")] for c in criteria]
            parts += ["<h3>Checks</h3>", table(["metric", "op", "limit", "value", "unit", "result"], rows,
                                               table_class="compact")]
        if self.baseline:
            parts += ["<h3>Regression against baseline</h3>", _baseline_table(self.baseline)]
        if self.metrics:
            parts += ["<h3>Metrics</h3>", _metrics_grid(self.metrics)]
        trends = self.history_lines()
        if trends:
            parts += [f'<div class="meta">history over the runs of this results root (oldest → newest; ▁ low … '
                      f'█ high on a range of at least {SPARK_MIN_SPAN:.0%} of the values; then the change from the '
                      f'first to the last): {" · ".join(trends)}</div>']
        prov = self.meta.get("provenance")
        if isinstance(prov, Mapping):
            parts += ["<details><summary>Provenance</summary>", _provenance_table(prov, scrub=self.scrub), "</details>"]
        laps = _lap_table(self.metrics)
        if laps:
            parts += ["<h3>Laps (best highlighted)</h3>", '<div class="scroll">', laps, "</div>"]
        parts += [self.signals(), "</section>"]
        return "\n".join(parts)

    def sections(self) -> str:
        return self.section()

    history: Path | None = None
    """The results root's history database (set by `write_report` when there is one)."""
    prepared: Prepared | None = None
    """What `prepare` made of the run (set by `write_report` when it was given)."""

    def history_lines(self) -> list[str]:
        """The trend of each criterion metric over the runs in the history, as escaped sparkline text."""
        criteria = list(self.meta.get("criteria") or {})
        if self.history is None or not criteria:
            return []
        trends = scenario_trends(self.history, self.name, criteria)
        return [f"{escape(metric)} <code>{escape(trend(values))}</code>" for metric, values in trends.items()
                if len(values) >= 2]


def _lap_table(metrics: Mapping[str, Any]) -> Html | None:
    """One row per completed lap: its time and, with `sector_times_s`, its sectors' times; the best lap and the
    best time of each sector highlighted. None without laps."""
    laps = [v for v in map(_num, metrics.get("lap_times_s") or []) if math.isfinite(v)]
    if not laps:
        return None
    sectors = [_num(v) for v in metrics.get("sector_times_s") or []]
    per_lap = len(sectors) // len(laps) if len(sectors) % len(laps) == 0 else 0
    columns = [[*laps]] + [sectors[k::per_lap] for k in range(per_lap)] if per_lap > 1 else [[*laps]]
    marks = [best_mask(column, LAP) for column in columns]
    rows = [[i + 1, *(Cell(column[i], "best" if mark[i] else "") for column, mark in zip(columns, marks))]
            for i in range(len(laps))]
    header = ["lap", "time [s]", *(f"sector {k + 1} [s]" for k in range(len(columns) - 1))]
    return table(header, rows, table_class="compact laps")


def _violations(records: Sequence[_Record]) -> Html:
    """The worst input / rate (/ track) violation counts of the records, red when any is above zero."""
    names = ["input_violations", "rate_violations"]
    if any("track_violations" in r.metrics for r in records):
        names.append("track_violations")
    counts = [worst_value([r.value(n) for r in records], _KEY[n]) for n in names]
    text = " / ".join(format_number(v) for v in counts)
    return Html(f'<span class="{"fails" if any(v > 0 for v in counts) else ""}">{escape(text)}</span>')


def _baseline_table(checks: Sequence[Check]) -> Html:
    """The baseline checks, regressions first and largest deviation first."""
    order = sorted(checks, key=lambda c: (c.passed, -np.nan_to_num(_num(c.value), nan=-np.inf)))
    rows = []
    for c in order:
        value: Any = _num(c.value)
        if c.metric == "baseline":
            value = "no accepted trace"
        elif c.metric == "baseline_length":
            value = f"{format_number(c.value)} rows, accepted {format_number(c.limit)}"
        rows.append([c.metric.removeprefix("baseline_"), value, _num(c.at_time),
                     badge("passed" if c.passed else "failed")])
    return table(["signal", Html("worst deviation<br><small>× tolerance (passes ≤ 1)</small>"),
                  Html("at time<br><small>s</small>"), "result"], rows, table_class="compact")


def _metrics_grid(metrics: Mapping[str, Any]) -> Html:
    """All metrics as a compact name/value grid with their units; lists (lap times) take a full row."""
    cells = []
    for name, value in metrics.items():
        wide = ' class="wide"' if isinstance(value, list) else ""
        unit = unit_of(name)
        shown = escape(format_number(value)) + (Html(f' <small>{escape(unit)}</small>') if unit else "")
        cells.append(f"<div{wide}><span>{escape(name)}</span><span>{shown}</span></div>")
    return Html('<div class="kv">' + "".join(cells) + "</div>")


# ------------------------------------------------------------------------------------------------ sweeps

class _Sweep:
    """The runs of one sweep (same `sweep.base`), in run order, and what the report aggregates over them."""

    def __init__(self, number: int, base: str, runs: list[_Record]) -> None:
        self.base = base
        self.runs = sorted(runs, key=lambda r: (_num((r.sweep or {}).get("index")), r.index))
        self._groups: dict[tuple[str, ...], dict[tuple[str, ...], list[_Record]]] = {}
        self.anchor = f"sweep{number}-" + slug(base)
        self.keys = list(dict.fromkeys(k for r in self.runs for k in r.point()))
        self.repeated = any(_num((r.sweep or {}).get("repetition")) > 0 for r in self.runs)
        self.metrics = present(r.rec for r in self.runs)
        self.worst = {m.name: worst_index([r.value(m.name) for r in self.runs], m) for m in self.metrics}
        checked = {c.metric for r in self.runs for c in r.checks}
        chosen: dict[int, list[str]] = {}
        for m in sorted(self.metrics, key=lambda m: m.name not in checked):  # criteria first, then display order
            i = self.worst[m.name]
            if i is not None and (i in chosen or len(chosen) < SWEEP_FULL_RUNS):
                chosen.setdefault(i, []).append(m.label)
        for i, labels in chosen.items():
            run = self.runs[i]
            run.full = True
            run.note = Html(f'worst run of sweep {_link("#" + self.anchor, base)} in {escape(", ".join(labels))}'
                            f" · {escape(run.point_text())}")

    def statuses(self) -> list[str]:
        return [r.status for r in self.runs]

    # the summary table's cells (see SUMMARY_COLUMNS): the worst values over the runs
    def title_cell(self) -> Html:
        return Html(f'{_link("#" + self.anchor, breakable(self.base))}'
                    f'<div class="hint">sweep · {len(self.runs)} runs · worst values</div>')

    def status_cell(self) -> Html:
        runs, n = self.runs, len(self.runs)
        passed = sum(s == "passed" for s in self.statuses())
        regressed = sum(bool(r.regressions) for r in runs)
        status = badge(_worst_status(self.statuses()), f"{passed}/{n} passed")
        if regressed:
            status = Html(status + " " + badge("failed", f"{regressed} regression{'s' if regressed > 1 else ''}"))
        return status

    def metric_cell(self, name: str) -> float:
        return worst_value([r.value(name) for r in self.runs], _KEY.get(name, LAP))

    def violations_cell(self) -> Html:
        return _violations(self.runs)

    def checks_cell(self) -> Html:
        fails: dict[str, int] = {}
        for r in self.runs:
            for c in r.checks:
                if not c.passed:
                    fails[c.metric] = fails.get(c.metric, 0) + 1
        ok_runs = sum(all(c.passed for c in r.checks) for r in self.runs)
        return Html(f"{ok_runs}/{len(self.runs)} runs" + "".join(
            f'<div class="fails">✗ {escape(m)} fails in {k} run{"s" if k > 1 else ""}</div>' for m, k in fails.items()))

    def wall_cell(self) -> float:
        wall = [v for r in self.runs if math.isfinite(v := _num(r.metrics.get("wall_time_s")))]
        return sum(wall) if wall else math.nan

    def files(self) -> Html:
        return _link(f"#{self.anchor}-runs", "runs")

    def section(self) -> str:
        first = self.runs[0]
        n = len(self.runs)
        passed = sum(s == "passed" for s in self.statuses())
        swept = ", ".join(self.keys) or "—"
        meta = f"{n} runs · swept: <b>{escape(swept)}</b>" + (" · repeated with new seeds" if self.repeated else "")
        parts = [
            f'<section class="card sweep" id="{escape(self.anchor)}" data-sweep="{escape(self.base)}">',
            f"<h2>Sweep: {escape(self.base)} {badge(_worst_status(self.statuses()), f'{passed}/{n} passed')}"
            + '<a class="top" href="#summary">↑ summary</a></h2>',
            f'<div class="meta">{meta}</div>',
            f'<div class="meta">{first.meta_line(files=False)}</div>',
        ]
        if first.meta.get("description"):
            parts.append(f'<p class="desc">{escape(first.scrub(first.meta["description"]))}</p>')
        if self.metrics:
            parts += ["<h3>Distribution over the runs (worst run linked)</h3>", '<div class="scroll">',
                      self._distribution_table(), "</div>"]
            trends = self._parameter_plots()
            if trends:
                parts += ["<h3>Metrics against the swept values</h3>", '<div class="plots">', *trends, "</div>"]
            plots = self._strip_plots()
            if plots:
                parts += ["<h3>Per run</h3>", '<div class="plots">', *plots, "</div>"]
        label = f"all {n} runs"
        parts += [f'<h3 id="{escape(self.anchor)}-runs">Runs</h3>',
                  f'<details{" open" if n <= SWEEP_OPEN_RUNS else ""}><summary>{escape(label)}</summary>',
                  '<div class="scroll">', self._runs_table(), "</div></details>", "</section>"]
        return "\n".join(parts)

    def _distribution_table(self) -> Html:
        rows = []
        for m in self.metrics:
            d = distribution([r.value(m.name) for r in self.runs])
            where: Any = Html('<span class="none">all equal</span>')
            if (i := self.worst[m.name]) is not None:
                run = self.runs[i]
                where = Html(f'{_link("#" + run.target, run.name)}'
                             f'<div class="hint">{escape(run.point_text())}</div>')
            rows.append([m.label, m.unit, d["n"], d["min"], d["median"], d["p90"], d["max"], where])
        return table(["metric", "unit", "runs", "min", "median", "p90", "max", "worst run"], rows,
                     table_class="compact dist")

    def _limits(self, metric: str) -> list[Check]:
        """The criteria on a metric (distinct limits), from the runs' checks."""
        found: dict[tuple[str, float], Check] = {}
        for r in self.runs:
            for c in r.checks:
                if c.metric == metric and math.isfinite(_num(c.limit)):
                    found.setdefault((c.op, _num(c.limit)), c)
        return list(found.values())

    def _varying(self) -> list[KeyMetric]:
        out = []
        for m in self.metrics:
            v = np.array([r.value(m.name) for r in self.runs])
            fin = v[np.isfinite(v)]
            if fin.size >= 2 and np.ptp(fin) > 0:
                out.append(m)
        return out

    def _at(self, where: Mapping[str, Any]) -> list[_Record]:
        """The runs (the repetitions) that set every value in `where` (runs grouped once per set of keys: a
        lookup per cell, not a pass over all runs)."""
        keys = tuple(where)
        groups = self._groups.get(keys)
        if groups is None:
            groups = self._groups[keys] = {}
            for r in self.runs:
                groups.setdefault(tuple(_canon(r.point().get(k)) for k in keys), []).append(r)
        return groups.get(tuple(_canon(x) for x in where.values()), [])

    def _median_at(self, metric: str, where: Mapping[str, Any]) -> float:
        """The median of a metric over the runs (the repetitions) that set every value in `where`."""
        v = [x for r in self._at(where) if math.isfinite(x := r.value(metric))]
        return float(np.median(v)) if v else math.nan

    def _parameter_plots(self) -> list[Html]:
        """Each varying key metric against the swept values, with its pass limit: for two swept keys a heat map
        (cells coloured by the metric, ✗ where the limit is not met); else, per numeric key, the metric over
        that key's values with one line per combination of the other keys (`MAX_LINES`). Repetitions: their
        median. Timing metrics are left out (they measure the machine)."""
        keys = [k for k in self.keys if len({_value_text(r.point().get(k)) for r in self.runs}) > 1]
        rep = " (median over the seeds)" if self.repeated else ""
        plots: list[Html] = []
        for m in self._varying():
            if "time" in m.name:  # solver time per step measures the machine, not the swept values
                continue
            limits = self._limits(m.name)
            levels = [_levels([r.point().get(k) for r in self.runs]) for k in keys]
            if len(keys) == 2 and max(map(len, levels)) <= MAX_HEAT:
                rows, cols = levels
                values = np.array([[self._median_at(m.name, {keys[0]: a, keys[1]: b}) for b in cols] for a in rows])
                outside = np.array([[any(not _meets(v, c) for c in limits) for v in row] for row in values])
                plots.append(heat_map(f"{m.label} over {keys[0]} and {keys[1]}{rep}", keys[0], keys[1],
                                      [_value_text(a) for a in rows], [_value_text(b) for b in cols], values,
                                      outside=outside, unit=m.unit,
                                      limit=", ".join(f"{c.op} {format_number(c.limit)}" for c in limits)))
                continue
            for k in keys:
                xs = _levels([r.point().get(k) for r in self.runs])
                if not all(_is_real(x) for x in xs):
                    continue
                others = [o for o in keys if o != k]
                combos = _levels([tuple(r.point().get(o) for o in others) for r in self.runs])
                if len(combos) <= MAX_LINES:
                    series = {(" ".join(f"{o}={_value_text(v)}" for o, v in zip(others, combo)) or m.label):
                              [self._median_at(m.name, {k: x, **dict(zip(others, combo))}) for x in xs]
                              for combo in combos}
                else:  # too many combinations for a line each: their median and their worst
                    at = [[r.value(m.name) for r in self._at({k: x})] for x in xs]
                    series = {f"median over {', '.join(others)}": [distribution(v)["median"] for v in at],
                              "worst": [worst_value(v, m) for v in at]}
                bounds = {f"{c.op} {format_number(c.limit)}": _num(c.limit) for c in limits}
                lines = {name: Line(v, idle=worst_value(v, m)) for name, v in series.items()}
                plots.append(line_plot(f"{m.label} against {k}{rep}", [float(x) for x in xs], lines, xlabel=k,
                                       ylabel=m.unit, height=170, bounds=bounds, idle_label="worst"))
        return plots

    def _strip_plots(self) -> list[Html]:
        """Per varying key metric, its value per run (x: run index) coloured by the run's status, with the
        criteria limits on it."""
        x = np.array([_num((r.sweep or {}).get("index")) for r in self.runs])
        if not (np.isfinite(x).all() and np.all(np.diff(x) > 0)):
            x = np.arange(len(self.runs), dtype=float)
        statuses = np.array(self.statuses())
        colours = {"passed": "#1a7f37", "failed": "#cf222e", "error": "#9a6700"}
        plots = []
        for m in self.metrics:
            v = np.array([r.value(m.name) for r in self.runs])
            fin = v[np.isfinite(v)]
            if fin.size < 2 or np.ptp(fin) == 0:
                continue
            series = {s: Line(np.where(statuses == s, v, np.nan), color=c, style="points",
                              idle=worst_value(v[statuses == s], m))
                      for s, c in colours.items() if np.isfinite(v[statuses == s]).any()}
            bounds = {f"{c.op} {format_number(c.limit)}": _num(c.limit)  # the criteria
                      for r in self.runs for c in r.checks if c.metric == m.name and math.isfinite(_num(c.limit))}
            plots.append(line_plot(f"{m.label} per run", x, series, xlabel="run index", ylabel=m.unit, height=150,
                                   bounds=bounds, idle_label="worst"))
        return plots

    def _runs_table(self) -> Html:
        headers: list[Any] = ["run"] + (["repetition"] if self.repeated else []) + list(self.keys) + ["status"]
        headers += [Html(f"{escape(m.label)}<br><small>{escape(m.unit)}</small>") for m in self.metrics]
        headers += ["failing", "files"]
        rows = []
        for r in self.runs:
            name = Html(f'<span id="{escape(r.anchor)}-row" data-run="{escape(r.name)}"></span>'
                        + (_link("#" + r.anchor, r.name) if r.full else escape(r.name)))
            fails = [*r.failing(), *([r.scrub(r.rec.error).splitlines()[0][:200]] if r.rec.error else [])]
            row: list[Any] = [name, *([_num((r.sweep or {}).get("repetition"))] if self.repeated else [])]
            row += [_value_text(r.point()[k]) if k in r.point() else _NONE for k in self.keys]
            row += [r.status_cell(), *(r.value(m.name) for m in self.metrics)]
            row += [Html("".join(f'<div class="fails">✗ {escape(f)}</div>' for f in fails)) if fails else _NONE,
                    r.files()]
            rows.append(row)
        return table(headers, rows, classes=[None] * (len(headers) - 1) + ["nowrap"], table_class="runs")

    def sections(self) -> str:
        return "\n".join([self.section(), *(r.section() for r in self.runs if r.full)])


MAX_LINES = 8
"""Lines per plot of a metric against a swept key: one per combination of the other keys up to this many, else
their median and worst."""
MAX_HEAT = 30
"""A heat map for two swept keys with at most this many values each (else line plots)."""


def _is_real(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _canon(value: Any) -> str:
    """A swept value as comparable text (equal values, equal text)."""
    return json.dumps(value, sort_keys=True, default=str)


def _levels(values: Sequence[Any]) -> list[Any]:
    """The distinct values in order: sorted when all are numbers, else in order of first appearance."""
    seen: dict[str, Any] = {}
    for v in values:
        seen.setdefault(_canon(v), v)
    out = list(seen.values())
    return sorted(out) if all(_is_real(v) for v in out) else out


def _meets(value: float, check: Check) -> bool:
    """Whether a value meets a criterion (NaN: no verdict, counted as meeting it)."""
    if not math.isfinite(value):
        return True
    limit = _num(check.limit)
    return value <= limit if check.op == "<=" else value >= limit if check.op == ">=" else True


def _items(records: Sequence[_Record]) -> Iterator[_Record | _Sweep]:
    """The report's entries in summary order: each scenario outside a sweep, each sweep at its first run."""
    bases: dict[str, list[_Record]] = {}
    for r in records:
        if r.sweep is not None:
            bases.setdefault(str(r.sweep["base"]), []).append(r)
    done = set()
    for r in records:
        if r.sweep is None:
            yield r
        elif (base := str(r.sweep["base"])) not in done:
            done.add(base)
            yield _Sweep(len(done), base, bases[base])


# ------------------------------------------------------------------------------------- comparison groups

COMPARE_BLOCKS = ("plant", "estimator", "controller", "reference")


class _Group:
    """Scenarios (outside sweeps) with the same `group`: blocks and key metrics side by side, overlays.

    The table has a column per scenario and a row per block and metric (a group has a few scenarios and many
    metrics: so it fits the page), the best value of each metric row highlighted."""

    def __init__(self, number: int, name: str, members: list[_Record]) -> None:
        self.name, self.members = name, members
        self.anchor = f"group{number}-" + slug(name)
        self.number = number

    def section(self) -> str:
        metrics = present(r.rec for r in self.members)
        headers = ["", "unit", *(_link("#" + r.anchor, breakable(r.name)) for r in self.members)]
        rows: list[list[Any]] = [["status", "", *(r.status_cell() for r in self.members)]]
        rows += [[k, "", *(r.scrub(r.meta.get(k)) if r.meta.get(k) else _NONE for r in self.members)]
                 for k in COMPARE_BLOCKS]
        for m in metrics:
            values = [r.value(m.name) for r in self.members]
            best = best_mask(values, m)
            rows.append([m.label, m.unit, *(Cell(v, "best" if b else "") for v, b in zip(values, best))])
        traces = [(r.name, r.overlay_columns()) for r in self.members]
        plots = overlay_figures(traces, f"cmp{self.number}")
        parts = [
            f'<section class="card compare" id="{escape(self.anchor)}" data-group="{escape(self.name)}">',
            f'<h2>Comparison: {escape(self.name)}<a class="top" href="#summary">↑ summary</a></h2>',
            f'<div class="meta">{len(self.members)} scenarios · best value per row highlighted</div>',
            '<div class="scroll">', table(headers, rows, table_class="compare"), "</div>",
        ]
        if plots:
            parts += ['<div class="plots">', *plots, "</div>"]
        parts.append("</section>")
        return "\n".join(parts)


def _groups(records: Sequence[_Record]) -> list[_Group]:
    members: dict[str, list[_Record]] = {}
    for r in records:
        if r.group is not None:
            members.setdefault(r.group, []).append(r)
    named = [(name, rs) for name, rs in members.items() if len(rs) >= 2]
    return [_Group(i + 1, name, rs) for i, (name, rs) in enumerate(named)]


# ---------------------------------------------------------------------------------------- header, summary

UNFINISHED_SHOWN = 50
"""The banner of an interrupted suite names at most this many of the runs it did not finish."""


def _unfinished(not_run: Sequence[RunRecord], listed: int) -> str:
    """The banner of a suite that did not finish: how many of its runs are missing from this report, which, and
    why (the reason summary.json gives); empty for a complete suite."""
    if not not_run:
        return ""
    names = ", ".join(r.scenario for r in not_run[:UNFINISHED_SHOWN]) + (", …" if len(not_run) > UNFINISHED_SHOWN
                                                                         else "")
    reasons = "; ".join(dict.fromkeys(str(r.error or "not run") for r in not_run))
    return ('<section class="card" id="unfinished" role="alert" style="border: 2px solid var(--fail); '
            'background: var(--fail-bg)"><h2>Incomplete: '
            f'{len(not_run)} of {listed} run{"s" if listed != 1 else ""} did not finish</h2>'
            f'<p>{escape(reasons)}.</p><p>Not in this report (skipped in summary.json and junit.xml): '
            f'{escape(names)}</p></section>')


def _header(records: Sequence[_Record], items: Sequence[_Record | _Sweep], finished: str, not_run: int = 0) -> Html:
    counts = {s: sum(1 for r in records if r.status == s) for s in ("passed", "failed", "error")}
    wall = sum(v for r in records if math.isfinite(v := _num(r.metrics.get("wall_time_s"))))
    pills = " ".join(badge(s, f"{n} {s}") for s, n in counts.items())
    if not_run:
        pills += " " + badge("failed", f"{not_run} not run")
    regressed = sum(bool(r.regressions) for r in records)
    if regressed:
        pills += " " + badge("failed", f"{regressed} regression{'s' if regressed > 1 else ''}")
    sweeps = [i for i in items if isinstance(i, _Sweep)]
    in_sweeps = (f" ({sum(len(s.runs) for s in sweeps)} in {len(sweeps)} sweep{'s' if len(sweeps) > 1 else ''})"
                 if sweeps else "")
    return Html(
        f"<span>{len(records)} scenario{'s' if len(records) != 1 else ''}{in_sweeps}</span><span>{pills}</span>"
        f"<span>run finished {escape(finished)}</span>"
        f"<span>total scenario wall time {escape(format_number(wall))} s</span>"
    )


@dataclass(frozen=True)
class _Column:
    """One column of the summary table: its header, unit, CSS class and the cell of a scenario or a sweep."""

    header: str
    unit: str
    cell: Callable[[_Record | _Sweep], Any]
    cls: str | None = None


def _metric_column(header: str, unit: str, name: str) -> _Column:
    return _Column(header, unit, lambda item: item.metric_cell(name))


SUMMARY_COLUMNS = (
    _Column("scenario", "", lambda item: item.title_cell()),
    _Column("status", "", lambda item: item.status_cell()),
    _metric_column("RMSE v<sub>x</sub>", "m/s", "rmse_vx"),
    _metric_column("RMSE ω", "rad/s", "rmse_omega"),
    _metric_column("RMSE v̂<sub>y</sub>", "m/s", "rmse_vy_hat"),
    _Column("violations", "u / Δu / track", lambda item: item.violations_cell()),
    _metric_column("controller", "median ms", "ctrl_time_ms_median"),
    _metric_column("estimator", "median ms", "est_time_ms_median"),
    _metric_column("best lap", "s", "best_lap_s"),
    _Column("checks", "passed/total", lambda item: item.checks_cell(), "checks"),
    _Column("wall", "s", lambda item: item.wall_cell()),
    _Column("files", "", lambda item: item.files()),
)
"""The summary table: one row per scenario outside a sweep, and one per sweep (its worst values)."""


def _summary(items: Sequence[_Record | _Sweep]) -> str:
    headers = [Html(f"{c.header}<br><small>{escape(c.unit)}</small>" if c.unit else c.header) for c in SUMMARY_COLUMNS]
    rows = [[c.cell(item) for c in SUMMARY_COLUMNS] for item in items]
    return (
        '<section class="card" id="summary"><h2>Summary</h2><div class="scroll">'
        + table(headers, rows, classes=[c.cls for c in SUMMARY_COLUMNS])
        + "</div></section>\n"
    )


# ---------------------------------------------------------------------------------------- provenance, history

PROVENANCE_ROWS = (("testbench", "testbench_version"), ("git commit", "git_commit"), ("uncommitted changes", "git_dirty"),
                   ("Python", "python"), ("platform", "platform"))


def _identity(entry: Any) -> str:
    """'BARC.fmu · sha256 f1edbb48… · BARC, FMI 2.0' for an fmu / model / file entry of a provenance."""
    if not isinstance(entry, Mapping):
        return "—"
    sha = str(entry.get("sha256") or "")
    extra = ", ".join(str(entry[k]) if k == "model_identifier" else f"FMI {entry[k]}"
                      for k in ("model_identifier", "fmi_version") if entry.get(k))
    return " · ".join(p for p in (str(entry.get("file", "")), f"sha256 {sha[:12]}…" if sha else "", extra) if p)


def _provenance_table(prov: Mapping[str, Any], scrub: Callable[[Any], str]) -> Html:
    """One run's provenance: where its result came from, and every block's effective settings."""
    rows: list[list[Any]] = [[label, format_number(prov.get(key))] for label, key in PROVENANCE_ROWS]
    rows += [["seed", format_number(prov.get("seed"))], ["plant FMU", _identity(prov.get("fmu"))],
             ["TS model", _identity(prov.get("model")) if prov.get("model") else "not used"]]
    rows += [["file read", _identity(f)] for f in prov.get("files") or []]
    settings = prov.get("settings")
    if isinstance(settings, Mapping):
        rows += [[f"{kind} settings", Html(f"<pre>{escape(scrub(json.dumps(value, indent=1)))}</pre>")]
                 for kind, value in settings.items()]
    return table(["", "value"], rows, table_class="compact prov")


def _suite_provenance(records: Sequence[_Record]) -> str:
    """The whole run's provenance: each field's distinct values over the runs (one value for most runs)."""
    provs = [r.meta["provenance"] for r in records if isinstance(r.meta.get("provenance"), Mapping)]
    if not provs:
        return ""

    def distinct(values: Sequence[str]) -> str:
        seen = list(dict.fromkeys(values))
        if len(seen) == 1:
            return seen[0]
        return "; ".join(f"{v} ({values.count(v)} runs)" for v in seen)

    rows = [[label, distinct([format_number(p.get(key)) for p in provs])] for label, key in PROVENANCE_ROWS]
    rows += [["plant FMU", distinct([_identity(p.get("fmu")) for p in provs])],
             ["TS model", distinct([_identity(p.get("model")) if p.get("model") else "not used" for p in provs])]]
    files = list(dict.fromkeys(_identity(f) for p in provs for f in p.get("files") or []))
    if files:
        rows.append(["files read", "; ".join(files)])
    return ('<section class="card" id="provenance"><h2>Provenance<a class="top" href="#summary">↑ summary</a></h2>'
            '<div class="meta">where these results come from (per run: its section, and metrics.json)</div>'
            + table(["", "value"], rows, table_class="compact prov") + "</section>")


HISTORY_RUNS = 30
"""The report's history plot shows this many of the latest runs of the results root."""


def _history(db: Path, results_dir: Path) -> str:
    """The results root's history: passed / failed / error per run (this one marked) and links to the latest
    reports; empty when there is no history."""
    runs = suite_trend(db, HISTORY_RUNS)
    if not runs:
        return ""
    x = np.array([r.id for r in runs], dtype=float)
    series = {"passed": Line([r.passed for r in runs], color="#1a7f37"),
              "failed": Line([r.failed for r in runs], color="#cf222e"),
              "error": Line([r.errors for r in runs], color="#9a6700")}
    here = [r.id for r in runs if r.folder == results_dir.name]
    title = (f"runs of the last {len(runs)} testbench runs in this results root" if len(runs) > 1 else
             "runs of the one testbench run so far in this results root")
    plot = line_plot(title, x, series, xlabel="run (history id)", ylabel="runs", height=150,
                     markers={"this run": float(here[-1])} if here else None, idle_label="latest")
    rows = [[r.id, r.finished.replace("T", " ")[:16], r.commit, r.passed, r.failed, r.errors,
             _link(f"../{quote(r.folder)}/index.html", r.folder) if not Path(r.folder).is_absolute() else "—"]
            for r in runs[::-1][:10]]
    return ('<section class="card" id="history"><h2>History<a class="top" href="#summary">↑ summary</a></h2>'
            f'<div class="meta">{escape(HISTORY_FILE)} of the results root · <code>testbench history --root '
            f'{escape(results_dir.resolve().parent.name)}</code> prints the trend of any metric</div>'
            f'<div class="plots">{plot}</div>'
            + table(["run", "finished", "commit", "passed", "failed", "error", "report"], rows, table_class="compact")
            + "</section>")
