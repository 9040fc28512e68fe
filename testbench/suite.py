"""A suite of runs: collect and validate scenario files, expand sweeps, dispatch the runs, write every result
as it finishes, resume a stopped suite, and write the suite files (summary.json, junit.xml, the report)."""
from __future__ import annotations

import contextlib
import datetime as _dt
import itertools
import json
import logging
import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence, TextIO

from testbench.atomic import json_text, write_text
from testbench.context import KEPT_PLANTS, RunContext
from testbench.errors import InputError
from testbench.interrupt import Stop, handle_signals
from testbench.loop import build_loop, build_spec, close
from testbench.results import RunRecord, RunResult, Status, junit_case, junit_xml, not_run
from testbench.run import execute_safely, failed, input_hash, scenario_meta, write_result
from testbench.scenario import Scenario, expand, load_scenario
from testbench.scenario.sweep import sweep_error

if TYPE_CHECKING:
    from testbench.executor import Workers
    from testbench.report.suite import Prepared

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


@dataclass(frozen=True)
class Variant:
    """A distinct loop the runs of a file build (blocks and plant): the run to build it from and, for a sweep
    variant, the file's scenario and the sweep point (its error then names the sweep key and line)."""

    run: Scenario
    base: Scenario | None = None
    point: Mapping[str, Any] | None = None


def check_variant(variant: Variant, context: RunContext | None = None) -> tuple[Path, ...]:
    """Build a variant's loop exactly as a run does (sharing what `context` keeps; None: nothing), then close
    it; returns the files its blocks read."""
    try:
        loop, blocks = build_loop(variant.run, context)
    except InputError as exc:
        if variant.base is None:
            raise
        raise sweep_error(variant.base, variant.point or {}, exc) from None
    close(loop, context)
    return tuple(blocks.files)


def plan(sc: Scenario, skip_abstract: bool = False) -> tuple[list[Scenario], list[Variant]]:
    """The runs of a file's scenario (sweeps expanded; none for an abstract file with `skip_abstract`) and the
    distinct variants to build to validate them: the file itself, then each sweep variant that differs."""
    variants = [Variant(sc)]
    if sc.abstract and skip_abstract:
        return [], variants
    runs = expand(sc)
    built = {build_spec(sc)}
    for run in runs:  # a sweep may set block settings or plant values: build each distinct variant once
        if build_spec(run) not in built:
            built.add(build_spec(run))
            variants.append(Variant(run, sc, (run.sweep_point or {})["point"]))
    return runs, variants


def check_in_worker(variant: Variant) -> tuple[Path, ...]:
    """`check_variant` in a worker process, with its run context (what it keeps then serves its runs)."""
    from testbench.executor import worker_context

    return check_variant(variant, worker_context())


def load_file(file: str | Path, skip_abstract: bool = False, context: RunContext | None = None) -> list[Scenario]:
    """The runs of one scenario file, each validated exactly as `run` builds it: the file, then every sweep
    variant (each distinct block and plant variant built once); an error in a sweep value names its key and line.
    An abstract file (a base for `extends:`) is validated and, with `skip_abstract`, makes no runs."""
    with RunContext(kept_plants=0) if context is None else contextlib.nullcontext(context) as shared:
        sc = load_scenario(file)
        check_variant(Variant(sc), shared)  # the file itself before its sweep is expanded
        runs, variants = plan(sc, skip_abstract)
        for variant in variants[1:]:
            check_variant(variant, shared)
    return runs


def check_names(scenarios: Sequence[Scenario]) -> None:
    """Every run needs its own name (its result folder): a name used twice is an input error."""
    seen: dict[str, str] = {}
    for sc in scenarios:
        if sc.name in seen:
            raise sc.error(f"scenario name {sc.name!r} is also used by {seen[sc.name]}", "name")
        seen[sc.name] = sc.source


def load_suite(paths: Sequence[str | Path], workers: Workers | None = None,
               context: RunContext | None = None) -> list[Scenario]:
    """Load and validate every scenario (sweeps expanded) before running any: bad input stops with exit 2 (the
    first error in file order). `workers`: build the variants in these worker processes (the process executor's,
    which then run the suite: this process never imports the blocks), else here, with `context`. The files each
    variant's blocks read are noted in `context` (give `run_suite` the same one: a resumed run's input hash then
    needs no loop built again)."""
    if context is None:
        with RunContext(kept_plants=0) as fresh:
            return load_suite(paths, workers, fresh)
    scenarios, variants = [], []
    explicit = {Path(p).resolve() for p in paths if Path(p).is_file()}
    for file in collect(paths):
        runs, made = plan(load_scenario(file), skip_abstract=file.resolve() not in explicit)
        scenarios.extend(runs)
        variants.extend(made)
    if workers is None:
        files = [check_variant(v, context) for v in variants]
    else:
        from testbench.executor import WorkerDied

        try:
            files = workers.map(check_in_worker, variants)
        except WorkerDied as exc:  # e.g. an FMU that crashes when it is instantiated
            raise InputError(f"building its plant and blocks crashed the worker process ({exc.reason})",
                             file=exc.item.run.source) from None
    for variant, read in zip(variants, files):
        context.note_files(build_spec(variant.run), read)
    check_names(scenarios)
    if not scenarios:
        raise InputError(f"no scenarios found in {', '.join(map(str, paths))}: add some, or write a starter suite "
                         "with `testbench init DIR`")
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
    shutil.rmtree(folder / STAGING, ignore_errors=True)  # work in progress of a suite that was killed
    folder.mkdir(parents=True, exist_ok=True)
    return folder


SUITE_FILES_EVERY_S = 5.0
"""While runs finish, summary.json and junit.xml are rewritten at most this often [s] (each run's own files at
once); always at the end and on an interrupt."""


STILL_RUNNING = ("not finished: the suite was still running when this file was written (a suite that was killed "
                 "leaves it so; testbench run --resume finishes it)")
"""Why a run is `skipped` in suite files written while the suite runs."""


def interrupted_reason(signal_name: str) -> str:
    """Why a run is `skipped` in the suite files of a suite stopped by a signal."""
    return f"not run: the suite was interrupted ({signal_name}) before this run finished; --resume runs it"


class SuiteFiles:
    """summary.json and junit.xml of a suite, rewritten from each run's parts kept as it finishes (its
    metrics.json text, its junit testcase): a rewrite joins N texts instead of serializing N records again.
    The runs of `planned` not finished when they are written are in them as `skipped`, with the reason: files
    read while the suite runs, or left by a suite that was interrupted or killed, never look complete."""

    def __init__(self, out_dir: Path, planned: Sequence[Scenario] = ()) -> None:
        self.out_dir = out_dir
        self.planned = planned
        self._parts: dict[int, tuple[RunRecord, str, str]] = {}

    def add(self, index: int, record: RunRecord, text: str | None = None) -> None:
        """The run at suite position `index` finished; `text`: its metrics.json as written (else made here)."""
        self._parts[index] = (record, (text or json_text(record.to_json())).rstrip("\n"), junit_case(record))

    def records(self) -> list[RunRecord]:
        """The finished runs' records in suite order."""
        return [self._parts[k][0] for k in sorted(self._parts)]

    def write(self, unfinished: str = STILL_RUNNING) -> None:
        """Both files, the runs not finished as `skipped` because `unfinished`."""
        parts = [self._parts[k] if k in self._parts else self._not_run(k, unfinished)
                 for k in sorted({*self._parts, *range(len(self.planned))})]
        write_text(self.out_dir / "summary.json", "[\n" + ",\n".join(p[1] for p in parts) + "\n]\n" if parts
                   else "[]\n")
        write_text(self.out_dir / "junit.xml", junit_xml([p[0] for p in parts], [p[2] for p in parts]))


    def _not_run(self, index: int, reason: str) -> tuple[RunRecord, str, str]:
        record = not_run(self.planned[index].name, reason, scenario_meta(self.planned[index]))
        return record, json_text(record.to_json()).rstrip("\n"), junit_case(record)


def load_record(folder: Path) -> tuple[RunRecord, str] | None:
    """A result written earlier (for --resume) and its metrics.json text, or None if there is none or it is
    unreadable."""
    try:
        text = (folder / "metrics.json").read_text()
        return RunRecord.from_json(json.loads(text)), text
    except (OSError, ValueError):
        return None


class Interrupted(Exception):
    """The suite was stopped by a signal: `records` are the runs kept (finished and written, in suite order),
    `stopped` the names of runs that were in progress or never started."""

    def __init__(self, records: list[RunRecord], stopped: list[str], signal_name: str, report: bool) -> None:
        super().__init__(f"interrupted by {signal_name}")
        self.records, self.stopped, self.signal_name, self.report = records, stopped, signal_name, report


STAGING = ".running"
"""The results folder's hidden folder for work in progress: each run's files are written into
`<out>/.running/<scenario>/` and the suite moves the folder into place when it takes the result (so a result
folder appears only for a run the suite reported finished, also on an interrupt); the workers' temporary
files (extracted FMUs) are in `<out>/.running/.tmp/`. Removed at the end."""


@dataclass(frozen=True)
class Staged:
    """What the suite gets for every run, from every executor: the record (no trace), the text of its
    metrics.json, written with the run's other files into the staging folder, and what the report shows of it
    (`report.suite.prepare`)."""

    record: RunRecord
    text: str
    prepared: Prepared | None = None


@dataclass(frozen=True)
class SuiteRun:
    """The suite's task (`executor.Task`), the same for every executor: execute a run, compare it with its
    baseline, write its files into `staging/<scenario>/` and make its part of the report; returns `Staged`.
    In worker processes all of it happens in the worker (the trace stays in its file, the suite's process only
    moves the folder: the workers, not the suite, pay for formatting, writing and the report's plots, in
    parallel); on Dask the cluster executes and the suite's process finishes (results come back to it).
    `scratch`: the workers' temporary files go to `staging/.tmp` (worker processes only)."""

    staging: Path
    baseline: Path | None = None
    scratch: bool = False

    def run(self, sc: Scenario, context: RunContext) -> RunResult:
        if self.scratch:
            from testbench.executor import use_scratch

            use_scratch(self.staging / ".tmp")
        return execute_safely(sc, context)

    def finish(self, sc: Scenario, result: RunResult) -> Staged:
        if self.baseline is not None and result.status != Status.ERROR:
            _check_baseline(result, sc, self.baseline, self.staging)
        text = write_result(result, self.staging)
        return Staged(record_of(result), text, prepare_report(result, self.staging))

    def failed(self, sc: Scenario, reason: str, context: RunContext) -> Staged:
        return self.finish(sc, failed(sc, reason, context))


def prepare_report(result: RunResult, out_dir: Path) -> Prepared | None:
    """What the report shows of a run whose files are in `out_dir/<scenario>/`, made from its trace in memory
    (`report.suite.prepare`; None without a trace, or when making it failed: the report then makes it from the
    files, and fails there if it must, while the run keeps its status)."""
    from testbench.report.suite import prepare

    if result.trace is None:
        return None
    try:
        trace = {name: result.trace[name] for name in result.trace.columns}
        return prepare(result, out_dir / result.scenario, trace)
    except Exception as exc:  # noqa: BLE001 - a fault of the report is the report's, not the run's
        logging.getLogger(__name__).warning("%s: its part of the report is made from its files (%s: %s)",
                                            result.scenario, type(exc).__name__, exc)
        return None


def record_of(result: RunRecord) -> RunRecord:
    """The record of a result without its trace and files (what the suite keeps of each run)."""
    return RunRecord(result.scenario, result.status, result.error, result.metrics, result.checks, result.meta)


def _check_baseline(result: RunResult, sc: Scenario, baseline: Path, out_dir: Path) -> None:
    from testbench.baseline import BaselineSettings, check_against

    check_against(result, baseline, BaselineSettings.from_scenario(sc.data.get("baseline")), sc.step, out_dir)


def _commit(staging: Path, out_dir: Path, name: str) -> None:
    """Move a run's folder from the staging folder into place (replacing an earlier result of that name)."""
    target = out_dir / name
    if target.exists():
        old = staging / f".old-{name}"
        os.replace(target, old)
        shutil.rmtree(old, ignore_errors=True)
    os.replace(staging / name, target)


def suite_context(executor: str) -> RunContext:
    """The run context of a suite's own process: it keeps idle plants only when the runs execute there
    (`inline`); its provenance is what the workers' results record."""
    return RunContext(kept_plants=KEPT_PLANTS if executor == "inline" else 0)


def run_suite(scenarios: Sequence[Scenario], out_dir: Path, *, jobs: int = 1, executor: str = "process",
              scheduler: str | None = None, timeout: float | None = None, resume: bool = False,
              baseline: Path | None = None, update_baseline: bool = False, log: TextIO = sys.stderr,
              history: Path | None = None, stop: Stop | None = None,
              workers: Workers | None = None, selected_from: int | None = None,
              context: RunContext | None = None) -> list[RunRecord]:
    """Run scenarios, writing each result as it finishes, then the suite files and the report; returns the
    records in suite order (the traces are in the result files).

    With `resume`, a scenario whose result in `out_dir` was made from the same inputs (`input_hash`) is kept,
    unless it ended as `error` (a crash or a time-out is run again).
    With `baseline`, each trace is compared with the accepted one there (regressions fail the scenario);
    `update_baseline` then makes the new results (except errors) the accepted ones.
    With `history` (an SQLite file), the run's provenance and metrics are appended to it. `workers`: the process
    executor's worker processes when the caller keeps them (`load_suite` validated with them), else new ones.
    `selected_from`: the number of runs `-k` / `--tag` selected `scenarios` from (the console says both).
    `context`: the run context of this process (the one `load_suite` noted the files read in; the inline
    executor's runs share it), else a fresh one for this suite.
    SIGINT / SIGTERM (testbench.interrupt) stop it: every finished run is kept, the suite files and the report
    are written for them (the runs not finished in them as `skipped`), and `Interrupted` is raised.
    """
    from testbench.executor import DEFAULT_TIMEOUT_S, iter_results
    from testbench.progress import progress_for

    if context is None:
        with suite_context(executor) as fresh:
            return run_suite(scenarios, out_dir, jobs=jobs, executor=executor, scheduler=scheduler, timeout=timeout,
                             resume=resume, baseline=baseline, update_baseline=update_baseline, log=log,
                             history=history, stop=stop, workers=workers, selected_from=selected_from,
                             context=fresh)
    stop = stop or Stop()
    progress = progress_for(log)
    files = SuiteFiles(out_dir, scenarios)
    prepared: dict[str, Prepared] = {}
    todo = []
    compare = baseline if baseline is not None and not update_baseline else None
    for i, sc in enumerate(scenarios):
        old = load_record(out_dir / sc.name) if resume else None
        if old is not None and old[0].status != Status.ERROR and \
                old[0].meta.get("input_hash") == input_hash(sc, context):
            files.add(i, *old)
            progress.kept(old[0])
        else:
            todo.append(i)
    where = {"inline": "in this process", "process": f"in {jobs} worker process{'es' if jobs > 1 else ''}",
             "dask": f"on Dask ({scheduler or f'local cluster, {jobs} workers'})"}[executor]
    progress.start(len(scenarios), len(scenarios) - len(todo), _running(len(todo), len(scenarios), selected_from,
                                                                          where, out_dir))
    staging = out_dir / STAGING
    shutil.rmtree(staging, ignore_errors=True)  # what a killed suite left
    task = SuiteRun(staging, compare, scratch=executor == "process")
    finished: set[int] = set()
    written = dispatched = time.monotonic()
    dirty = False
    try:
        with handle_signals(stop, log):
            for item in iter_results([scenarios[i] for i in todo], jobs=jobs, executor=executor,
                                     scheduler=scheduler, timeout=timeout or DEFAULT_TIMEOUT_S, stop=stop,
                                     heartbeat=1.0, task=task, workers=workers, context=context):
                if item is not None:
                    j, staged = item
                    i = todo[j]
                    _commit(staging, out_dir, staged.record.scenario)
                    if staged.prepared is not None:
                        prepared[staged.record.scenario] = staged.prepared
                    files.add(i, staged.record, staged.text)
                    finished.add(i)
                    progress.finished(staged.record)
                    dirty = True
                if dirty and time.monotonic() - written >= SUITE_FILES_EVERY_S:
                    files.write()
                    written, dirty = time.monotonic(), False
    finally:
        progress.close()
        shutil.rmtree(staging, ignore_errors=True)
    progress.say(f"ran {len(finished)} run{'s' if len(finished) != 1 else ''} in "
                 f"{time.monotonic() - dispatched:.2f} s")
    ordered = files.records()
    if baseline is not None and update_baseline and not stop.requested:
        from testbench.baseline import accept

        accept(out_dir, [r.scenario for r in ordered if r.status != Status.ERROR], baseline)
    files.write(interrupted_reason(stop.signal_name) if stop.requested else STILL_RUNNING)
    if history is not None:
        from testbench.history import append_run

        append_run(history, out_dir, ordered, interrupted=stop.requested, provenance=context.provenance)
    report = _write_report(out_dir, log, prepared)
    if stop.requested:
        raise Interrupted(ordered, [scenarios[i].name for i in todo if i not in finished], stop.signal_name,
                          report)
    return ordered


def _running(todo: int, runs: int, selected_from: int | None, where: str, out_dir: Path) -> str:
    """'running 3 of 20 scenario runs (3 selected by -k/--tag, 0 kept) in 1 worker process; results in DIR'."""
    notes = [f"{runs} selected by -k/--tag"] if selected_from not in (None, runs) else []
    notes += [f"{runs - todo} kept from the earlier run"] if todo < runs else []
    return (f"running {todo} of {selected_from or runs} scenario runs" + (f" ({', '.join(notes)})" if notes else "")
            + f" {where}; results in {out_dir}")


def _write_report(out_dir: Path, log: TextIO, prepared: Mapping[str, Prepared]) -> bool:
    """The report; a Ctrl-C while it is written (after an interrupt) leaves it out, the other files stay."""
    from testbench.report.suite import write_report

    try:
        write_report(out_dir, prepared)
    except KeyboardInterrupt:
        print("interrupted while writing the report: index.html not written", file=log)
        return False
    return True
