"""Running scenarios: build the loop, simulate, compute metrics, check criteria, write the result files."""
from __future__ import annotations

import datetime as _dt
import functools
import hashlib
import itertools
import json
import os
import shutil
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from testbench.atomic import write_json, write_text
from testbench.blocks import BlockContext, resolve
from testbench.errors import InputError
from testbench.metrics import check_criteria, compute_metrics
from testbench.reference.signals import SignalReference
from testbench.scenario import Scenario, expand, load_scenario
from testbench.simulator import Loop, RunAborted, simulate
from testbench.trace import Trace

RESULT_FILES = ("summary.json", "junit.xml", "index.html")


@dataclass
class RunResult:
    """The outcome of one scenario: status, metrics, criteria checks and the trace (CONTRACTS.md)."""

    scenario: str
    status: str
    error: str | None = None
    metrics: dict[str, Any] = field(default_factory=dict)
    checks: list[dict[str, Any]] = field(default_factory=list)
    trace: Trace | None = field(default=None, repr=False)
    meta: dict[str, Any] = field(default_factory=dict)
    files: dict[str, str] = field(default_factory=dict, repr=False)
    """Extra result files by name (e.g. `track.csv`, the track geometry for the report)."""

    def to_json(self) -> dict[str, Any]:
        """The content of metrics.json."""
        return {"scenario": self.scenario, "status": self.status, "error": self.error, "metrics": self.metrics,
                "checks": self.checks, **self.meta}


def _block(sc: Scenario, kind: str, spec: Mapping[str, Any], context: BlockContext) -> Any:
    try:
        return resolve(kind, str(spec["type"]), where=f"{kind}.type")(spec, context)
    except InputError as exc:
        message = exc.message if exc.file in (None, sc.source) else f"{exc.file}: {exc.message}"
        raise sc.error(message, exc.key or kind) from None


def build_loop(sc: Scenario) -> tuple[Loop, BlockContext]:
    """The plant and blocks of a scenario; input errors name the scenario file, key and line."""
    from testbench.plant.fmu import FMUPlant, default_fmu_path, plant_fmu

    context = BlockContext(step=sc.step, base_dir=Path(sc.source).parent if sc.source != "<mapping>" else Path.cwd(),
                           model_path=sc.model, seed=sc.seed, duration=sc.duration, folder_of=sc.folder_of)
    reference = _block(sc, "reference", sc.reference, context)
    estimator = _block(sc, "estimator", sc.estimator, context)
    controller = _block(sc, "controller", sc.controller, context)
    open_loop = sc.controller["type"] == "open-loop"
    if isinstance(reference, SignalReference) and (reference.names == ("delta", "a")) != open_loop:
        want = "delta and a (the plant inputs)" if open_loop else "vx and omega (references)"
        raise sc.error(f"with controller {sc.controller['type']!r} the reference channels must be {want}",
                       "reference")
    fmu = plant_fmu(sc.fmu) if sc.fmu else default_fmu_path()
    try:
        plant = FMUPlant(fmu, mapping=sc.mapping, parameters=sc.parameters, initial=sc.initial)
    except InputError as exc:
        key = "plant.fmu" if sc.fmu else "plant"
        raise sc.error(str(exc), key) from None
    return Loop(plant=plant, reference=reference, estimator=estimator, controller=controller,
                noise_std=sc.noise_std, open_loop=open_loop), context


def validate(source: str | Path | Mapping[str, Any]) -> Scenario:
    """Load a scenario and build its blocks and plant without running it (raises InputError)."""
    sc = load_scenario(source)
    loop, _ = build_loop(sc)
    _close(loop)
    return sc


def _close(loop: Loop) -> None:
    close = getattr(loop.plant, "close", None)
    if close is not None:
        close()


def meta(sc: Scenario) -> dict[str, Any]:
    return {"description": sc.description, "tags": list(sc.tags), "group": sc.group,
            "plant": (sc.fmu.name if sc.fmu else "BARC.fmu"), "reference": str(sc.reference.get("type")),
            "estimator": str(sc.estimator.get("type")), "controller": str(sc.controller.get("type")),
            "duration": sc.duration, "step": sc.step, "seed": sc.seed, "criteria": sc.criteria,
            "sweep": sc.sweep_point, "input_hash": input_hash(sc)}


def _file_digest(path: Path | None) -> str | None:
    if path is None or not path.is_file():
        return None
    stat = path.stat()
    return _digest_of(path.resolve(), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=64)
def _digest_of(path: Path, mtime_ns: int, size: int) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def input_hash(sc: Scenario) -> str:
    """What a run's result depends on: the merged scenario data, the plant FMU and the model file."""
    from testbench import __version__
    from testbench.plant.fmu import default_fmu_path
    from testbench.model.tsmodel import default_model_path

    parts = {"scenario": sc.data, "name": sc.name, "version": __version__,
             "fmu": _file_digest(sc.fmu or default_fmu_path()), "model": _file_digest(sc.model or default_model_path())}
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()


def execute(sc: Scenario) -> RunResult:
    """Run a loaded scenario. Never raises for a failure during the run: the result says `error`."""
    loop, _ = build_loop(sc)
    start = time.perf_counter()
    error = None
    try:
        trace = simulate(loop, sc.steps, sc.step, np.random.default_rng([sc.seed, 0]), seed=sc.seed,
                         time_limit=sc.time_limit)
    except RunAborted as exc:
        trace, error = exc.trace, str(exc)
    finally:
        _close(loop)
    wall = time.perf_counter() - start
    metrics = compute_metrics(trace, evaluate_from=sc.evaluate_from, wall_time_s=wall, step=sc.step)
    files = {}
    block_metrics = getattr(loop.reference, "metrics", None)
    if callable(block_metrics):
        metrics.update(block_metrics(trace, sc.evaluate_from))
    track = getattr(loop.reference, "track", None)
    if track is not None:
        metrics["track_half_width"] = track.half_width
        files["track.csv"] = _track_csv(track)
    checks = check_criteria(metrics, sc.criteria)
    status = "error" if error else ("passed" if all(c["passed"] for c in checks) else "failed")
    return RunResult(sc.name, status, error, metrics, checks, trace, meta(sc), files)


def _track_csv(track: Any) -> str:
    """Centre line and borders of a track, for the report's XY plot."""
    left, right = track.borders()
    x, y, _ = track.centerline(np.linspace(0.0, track.length, len(left)))
    rows = np.column_stack([x, y, left, right])
    return "X,Y,X_left,Y_left,X_right,Y_right\n" + "\n".join(",".join(f"{v:.5f}" for v in r) for r in rows) + "\n"


def write_result(result: RunResult, out_dir: Path) -> None:
    """Write `<out>/<scenario>/trace.csv` and `metrics.json`, each atomically."""
    folder = out_dir / result.scenario
    folder.mkdir(parents=True, exist_ok=True)
    if result.trace is not None:
        result.trace.to_csv(folder / "trace.csv")
    for name, text in result.files.items():
        write_text(folder / name, text)
    write_json(folder / "metrics.json", result.to_json())


def run_scenario(source: str | Path | Mapping[str, Any], out_dir: str | Path | None = None) -> RunResult:
    """Python API: run one scenario (file or mapping); with `out_dir`, write its result files there."""
    result = execute(load_scenario(source))
    if out_dir is not None:
        write_result(result, Path(out_dir))
    return result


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
                _close(build_loop(run)[0])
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


def write_junit(results: Iterable[RunResult], path: Path) -> None:
    """JUnit XML: one testcase per scenario; failed checks are failures, run errors are errors."""
    results = list(results)
    suite = ET.Element("testsuite", name="testbench", tests=str(len(results)),
                       failures=str(sum(r.status == "failed" for r in results)),
                       errors=str(sum(r.status == "error" for r in results)),
                       time=f"{sum(r.metrics.get('wall_time_s', 0.0) or 0.0 for r in results):.3f}")
    for r in results:
        case = ET.SubElement(suite, "testcase", classname="testbench.scenario", name=r.scenario,
                             time=f"{r.metrics.get('wall_time_s', 0.0) or 0.0:.3f}")
        failed = [c for c in r.checks if not c["passed"]]
        if r.status == "error":
            ET.SubElement(case, "error", message=r.error or "error").text = r.error
        elif failed:
            text = "; ".join(f"{c['metric']} = {c['value']} (limit {c['op']} {c['limit']})" for c in failed)
            ET.SubElement(case, "failure", message=text).text = text
    write_text(path, ET.tostring(suite, encoding="unicode", xml_declaration=True) + "\n")


def write_suite_files(results: Sequence[RunResult], out_dir: Path) -> None:
    write_json(out_dir / "summary.json", [r.to_json() for r in results])
    write_junit(results, out_dir / "junit.xml")


def load_result(folder: Path) -> RunResult | None:
    """A result written earlier (for --resume), or None if there is none or it is unreadable."""
    try:
        data = json.loads((folder / "metrics.json").read_text())
        extra = {k: v for k, v in data.items() if k not in ("scenario", "status", "error", "metrics", "checks")}
        return RunResult(data["scenario"], data["status"], data["error"], data["metrics"], data["checks"], meta=extra)
    except (OSError, ValueError, KeyError, TypeError):
        return None


def run_suite(scenarios: Sequence[Scenario], out_dir: Path, *, jobs: int = 1, executor: str = "process",
              scheduler: str | None = None, timeout: float | None = None, resume: bool = False,
              baseline: Path | None = None, update_baseline: bool = False, log=sys.stderr) -> list[RunResult]:
    """Run scenarios, writing each result as it finishes, then the suite files and the report.

    With `resume`, a scenario whose result in `out_dir` was made from the same inputs (`input_hash`) is kept,
    unless it ended as `error` (a crash or a time-out is run again).
    With `baseline`, each trace is compared with the accepted one there (regressions fail the scenario);
    `update_baseline` then makes the new results (except errors) the accepted ones.
    """
    from testbench.baseline import BaselineSettings, accept, check_against
    from testbench.executor import DEFAULT_TIMEOUT_S, iter_results
    from testbench.report.suite import write_report

    results: dict[int, RunResult] = {}
    todo = []
    for i, sc in enumerate(scenarios):
        old = load_result(out_dir / sc.name) if resume else None
        if old is not None and old.status != "error" and old.meta.get("input_hash") == input_hash(sc):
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
        if baseline is not None and not update_baseline and result.status != "error":
            sc = scenarios[i]
            check_against(result, baseline, BaselineSettings.from_scenario(sc.data.get("baseline")), sc.step, out_dir)
        write_result(result, out_dir)
        results[i] = result
        done += 1
        write_suite_files([results[k] for k in sorted(results)], out_dir)
        wall = result.metrics.get("wall_time_s", float("nan"))
        print(f"[{done}/{len(scenarios)}] {result.scenario}: {result.status} ({wall:.2f} s)"
              + (f": {result.error}" if result.error else ""), file=log, flush=True)
    ordered = [results[k] for k in sorted(results)]
    if baseline is not None and update_baseline:
        accept(out_dir, [r.scenario for r in ordered if r.status != "error"], baseline)
    write_suite_files(ordered, out_dir)
    write_report(out_dir)
    return ordered
