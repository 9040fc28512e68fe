"""A suite of runs: collect and validate scenario files, expand sweeps, dispatch the runs, write every result
as it finishes, resume a stopped suite, and write the suite files (summary.json, junit.xml, the report)."""
from __future__ import annotations

import datetime as _dt
import itertools
import json
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Sequence, TextIO

from testbench.atomic import write_json, write_text
from testbench.errors import InputError
from testbench.interrupt import Stop, handle_signals
from testbench.results import RunRecord, Status, junit_xml
from testbench.run import build_loop, build_spec, close, input_hash, process_provenance, validate, write_result
from testbench.scenario import Scenario, expand
from testbench.scenario.sweep import sweep_error

RESULT_FILES = ("summary.json", "junit.xml", "index.html")


def collect(paths: Sequence[str | Path]) -> list[Path]:
    """Scenario files from files and folders (every *.yaml below a folder, sorted; `abstract: true` skipped later)."""
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            files.extend(sorted(p.rglob("*.yaml")))
        elif p.is_file():
            files.append(p)
        else:
            raise InputError("no such file or folder", file=str(p))
    return files


def load_file(file: str | Path, skip_abstract: bool = False) -> list[Scenario]:
    """The runs of one scenario file, each validated exactly as `run` builds it: the file, then every sweep
    variant (each distinct block and plant variant built once); an error in a sweep value names its key and line.
    An abstract file (a base for `extends:`) is validated and, with `skip_abstract`, makes no runs."""
    sc = validate(file)
    if sc.abstract and skip_abstract:
        return []
    runs = expand(sc)
    built = {build_spec(sc)}
    for run in runs:  # a sweep may set block settings or plant values: build each distinct variant once
        if build_spec(run) not in built:
            built.add(build_spec(run))
            try:
                close(build_loop(run)[0])
            except InputError as exc:
                raise sweep_error(sc, run.sweep_point["point"], exc) from None
    return runs


def check_names(scenarios: Sequence[Scenario]) -> None:
    """Every run needs its own name (its result folder): a name used twice is an input error."""
    seen: dict[str, str] = {}
    for sc in scenarios:
        if sc.name in seen:
            raise sc.error(f"scenario name {sc.name!r} is also used by {seen[sc.name]}", "name")
        seen[sc.name] = sc.source


def load_suite(paths: Sequence[str | Path]) -> list[Scenario]:
    """Load and validate every scenario (sweeps expanded) before running any: bad input stops with exit 2."""
    scenarios = []
    explicit = {Path(p).resolve() for p in paths if Path(p).is_file()}
    for file in collect(paths):
        scenarios.extend(load_file(file, skip_abstract=file.resolve() not in explicit))
    check_names(scenarios)
    if not scenarios:
        raise InputError(f"no scenarios found in {', '.join(map(str, paths))}")
    return scenarios


def prepare_out_dir(out: str | Path | None, overwrite: bool, reports: Path = Path("reports")) -> Path:
    """The output folder: a new `reports/<timestamp>/` (and `reports/latest`), or `out` if it holds no results."""
    if out is None:
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        reports.mkdir(parents=True, exist_ok=True)
        for n in itertools.count(1):
            folder = reports / (stamp if n == 1 else f"{stamp}-{n}")
            try:
                folder.mkdir()  # atomic: two runs started in the same second get different folders
                break
            except FileExistsError:
                continue
        link = reports / "latest"
        tmp = reports / f".latest.{os.getpid()}"
        if tmp.is_symlink() or tmp.exists():
            tmp.unlink()
        tmp.symlink_to(folder.name)
        os.replace(tmp, link)
        return folder
    folder = Path(out)
    old = [folder / f for f in RESULT_FILES if (folder / f).exists()]
    old += [p.parent for p in folder.glob("*/metrics.json")]
    if old and not overwrite:
        raise InputError("already holds results: use --resume to finish that run, --overwrite to replace it, or "
                         "choose another --out", file=str(folder))
    for p in old:
        shutil.rmtree(p) if p.is_dir() else p.unlink()
    folder.mkdir(parents=True, exist_ok=True)
    return folder


SUITE_FILES_EVERY_S = 5.0
"""While runs finish, summary.json and junit.xml are rewritten at most this often [s] (each run's own files at
once); always at the end and on an interrupt. Rewriting them after every run would cost O(N^2) for N runs."""


def write_suite_files(records: Sequence[RunRecord], out_dir: Path) -> None:
    write_json(out_dir / "summary.json", [r.to_json() for r in records])
    write_text(out_dir / "junit.xml", junit_xml(records))


def load_record(folder: Path) -> RunRecord | None:
    """A result written earlier (for --resume), or None if there is none or it is unreadable."""
    try:
        return RunRecord.from_json(json.loads((folder / "metrics.json").read_text()))
    except (OSError, ValueError):
        return None


class Interrupted(Exception):
    """The suite was stopped by a signal: `records` are the runs kept (finished and written, in suite order),
    `stopped` the names of runs that were in progress or never started."""

    def __init__(self, records: list[RunRecord], stopped: list[str], signal_name: str, report: bool) -> None:
        super().__init__(f"interrupted by {signal_name}")
        self.records, self.stopped, self.signal_name, self.report = records, stopped, signal_name, report


def run_suite(scenarios: Sequence[Scenario], out_dir: Path, *, jobs: int = 1, executor: str = "process",
              scheduler: str | None = None, timeout: float | None = None, resume: bool = False,
              baseline: Path | None = None, update_baseline: bool = False, log: TextIO = sys.stderr,
              history: Path | None = None, stop: Stop | None = None) -> list[RunRecord]:
    """Run scenarios, writing each result as it finishes, then the suite files and the report.

    With `resume`, a scenario whose result in `out_dir` was made from the same inputs (`input_hash`) is kept,
    unless it ended as `error` (a crash or a time-out is run again).
    With `baseline`, each trace is compared with the accepted one there (regressions fail the scenario);
    `update_baseline` then makes the new results (except errors) the accepted ones.
    With `history` (an SQLite file), the run's provenance and metrics are appended to it.
    SIGINT / SIGTERM (testbench.interrupt) stop it: every finished run is kept, the suite files and the report
    are written for them, and `Interrupted` is raised.
    """
    from testbench.baseline import BaselineSettings, accept, check_against
    from testbench.executor import DEFAULT_TIMEOUT_S, iter_results
    from testbench.progress import progress_for

    stop = stop or Stop()
    progress = progress_for(log)
    process_provenance()  # once here: forked workers inherit it
    results: dict[int, RunRecord] = {}
    todo = []
    for i, sc in enumerate(scenarios):
        old = load_record(out_dir / sc.name) if resume else None
        if old is not None and old.status != Status.ERROR and old.meta.get("input_hash") == input_hash(sc):
            results[i] = old
            progress.kept(old)
        else:
            todo.append(i)
    where = {"inline": "in this process", "process": f"in {jobs} worker process{'es' if jobs > 1 else ''}",
             "dask": f"on Dask ({scheduler or f'local cluster, {jobs} workers'})"}[executor]
    progress.start(len(scenarios), len(results),
                   f"running {len(todo)} of {len(scenarios)} scenario runs {where}; results in {out_dir}")
    written = time.monotonic()
    dirty = False
    try:
        with handle_signals(stop, log):
            for item in iter_results([scenarios[i] for i in todo], jobs=jobs, executor=executor,
                                     scheduler=scheduler, timeout=timeout or DEFAULT_TIMEOUT_S, stop=stop,
                                     heartbeat=1.0):
                if item is not None:
                    j, result = item
                    i = todo[j]
                    if baseline is not None and not update_baseline and result.status != Status.ERROR:
                        sc = scenarios[i]
                        check_against(result, baseline, BaselineSettings.from_scenario(sc.data.get("baseline")),
                                      sc.step, out_dir)
                    write_result(result, out_dir)
                    results[i] = result
                    progress.finished(result)
                    dirty = True
                if dirty and time.monotonic() - written >= SUITE_FILES_EVERY_S:
                    write_suite_files([results[k] for k in sorted(results)], out_dir)
                    written, dirty = time.monotonic(), False
    finally:
        progress.close()
    ordered = [results[k] for k in sorted(results)]
    if baseline is not None and update_baseline and not stop.requested:
        accept(out_dir, [r.scenario for r in ordered if r.status != Status.ERROR], baseline)
    write_suite_files(ordered, out_dir)
    if history is not None:
        from testbench.history import append_run

        append_run(history, out_dir, ordered, interrupted=stop.requested)
    report = _write_report(out_dir, log)
    if stop.requested:
        raise Interrupted(ordered, [scenarios[i].name for i in todo if i not in results], stop.signal_name, report)
    return ordered


def _write_report(out_dir: Path, log: TextIO) -> bool:
    """The report; a Ctrl-C while it is written (after an interrupt) leaves it out, the other files stay."""
    from testbench.report.suite import write_report

    try:
        write_report(out_dir)
    except KeyboardInterrupt:
        print("interrupted while writing the report: index.html not written", file=log)
        return False
    return True
