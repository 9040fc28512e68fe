"""`testbench compare OLD NEW`: what changed between two results folders of `testbench run`.

Runs are matched by name (sweep runs by their sweep, swept values and repetition). For each one in both: its status change and the change of every number metric
(absolute and relative). A scenario regressed when its status got worse (passed -> failed -> error) or when a
metric that has a better direction got worse by more than the tolerance `atol + rtol * |old|`: the key metrics
of the report (tracking and estimation errors, violations, failures, lap time) and every metric the scenario's
criteria bound (a `max` criterion: lower is better; `min`: higher). Timing metrics (wall time, solver time per
step, realtime factor) are shown but never flagged: they measure the machine. Scenarios only in NEW are new;
those only in OLD are missing, and a missing scenario is a regression (a CI gate must not pass because the
suite shrank or stopped early: the runs an interrupted NEW did not finish are missing) unless `allow_missing`
(`--allow-missing`: a selection that differs on purpose).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from testbench.errors import InputError
from testbench.results import RunRecord, Status

DEFAULT_RTOL = 0.05
DEFAULT_ATOL = 1e-9
STATUS_RANK = {Status.PASSED: 0, Status.FAILED: 1, Status.ERROR: 2}
CONSOLE_ROWS = 25
"""The console table shows at most this many rows (regressions first); the page has them all."""
OVERLAYS = 20
"""Scenarios with trace overlays on the page (regressions first, then the largest changes)."""


def _is_timing(metric: str) -> bool:
    return "time" in metric or metric == "realtime_factor" or metric == "steps"


@dataclass(frozen=True)
class Delta:
    """One metric of one scenario in both runs."""

    metric: str
    old: float
    new: float
    worse: bool | None
    """True when it got worse beyond the tolerance, False when better beyond it, None: within it or no
    direction (a timing metric, or one without a better direction)."""

    @property
    def change(self) -> float:
        return self.new - self.old

    @property
    def relative(self) -> float:
        if self.old != 0:
            return self.change / abs(self.old)
        return 0.0 if self.change == 0 else math.copysign(math.inf, self.change)


@dataclass
class Change:
    """One scenario in both runs."""

    name: str
    label: str
    old: RunRecord
    new: RunRecord
    deltas: list[Delta] = field(default_factory=list)

    @property
    def status_worse(self) -> bool:
        return STATUS_RANK[self.new.status] > STATUS_RANK[self.old.status]

    @property
    def regressed(self) -> bool:
        return self.status_worse or any(d.worse for d in self.deltas)

    @property
    def improved(self) -> bool:
        return not self.regressed and (STATUS_RANK[self.new.status] < STATUS_RANK[self.old.status]
                                       or any(d.worse is False for d in self.deltas))

    @property
    def changed(self) -> list[Delta]:
        return [d for d in self.deltas if d.old != d.new and not (math.isnan(d.old) and math.isnan(d.new))]

    def weight(self) -> float:
        """How much it changed, for ordering: the largest relative change of a directional metric."""
        rel = [abs(d.relative) for d in self.deltas if d.worse is not None and math.isfinite(d.relative)]
        return max(rel, default=0.0)


@dataclass
class Comparison:
    old_dir: Path
    new_dir: Path
    changes: list[Change]
    new: list[str]
    missing: list[str]
    rtol: float
    atol: float
    allow_missing: bool = False

    @property
    def regressions(self) -> list[Change]:
        return [c for c in self.changes if c.regressed]

    @property
    def regressed(self) -> bool:
        """What the command's exit status says: a scenario regressed, or one is missing (unless allowed)."""
        return bool(self.regressions) or (bool(self.missing) and not self.allow_missing)

    @property
    def improvements(self) -> list[Change]:
        return [c for c in self.changes if c.improved]

    def ordered(self) -> list[Change]:
        """Regressions, then improvements, then the rest; the largest changes first within each."""
        return sorted(self.changes, key=lambda c: (not c.regressed, not c.improved, -c.weight(), c.name))


def load_results(folder: Path) -> dict[str, RunRecord]:
    """The records of a results folder by scenario name: its `*/metrics.json` (summary.json when a folder
    has none; the runs an interrupted suite did not finish, `skipped` there, are no results); InputError when it
    holds neither."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError("no such results folder", file=str(folder))
    records: dict[str, RunRecord] = {}
    for path in sorted(folder.glob("*/metrics.json")):
        try:
            record = RunRecord.from_json(json.loads(path.read_text(encoding="utf-8")))
        except (OSError, ValueError) as exc:
            raise InputError(f"not a result of testbench run: {exc}", file=str(path)) from None
        records[record.scenario] = record
    if not records and (folder / "summary.json").is_file():
        try:
            for entry in json.loads((folder / "summary.json").read_text(encoding="utf-8")):
                record = RunRecord.from_json(entry)
                if record.status != Status.SKIPPED:
                    records[record.scenario] = record
        except (ValueError, TypeError) as exc:
            raise InputError(f"not a summary of testbench run: {exc}", file=str(folder / "summary.json")) from None
    if not records:
        raise InputError("not a results folder of testbench run (no */metrics.json, no summary.json)",
                         file=str(folder))
    return records


def _directions(record: RunRecord) -> dict[str, bool]:
    """Metric -> higher is better, for the metrics with a better direction in this record."""
    from testbench.report.aggregate import KEY_METRICS

    out = {m.name: m.higher_is_better for m in KEY_METRICS}
    for metric, bound in (record.meta.get("criteria") or {}).items():
        if isinstance(bound, Mapping) and ("max" in bound) != ("min" in bound):
            out[metric] = "min" in bound
    return {k: v for k, v in out.items() if not _is_timing(k)}


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value)


def compare(old_dir: Path, new_dir: Path, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
            allow_missing: bool = False) -> Comparison:
    """Compare two results folders (see the module docstring)."""
    if rtol < 0 or atol < 0:
        raise InputError("--rtol and --atol must be >= 0")
    old = {_key(r): r for r in load_results(old_dir).values()}
    new = {_key(r): r for r in load_results(new_dir).values()}
    changes = []
    for key in [k for k in new if k in old]:
        o, n = old[key], new[key]
        directions = _directions(n)
        deltas = []
        for metric in dict.fromkeys([*o.metrics, *n.metrics]):
            a, b = _number(o.metrics.get(metric)), _number(n.metrics.get(metric))
            if a is None or b is None:
                continue
            worse = None
            if metric in directions and math.isfinite(a) and math.isfinite(b) and abs(b - a) > atol + rtol * abs(a):
                worse = (b < a) if directions[metric] else (b > a)
            deltas.append(Delta(metric, a, b, worse))
        sweep = n.meta.get("sweep")
        label = str(sweep.get("label") or "") if isinstance(sweep, Mapping) else ""
        changes.append(Change(n.scenario, label, o, n, deltas))
    return Comparison(Path(old_dir), Path(new_dir), changes, [_shown(r) for k, r in new.items() if k not in old],
                      [_shown(r) for k, r in old.items() if k not in new], rtol, atol, allow_missing)


def _key(record: RunRecord) -> str:
    """What matches a run across two results: its name, or for a sweep run the sweep, the values it set and
    its repetition (so a sweep whose values changed compares like with like, whatever the run numbers)."""
    sweep = record.meta.get("sweep")
    if isinstance(sweep, Mapping) and "base" in sweep:
        return json.dumps([sweep["base"], sweep.get("point"), sweep.get("repetition")], sort_keys=True, default=str)
    return json.dumps(record.scenario)


def _shown(record: RunRecord) -> str:
    sweep = record.meta.get("sweep")
    label = sweep.get("label") if isinstance(sweep, Mapping) else None
    return f"{record.scenario} [{label}]" if label else record.scenario


def _num(value: float) -> str:
    return "-" if math.isnan(value) else f"{value:.4g}"


def _pct(d: Delta) -> str:
    return "" if not math.isfinite(d.relative) else f"{d.relative:+.1%}"


def console_text(cmp: Comparison, page: Path | None = None) -> str:
    """The short table the command prints: a headline, then one row per notable metric change."""
    head = (f"{cmp.old_dir} -> {cmp.new_dir}: {len(cmp.changes)} scenarios in both, {len(cmp.new)} new, "
            f"{len(cmp.missing)} missing; {len(cmp.regressions)} regressed, {len(cmp.improvements)} improved "
            f"(tolerance {cmp.atol:g} + {cmp.rtol:g}·|old|)")
    rows = []
    for c in cmp.ordered():
        if not (c.regressed or c.improved):
            continue
        status = str(c.new.status) if c.new.status == c.old.status else f"{c.old.status} -> {c.new.status}"
        flagged = [d for d in c.deltas if d.worse is not None]
        name = f"{c.name} [{c.label}]" if c.label else c.name
        if not flagged:
            rows.append([name, status, "", "", "", "", "", "REGRESSED" if c.regressed else "improved"])
        for d in flagged:
            rows.append([name, status, d.metric, _num(d.old), _num(d.new), f"{d.change:+.3g}", _pct(d),
                         "REGRESSED" if d.worse else "improved"])
            name = status = ""
    lines = [head]
    if rows:
        shown = rows[:CONSOLE_ROWS]
        headers = ["scenario", "status", "metric", "old", "new", "change", "rel", ""]
        widths = [max(len(h), *(len(r[i]) for r in shown)) for i, h in enumerate(headers)]
        lines += ["  ".join(h.ljust(w) for h, w in zip(headers, widths)).rstrip()]
        lines += ["  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip() for r in shown]
        if len(rows) > len(shown):
            lines.append(f"... {len(rows) - len(shown)} more rows" + (f" in {page}" if page else ""))
    if cmp.new:
        lines.append("new: " + ", ".join(cmp.new[:CONSOLE_ROWS]) + (" ..." if len(cmp.new) > CONSOLE_ROWS else ""))
    if cmp.missing:
        lines.append("missing: " + ", ".join(cmp.missing[:CONSOLE_ROWS])
                     + (" ..." if len(cmp.missing) > CONSOLE_ROWS else ""))
        lines.append(f"{len(cmp.missing)} missing scenario{'s' if len(cmp.missing) != 1 else ''} in NEW: "
                     + ("allowed (--allow-missing)" if cmp.allow_missing else
                        "a regression (pass --allow-missing when NEW leaves them out on purpose)"))
    if page is not None:
        lines.append(f"page: {page}")
    return "\n".join(lines)


def write_compare_page(cmp: Comparison, out_dir: Path) -> Path:
    """`out_dir/compare.html`: the headline, every scenario's status and metric changes, new and missing
    scenarios, and old-vs-new trace overlays of the regressed and most changed scenarios."""
    from testbench.atomic import write_text
    from testbench.report.figures import overlay_figures, read_trace
    from testbench.report.html import Html, badge, escape, render_page, table

    def status(c: Change) -> Html:
        if c.new.status == c.old.status:
            return badge(str(c.new.status))
        return Html(f"{badge(str(c.old.status))} → {badge(str(c.new.status))}")

    def verdict(c: Change) -> Html:
        return badge("failed", "regressed") if c.regressed else badge("passed", "improved") if c.improved else \
            Html('<span class="none">—</span>')

    def changes_cell(c: Change) -> Html:
        parts = [f'<div class="{"fails" if d.worse else ""}">{escape(d.metric)}: {escape(_num(d.old))} → '
                 f"{escape(_num(d.new))} ({escape(_pct(d) or f'{d.change:+.3g}')})</div>"
                 for d in c.changed if d.worse is not None]
        return Html("".join(parts)) if parts else Html('<span class="none">—</span>')

    ordered = cmp.ordered()
    rows = [[Html(f'<a href="#c{i}">{escape(c.name)}</a>' if i < OVERLAYS else escape(c.name)), c.label, status(c),
             verdict(c), changes_cell(c)] for i, c in enumerate(ordered)]
    parts = ['<section class="card" id="summary"><h2>Scenarios in both</h2><div class="scroll">',
             table(["scenario", "swept values", "status", "verdict", "changed metrics (old → new)"], rows),
             "</div></section>"]
    missing = "Missing scenarios (only in OLD)" + (": allowed" if cmp.allow_missing else ": a regression")
    for title, names in (("New scenarios (only in NEW)", cmp.new), (missing, cmp.missing)):
        if names:
            parts.append(f'<section class="card"><h2>{escape(title)}</h2><p>{escape(", ".join(names))}</p></section>')
    for i, c in enumerate(ordered[:OVERLAYS]):
        if not (c.regressed or c.improved or c.changed):
            continue
        traces = [("old", read_trace(cmp.old_dir / c.old.scenario / "trace.csv")),
                  ("new", read_trace(cmp.new_dir / c.new.scenario / "trace.csv"))]
        plots = overlay_figures(traces, f"c{i}")
        parts.append(f'<section class="card" id="c{i}" data-scenario="{escape(c.name)}"><h2>{escape(c.name)} '
                     f'{status(c)} {verdict(c)}<a class="top" href="#summary">↑ summary</a></h2>'
                     f'<div class="meta">{escape(c.label)}</div>'
                     + ('<div class="plots">' + "".join(plots) + "</div>" if plots else
                        '<p class="none">No traces to overlay.</p>') + "</section>")
    subtitle = Html(f"<span>{escape(cmp.old_dir.name)} → {escape(cmp.new_dir.name)}</span>"
                    f"<span>{badge('failed', f'{len(cmp.regressions)} regressed')} "
                    f"{badge('passed', f'{len(cmp.improvements)} improved')}</span>"
                    f"<span>{len(cmp.changes)} in both · {len(cmp.new)} new · {len(cmp.missing)} missing</span>"
                    f"<span>tolerance {escape(f'{cmp.atol:g} + {cmp.rtol:g}·|old|')}</span>")
    out = Path(out_dir) / "compare.html"
    write_text(out, render_page("Comparison of two runs", Html("\n".join(parts)), subtitle=subtitle))
    return out


def compare_main(old: Path, new: Path, out: Path | None, rtol: float, atol: float,
                 allow_missing: bool = False) -> tuple[str, bool]:
    """The command: compare, write the page (into `out`, default NEW), return the console text and whether
    anything regressed (a missing scenario too, unless `allow_missing`)."""
    cmp = compare(old, new, rtol, atol, allow_missing)
    page = write_compare_page(cmp, out if out is not None else Path(new))
    return console_text(cmp, page), cmp.regressed

