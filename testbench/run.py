"""One run: simulate a scenario's loop, score it (metrics, criteria), make its result and write its files.

`execute(scenario, context)` never raises for a failure during the run (the result says `error`); bad input
raises `InputError` naming the scenario file, key and line. `run_scenario` is the Python API of one run. The
loop is built by `testbench.loop`, what the result records of its inputs by `testbench.provenance`; what the run
shares with other runs is its `RunContext` (a fresh one unless the caller gives one).
"""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from testbench.atomic import write_json, write_text
from testbench.blocks import BlockContext, supplied_blocks
from testbench.columns import columns_json, counted, declared
from testbench.context import RunContext
from testbench.loop import build_loop, close, files_read, fmu_path
from testbench.metrics import Criterion, check_criteria, compute_metrics, parse_criteria
from testbench.provenance import inputs_digest, provenance
from testbench.reference.trackfile import track_csv
from testbench.results import RunResult, Status
from testbench.scenario import Scenario, load_scenario
from testbench.simulator import Loop, RunAborted, StopWhen, simulate
from testbench.trace import UNITS_FILE
from testbench.vehicle import Vehicle


def scenario_meta(sc: Scenario) -> dict[str, Any]:
    """What a result records of the scenario itself (also for a run that never ran: `results.not_run`)."""
    return {"description": sc.description, "tags": list(sc.tags), "group": sc.group,
            "plant": Path(sc.fmu).name if sc.fmu else "BARC", "reference": str(sc.reference.get("type")),
            "estimator": str(sc.estimator.get("type")), "controller": str(sc.controller.get("type")),
            "duration": sc.duration, "step": sc.step, "seed": sc.seed, "criteria": sc.criteria,
            "sweep": sc.sweep_point}


def meta(sc: Scenario, context: RunContext, blocks: BlockContext | None = None,
         files: Sequence[Path] | None = None) -> dict[str, Any]:
    """What metrics.json records about the scenario besides the outcome (`blocks`: the block context of the
    run's built loop; else `files`, default: the files `context` knows its blocks read)."""
    files = tuple(blocks.files) if blocks is not None else files_read(sc, context) if files is None else files
    return {**scenario_meta(sc), "input_hash": input_hash(sc, context, files),
            "provenance": provenance(sc, context.provenance, fmu_path(sc, context), files,
                                     blocks.settings if blocks is not None else None)}


def input_hash(sc: Scenario, context: RunContext | None = None, files: Sequence[Path] | None = None) -> str:
    """The digest of what a run's result depends on (`provenance.inputs_digest`): `files` are those its
    blocks read, default: those `context` noted for its loop, else found by building it."""
    context = context or RunContext(kept_plants=0)
    return inputs_digest(sc, fmu_path(sc, context), files_read(sc, context) if files is None else files)


def stop_condition(sc: Scenario) -> StopWhen | None:
    """The scenario's `stop_when` for the master (None: the run lasts its duration)."""
    if sc.stop_when is None:
        return None
    inf = float("inf")
    bounds = {k: (float(v.get("above", -inf)), float(v.get("below", inf))) for k, v in sc.stop_when.items()
              if k not in ("time_after", "hold")}
    return StopWhen(bounds, float(sc.stop_when.get("time_after", 0.0)), float(sc.stop_when.get("hold", 0.0)))


def execute(sc: Scenario, context: RunContext | None = None) -> RunResult:
    """Run a loaded scenario with what `context` shares (None: a fresh context, closed at the end). Never
    raises for a failure during the run: the result says `error`."""
    if context is None:
        with RunContext() as fresh:
            return execute(sc, fresh)
    loop, blocks = build_loop(sc, context)
    stop = stop_condition(sc)
    start = time.perf_counter()
    error, finished = None, False
    try:
        trace = simulate(loop, sc.steps, sc.step, np.random.default_rng([sc.seed, 0]), seed=sc.seed,
                         time_limit=sc.time_limit, stop=stop)
        finished = True
    except RunAborted as exc:
        trace, error = exc.trace, str(exc)
    finally:
        close(loop, context, reusable=finished)  # a plant that failed (or was interrupted) is never reused
    wall = time.perf_counter() - start
    stopped = None
    if stop is not None and error is None and len(trace) < sc.steps:
        stopped = {"time": float(trace.time[-1]), "condition": stop.describe()}
    metrics = run_metrics(trace, sc, loop, blocks.vehicle)
    metrics.update(wall_time_s=wall, realtime_factor=len(trace) * sc.step / wall if wall > 0 else float("nan"))
    if stop is not None:
        metrics["stop_time_s"] = stopped["time"] if stopped else float("nan")
    criteria = parse_criteria(sc.criteria)
    metrics.update(window_metrics(trace, sc, loop, criteria, blocks.vehicle))
    files = {}
    for block in (loop.reference, loop.estimator, loop.controller):  # the result files each block declares
        made = getattr(block, "files", None)
        if callable(made):
            files.update(made(trace))
    track = getattr(loop.reference, "track", None)
    if track is not None:  # a source on a track: the report draws it (a source may write its own track.csv)
        metrics["track_half_width"] = track.half_width
        if "track.csv" not in files:
            files["track.csv"] = track_csv(track)
    checks = check_criteria(metrics, criteria)
    return RunResult(sc.name, Status.of(error, checks), error, metrics, checks,
                     {**meta(sc, context, blocks), "stopped": stopped, "columns": columns_json(info_columns(loop))},
                     trace=trace, files=files)


def info_columns(loop: Loop) -> dict[str, Any]:
    """The info columns the loop's blocks declare (`testbench.columns`): controller, estimator, reference."""
    return declared((loop.controller, loop.estimator, loop.reference))


def run_metrics(trace: Any, sc: Scenario, loop: Loop, vehicle: Vehicle) -> dict[str, Any]:
    """The metrics of a trace (or part of one) and those its blocks report (`metrics(trace, evaluate_from)`),
    its bounds those of the run's `vehicle`."""
    metrics = compute_metrics(trace, evaluate_from=sc.evaluate_from, preview=int(loop.controller.preview),
                              step=sc.step, vehicle=vehicle, flags=counted(info_columns(loop)))
    for block in (loop.reference, loop.estimator, loop.controller):
        reported = getattr(block, "metrics", None)
        if callable(reported):
            metrics.update(reported(trace, sc.evaluate_from))
    return metrics


def window_metrics(trace: Any, sc: Scenario, loop: Loop, criteria: list[Criterion],
                   vehicle: Vehicle) -> dict[str, Any]:
    """The value of each windowed criterion's metric on its window's rows, under the criterion's key."""
    out: dict[str, Any] = {}
    modes = tuple(getattr(loop.reference, "modes", ()))
    for window in dict.fromkeys(c.window for c in criteria if c.window is not None):
        rows = window.rows(trace, modes)
        metrics = run_metrics(trace.select(rows), sc, loop, vehicle) if rows.any() else {}
        for c in criteria:
            if c.window == window:
                out[c.key] = metrics.get(c.metric, float("nan"))
    return out


def failed(sc: Scenario, reason: str, context: RunContext | None = None) -> RunResult:
    """The result of a run that could not be executed at all (its worker died, it could not be built, ...)."""
    context = context or RunContext(kept_plants=0)
    try:
        files = files_read(sc, context)
    except Exception:  # noqa: BLE001 - the loop cannot be built (the reason of this result)
        files = ()
    return RunResult(sc.name, Status.ERROR, reason, meta=meta(sc, context, files=files))


def execute_safely(sc: Scenario, context: RunContext | None = None) -> RunResult:
    """`execute`, with any exception (a block that fails while being built) turned into an `error` result."""
    if context is None:
        with RunContext() as fresh:
            return execute_safely(sc, fresh)
    try:
        return execute(sc, context)
    except Exception as exc:  # noqa: BLE001 - one run's failure must never stop the others
        return failed(sc, f"{type(exc).__name__}: {exc}", context)


def write_result(result: RunResult, out_dir: Path) -> str:
    """Write `<out>/<scenario>/trace.csv` with its units (`trace.units.json`), extra files and `metrics.json`,
    each atomically (metrics.json last: a folder with a metrics.json is a complete result); returns the text of
    metrics.json. Not flushed through a power cut (`atomic.write_text`): a run is cheap to repeat, and
    `--resume` repeats one whose metrics.json does not read back."""
    folder = out_dir / result.scenario
    folder.mkdir(parents=True, exist_ok=True)
    if result.trace is not None:
        result.trace.to_csv(folder / "trace.csv", durable=False)
        write_json(folder / UNITS_FILE, result.trace.units(), durable=False)
    for name, text in result.files.items():
        write_text(folder / name, text, durable=False)
    return write_json(folder / "metrics.json", result.to_json(), durable=False)


def run_scenario(source: str | Path | Mapping[str, Any], out_dir: str | Path | None = None,
                 context: RunContext | None = None) -> RunResult:
    """Python API: run one scenario (file or mapping, whose blocks may be Python objects: `supplied_blocks`);
    with `out_dir`, write its result files there. `context`: what it shares with other runs (caches, idle
    plants, provenance; default: a fresh one)."""
    if isinstance(source, Mapping):
        data, blocks = supplied_blocks(source)
        result = execute(dataclasses.replace(load_scenario(data), blocks=blocks), context)
    else:
        result = execute(load_scenario(source), context)
    if out_dir is not None:
        write_result(result, Path(out_dir))
    return result
