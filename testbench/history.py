"""The history of a results root: every `testbench run` appends its provenance and metrics to one embedded SQLite
file (`reports/history.sqlite`), and `testbench history` prints the trend of a metric over the runs.

Tables: `runs` (one row per `testbench run`: when, its folder, version, git commit and dirtiness, Python,
platform, counts, interrupted), `results` (one row per run and scenario: status, seed, input hash, FMU and
model sha256, the metrics its criteria check) and `metrics` (one row per run, scenario and scalar metric).
No server: SQLite locks the file, so runs that finish at the same time both append.
"""
from __future__ import annotations

import datetime as _dt
import math
import sqlite3
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from testbench.errors import InputError
from testbench.results import RunRecord, Status, counts

SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY, finished TEXT NOT NULL, folder TEXT NOT NULL, testbench_version TEXT,
    git_commit TEXT, git_dirty INTEGER, python TEXT, platform TEXT,
    passed INTEGER NOT NULL, failed INTEGER NOT NULL, errors INTEGER NOT NULL, interrupted INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS results (
    run_id INTEGER NOT NULL REFERENCES runs(id), scenario TEXT NOT NULL, status TEXT NOT NULL, seed INTEGER,
    input_hash TEXT, fmu_sha256 TEXT, model_sha256 TEXT, criteria TEXT, PRIMARY KEY (run_id, scenario));
CREATE TABLE IF NOT EXISTS metrics (
    run_id INTEGER NOT NULL REFERENCES runs(id), scenario TEXT NOT NULL, metric TEXT NOT NULL, value REAL,
    PRIMARY KEY (run_id, scenario, metric));
CREATE INDEX IF NOT EXISTS metrics_of ON metrics (scenario, metric);
CREATE INDEX IF NOT EXISTS results_of ON results (scenario, run_id);
"""
HISTORY_FILE = "history.sqlite"
"""The history database of a results root (the parent of each run's folder: `reports/history.sqlite`)."""
SPARKS = "▁▂▃▄▅▆▇█"
SPARK_MIN_SPAN = 0.1
"""The least range of a sparkline's scale, as a fraction of its values' magnitude (each of the 8 levels then
stands for at least 1.25 % of it)."""


@dataclass(frozen=True)
class Run:
    """One `testbench run` in the history."""

    id: int
    finished: str
    folder: str
    git_commit: str | None
    git_dirty: bool | None
    testbench_version: str | None
    passed: int
    failed: int
    errors: int
    interrupted: bool

    @property
    def commit(self) -> str:
        """The short commit, `+` when the checkout was dirty, `-` when unknown."""
        if not self.git_commit:
            return "-"
        return self.git_commit[:10] + ("+" if self.git_dirty else "")


def _connect(db: Path) -> sqlite3.Connection:
    con = sqlite3.connect(db, timeout=30.0)
    con.executescript(SCHEMA)
    return con


def _open(db: Path) -> sqlite3.Connection:
    """An existing history database (InputError when there is none: nothing to show)."""
    if not Path(db).is_file():
        raise InputError("no history here yet (each `testbench run` appends to it)", file=str(db))
    try:
        con = sqlite3.connect(f"file:{Path(db).resolve()}?mode=ro", uri=True, timeout=30.0)
        con.execute("SELECT 1 FROM runs LIMIT 1")
    except sqlite3.DatabaseError as exc:
        raise InputError(f"not a testbench history database: {exc}", file=str(db)) from None
    return con


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(value) else None


def append_run(db: Path, out_dir: Path, records: Sequence[RunRecord], interrupted: bool = False,
               provenance: Mapping[str, Any] | None = None) -> int:
    """Append one `testbench run` (its records) to the history in `db`; returns the run's id. `provenance`:
    the suite's (its run context's; None: found here)."""
    if provenance is None:
        from testbench.provenance import process_provenance

        provenance = process_provenance()
    n = counts(records)
    try:
        folder = str(Path(out_dir).resolve().relative_to(Path(db).resolve().parent))
    except ValueError:
        folder = str(Path(out_dir).resolve())
    finished = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
    with _connect(db) as con:
        cur = con.execute(
            "INSERT INTO runs (finished, folder, testbench_version, git_commit, git_dirty, python, platform, "
            "passed, failed, errors, interrupted) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (finished, folder, provenance["testbench_version"], provenance["git_commit"], provenance["git_dirty"],
             provenance["python"], provenance["platform"], n[Status.PASSED], n[Status.FAILED], n[Status.ERROR], int(interrupted)))
        run_id = cur.lastrowid
        assert run_id is not None  # an INSERT sets it
        con.executemany("INSERT INTO results VALUES (?, ?, ?, ?, ?, ?, ?, ?)", [
            (run_id, r.scenario, str(r.status), r.meta.get("seed"), r.meta.get("input_hash"),
             _sha(r, "fmu"), _sha(r, "model"), ",".join(r.meta.get("criteria") or {})) for r in records])
        con.executemany("INSERT INTO metrics VALUES (?, ?, ?, ?)", [
            (run_id, r.scenario, name, v) for r in records for name, value in r.metrics.items()
            if (v := _number(value)) is not None])
    con.close()
    return run_id


def _sha(record: RunRecord, part: str) -> str | None:
    prov = record.meta.get("provenance")
    entry = prov.get(part) if isinstance(prov, dict) else None
    return entry.get("sha256") if isinstance(entry, dict) else None


def runs(db: Path, last: int | None = None) -> list[Run]:
    """The runs in the history, oldest first (the `last` ones only, when given)."""
    con = _open(db)
    rows = con.execute("SELECT id, finished, folder, git_commit, git_dirty, testbench_version, passed, failed, "
                       "errors, interrupted FROM runs ORDER BY id DESC" + (f" LIMIT {int(last)}" if last else ""))
    out = [Run(r[0], r[1], r[2], r[3], None if r[4] is None else bool(r[4]), r[5], r[6], r[7], r[8], bool(r[9]))
           for r in rows]
    con.close()
    return out[::-1]


SERIES = ("SELECT r.id, res.status, m.value FROM results res JOIN runs r ON r.id = res.run_id "
          "LEFT JOIN metrics m ON m.run_id = res.run_id AND m.scenario = res.scenario AND m.metric = ? "
          "WHERE res.scenario = ? ORDER BY res.run_id DESC")
"""One scenario's metric over the runs that ran it, newest first (index `results_of`: no scan of the history)."""


def _series(con: sqlite3.Connection, scenario: str, metric: str,
            last: int | None) -> list[tuple[int, str, float | None]]:
    """(run id, status, value) of one scenario's metric over the runs that ran it, oldest first."""
    rows = con.execute(SERIES + (f" LIMIT {int(last)}" if last else ""), (metric, scenario)).fetchall()
    return rows[::-1]


def series(db: Path, scenario: str, metric: str, last: int | None = None) -> list[tuple[Run, str, float | None]]:
    """(run, status, value) of one scenario's metric over the runs that ran it, oldest first."""
    con = _open(db)
    try:
        rows = _series(con, scenario, metric, last)
    finally:
        con.close()
    by_id = {r.id: r for r in runs(db)}
    return [(by_id[i], status, value) for i, status, value in rows]


def criteria_of(db: Path, scenario: str) -> list[str]:
    """The metrics the scenario's criteria checked in its latest run."""
    con = _open(db)
    row = con.execute("SELECT criteria FROM results WHERE scenario = ? ORDER BY run_id DESC LIMIT 1",
                      (scenario,)).fetchone()
    con.close()
    return [m for m in (row[0] if row and row[0] else "").split(",") if m]


def scenarios_with(db: Path, metric: str) -> list[str]:
    con = _open(db)
    names = [r[0] for r in con.execute("SELECT DISTINCT scenario FROM metrics WHERE metric = ? ORDER BY scenario",
                                       (metric,))]
    con.close()
    return names


def sparkline(values: Iterable[float | None], min_span: float = SPARK_MIN_SPAN) -> str:
    """Values as a line of block characters (a gap for a missing value) on a scale from their lowest (▁) to
    their highest (█) value that spans at least `min_span` times their largest magnitude: a narrower set of
    values keeps the first one in the middle of ▄ (as far as the others fit), so a change of a fraction of a
    percent stays a flat line, one of 100 % fills the height."""
    vals = list(values)
    finite = [v for v in vals if v is not None and math.isfinite(v)]
    if not finite:
        return " " * len(vals)
    lo, hi = min(finite), max(finite)
    least = min_span * max(abs(lo), abs(hi))
    if hi - lo < least:
        middle = (len(SPARKS) // 2 - 0.5) / len(SPARKS)
        lo = min(lo, max(finite[0] - middle * least, hi - least))
        hi = lo + least
    span = hi - lo
    return "".join(" " if v is None or not math.isfinite(v) else
                   SPARKS[0 if span == 0 else min(len(SPARKS) - 1, int((v - lo) / span * len(SPARKS)))] for v in vals)


def change(values: Iterable[float | None]) -> str:
    """The change from the first to the last value: relative ('+0.4%'), absolute when the first is 0 ('±0' when
    none), '' with fewer than two values."""
    finite = [v for v in values if v is not None and math.isfinite(v)]
    if len(finite) < 2:
        return ""
    first, last = finite[0], finite[-1]
    if last == first:
        return "±0"
    return f"{(last - first) / abs(first):+.1%}" if first != 0 else f"{last - first:+.4g}"


def trend(values: Sequence[float | None]) -> str:
    """A sparkline with the change beside it ('▄▄▅ +0.4%'), the text `testbench history` and the report show."""
    return " ".join(p for p in (sparkline(values), change(values)) if p)


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.4g}"


def _table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(headers)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(headers, widths))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(line.rstrip() for line in lines)


def history_text(db: Path, scenario: str | None = None, metrics: Sequence[str] = (), last: int = 20) -> str:
    """The text `testbench history` prints (see the CLI): the runs; one scenario's metrics over them; or one
    metric's trend for every scenario."""
    all_runs = runs(db, last)
    if scenario is None and not metrics:
        rows = [[str(r.id), r.finished.replace("T", " ")[:19], r.commit, str(r.passed), str(r.failed), str(r.errors),
                 r.folder + (" (interrupted)" if r.interrupted else "")] for r in all_runs]
        return (f"{db}: {len(all_runs)} run{'s' if len(all_runs) != 1 else ''}\n"
                + _table(["run", "finished", "commit", "passed", "failed", "error", "folder"], rows))
    if scenario is None:
        metric = metrics[0]
        rows = []
        for name in scenarios_with(db, metric):
            vals = [v for _, _, v in series(db, name, metric, last)]
            finite = [v for v in vals if v is not None]
            if not finite:
                continue
            rows.append([name, str(len(vals)), _fmt(finite[0]), _fmt(finite[-1]), change(vals), _fmt(min(finite)),
                         _fmt(max(finite)), sparkline(vals)])
        if not rows:
            raise InputError(f"no scenario has the metric {metric!r} in the history", file=str(db))
        return f"{metric} over the last {last} runs of {db}\n" + _table(
            ["scenario", "runs", "first", "last", "change", "min", "max", "trend"], rows)
    names = list(metrics) or criteria_of(db, scenario) or ["rmse_vx"]
    columns = {m: series(db, scenario, m, last) for m in names}
    first = columns[names[0]]
    if not first:
        raise InputError(f"no scenario {scenario!r} in the history", file=str(db))
    rows = [[str(run.id), run.finished.replace("T", " ")[:19], run.commit, status,
             *(_fmt(columns[m][k][2]) for m in names)] for k, (run, status, _) in enumerate(first)]
    trends = "\n".join(f"{m}: {trend([v for _, _, v in columns[m]])}" for m in names)
    return (f"{scenario} over the last {len(first)} runs of {db}\n"
            + _table(["run", "finished", "commit", "status", *names], rows) + "\n" + trends)


def suite_trend(db: Path, last: int = 30) -> list[Run]:
    """The last runs for the report's history plot ([] when there is no history)."""
    try:
        return runs(db, last)
    except InputError:
        return []


def scenario_trends(db: Path, scenario: str, metrics: Sequence[str], last: int = 30) -> dict[str, list[float | None]]:
    """For the report: each metric's values over the scenario's last runs, oldest first (None where a run has
    no such metric; {} when there is no history)."""
    try:
        con = _open(db)
    except InputError:
        return {}
    try:
        return {metric: [v for _, _, v in _series(con, scenario, metric, last)] for metric in metrics}
    finally:
        con.close()
