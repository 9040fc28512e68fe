"""A suite of runs: collect and validate scenario files, expand sweeps, dispatch the runs, write every result
as it finishes, resume a stopped suite, and write the suite files (summary.json, junit.xml, the report)."""
from __future__ import annotations

import datetime as _dt
import itertools
import json
import os
import shutil
import sys
from pathlib import Path
from typing import Sequence, TextIO

from testbench.atomic import write_json, write_text
from testbench.errors import InputError
from testbench.results import RunRecord, Status, junit_xml
from testbench.run import build_loop, close, input_hash, validate, write_result
from testbench.scenario import Scenario, expand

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


def _spec(sc: Scenario) -> str:
    """What building a scenario's loop depends on (to validate each distinct sweep variant once)."""
    return json.dumps([sc.reference, sc.estimator, sc.controller, str(sc.fmu), sc.parameters, sc.initial,
                       sc.mapping, str(sc.model)], sort_keys=True, default=str)


def load_suite(paths: Sequence[str | Path]) -> list[Scenario]:
    """Load and validate every scenario (sweeps expanded) before running any: bad input stops with exit 2."""
    scenarios = []
    explicit = {Path(p).resolve() for p in paths if Path(p).is_file()}
    for file in collect(paths):
        sc = validate(file)
        if sc.abstract and file.resolve() not in explicit:
            continue
        runs = expand(sc)
        built = {_spec(sc)}
        for run in runs:  # a sweep may set block settings or plant values: build each distinct variant once
            if _spec(run) not in built:
                built.add(_spec(run))
                close(build_loop(run)[0])
        scenarios.extend(runs)
    seen: dict[str, str] = {}
    for sc in scenarios:
        if sc.name in seen:
            raise sc.error(f"scenario name {sc.name!r} is also used by {seen[sc.name]}", "name")
        seen[sc.name] = sc.source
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
        raise InputError("already holds results (use --overwrite to replace them, or choose another --out)",
                         file=str(folder))
    for p in old:
        shutil.rmtree(p) if p.is_dir() else p.unlink()
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def write_suite_files(records: Sequence[RunRecord], out_dir: Path) -> None:
    write_json(out_dir / "summary.json", [r.to_json() for r in records])
    write_text(out_dir / "junit.xml", junit_xml(records))


def load_record(folder: Path) -> RunRecord | None:
    """A result written earlier (for --resume), or None if there is none or it is unreadable."""
    try:
        return RunRecord.from_json(json.loads((folder / "metrics.json").read_text()))
    except (OSError, ValueError):
        return None


def run_suite(scenarios: Sequence[Scenario], out_dir: Path, *, jobs: int = 1, executor: str = "process",
              scheduler: str | None = None, timeout: float | None = None, resume: bool = False,
              baseline: Path | None = None, update_baseline: bool = False, log: TextIO = sys.stderr
              ) -> list[RunRecord]:
    """Run scenarios, writing each result as it finishes, then the suite files and the report.

    With `resume`, a scenario whose result in `out_dir` was made from the same inputs (`input_hash`) is kept,
    unless it ended as `error` (a crash or a time-out is run again).
    With `baseline`, each trace is compared with the accepted one there (regressions fail the scenario);
    `update_baseline` then makes the new results (except errors) the accepted ones.
    """
    from testbench.baseline import BaselineSettings, accept, check_against
    from testbench.executor import DEFAULT_TIMEOUT_S, iter_results
    from testbench.report.suite import write_report

    results: dict[int, RunRecord] = {}
    todo = []
    for i, sc in enumerate(scenarios):
        old = load_record(out_dir / sc.name) if resume else None
        if old is not None and old.status != Status.ERROR and old.meta.get("input_hash") == input_hash(sc):
            results[i] = old
            print(f"[{sc.name}] kept ({old.status}, same inputs)", file=log)
        else:
            todo.append(i)
    done = len(results)
    where = {"inline": "in this process", "process": f"in {jobs} worker process{'es' if jobs > 1 else ''}",
             "dask": f"on Dask ({scheduler or f'local cluster, {jobs} workers'})"}[executor]
    print(f"running {len(todo)} of {len(scenarios)} scenario runs {where}; results in {out_dir}", file=log, flush=True)
    runs = iter_results([scenarios[i] for i in todo], jobs=jobs, executor=executor, scheduler=scheduler,
                        timeout=timeout or DEFAULT_TIMEOUT_S)
    for j, result in runs:
        i = todo[j]
        if baseline is not None and not update_baseline and result.status != Status.ERROR:
            sc = scenarios[i]
            check_against(result, baseline, BaselineSettings.from_scenario(sc.data.get("baseline")), sc.step, out_dir)
        write_result(result, out_dir)
        results[i] = result
        done += 1
        write_suite_files([results[k] for k in sorted(results)], out_dir)
        print(f"[{done}/{len(scenarios)}] {result.scenario}: {result.status} ({result.wall_time_s:.2f} s)"
              + (f": {result.error}" if result.error else ""), file=log, flush=True)
    ordered = [results[k] for k in sorted(results)]
    if baseline is not None and update_baseline:
        accept(out_dir, [r.scenario for r in ordered if r.status != Status.ERROR], baseline)
    write_suite_files(ordered, out_dir)
    write_report(out_dir)
    return ordered

