"""One run: build a scenario's plant and blocks, simulate, compute metrics, check criteria, write its files.

`execute(scenario)` never raises for a failure during the run (the result says `error`); bad input raises
`InputError` naming the scenario file, key and line. `run_scenario` is the Python API of one run.
"""
from __future__ import annotations

import functools
import hashlib
import json
import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from testbench.atomic import write_json, write_text
from testbench.blocks import BlockContext, resolve
from testbench.errors import InputError
from testbench.metrics import check_criteria, compute_metrics
from testbench.results import RunResult, Status
from testbench.scenario import Scenario, load_scenario
from testbench.simulator import Loop, RunAborted, simulate
from testbench.version import VERSION


def _block(sc: Scenario, kind: str, spec: Mapping[str, Any], context: BlockContext) -> Any:
    try:
        return resolve(kind, str(spec["type"]), where=f"{kind}.type")(spec, context)
    except InputError as exc:
        message = exc.message if exc.file in (None, sc.source) else f"{exc.file}: {exc.message}"
        raise sc.error(message, exc.key or kind) from None


def plant_mapping(sc: Scenario) -> dict[str, str]:
    """The scenario's plant mapping over the builtin FMU's own (for `plant: {fmu: BARC_HiFi}`)."""
    from testbench.plant.build import builtin_mapping, is_builtin

    base = builtin_mapping(sc.fmu) if sc.fmu is not None and is_builtin(sc.fmu) else {}
    return {**base, **sc.mapping}


def build_loop(sc: Scenario) -> tuple[Loop, BlockContext]:
    """The plant and blocks of a scenario; input errors name the scenario file, key and line."""
    from testbench.plant.build import FMUBuildError, plant_fmu
    from testbench.plant.fmuplant import FMUPlant

    context = BlockContext(step=sc.step, base_dir=Path(sc.source).parent if sc.source != "<mapping>" else Path.cwd(),
                           model_path=sc.model, seed=sc.seed, duration=sc.duration, folder_of=sc.folder_of)
    reference = _block(sc, "reference", sc.reference, context)
    estimator = _block(sc, "estimator", sc.estimator, context)
    controller = _block(sc, "controller", sc.controller, context)
    open_loop = sc.controller["type"] == "open-loop"
    channels = getattr(reference, "names", None)
    if channels is not None and (tuple(channels) == ("delta", "a")) != open_loop:
        want = "delta and a (the plant inputs)" if open_loop else "vx and omega (references)"
        raise sc.error(f"with controller {sc.controller['type']!r} the reference channels must be {want}",
                       "reference")
    key = "plant.fmu" if sc.fmu else "plant"
    try:
        plant = FMUPlant(plant_fmu(sc.fmu), mapping=plant_mapping(sc), parameters=sc.parameters,
                         initial=sc.initial)
    except (InputError, FMUBuildError) as exc:
        raise sc.error(str(exc), key) from None
    return Loop(plant=plant, reference=reference, estimator=estimator, controller=controller,
                noise_std=sc.noise_std, open_loop=open_loop), context


def close(loop: Loop) -> None:
    closer = getattr(loop.plant, "close", None)
    if closer is not None:
        closer()


def validate(source: str | Path | Mapping[str, Any] | Scenario) -> Scenario:
    """Load a scenario and build its blocks and plant without running it (raises InputError)."""
    sc = source if isinstance(source, Scenario) else load_scenario(source)
    loop, _ = build_loop(sc)
    close(loop)
    return sc


def meta(sc: Scenario) -> dict[str, Any]:
    """What metrics.json records about the scenario besides the outcome."""
    return {"description": sc.description, "tags": list(sc.tags), "group": sc.group,
            "plant": Path(sc.fmu).name if sc.fmu else "BARC", "reference": str(sc.reference.get("type")),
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
    from testbench.plant.build import plant_fmu
    from testbench.resources import shipped_model_path

    parts = {"scenario": sc.data, "name": sc.name, "version": VERSION,
             "fmu": _file_digest(plant_fmu(sc.fmu)), "model": _file_digest(sc.model or shipped_model_path())}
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
        close(loop)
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
    return RunResult(sc.name, Status.of(error, checks), error, metrics, checks, meta(sc), trace=trace, files=files)


def failed(sc: Scenario, reason: str) -> RunResult:
    """The result of a run that could not be executed at all (its worker died, it could not be built, ...)."""
    return RunResult(sc.name, Status.ERROR, reason, meta=meta(sc))


def execute_safely(sc: Scenario) -> RunResult:
    """`execute`, with any exception (a block that fails while being built) turned into an `error` result."""
    try:
        return execute(sc)
    except Exception as exc:  # noqa: BLE001 - one run's failure must never stop the others
        return failed(sc, f"{type(exc).__name__}: {exc}")


def _track_csv(track: Any) -> str:
    """Centre line and borders of a track, for the report's XY plot."""
    left, right = track.borders()
    x, y, _ = track.centerline(np.linspace(0.0, track.length, len(left)))
    rows = np.column_stack([x, y, left, right])
    return "X,Y,X_left,Y_left,X_right,Y_right\n" + "\n".join(",".join(f"{v:.5f}" for v in r) for r in rows) + "\n"


def write_result(result: RunResult, out_dir: Path) -> None:
    """Write `<out>/<scenario>/trace.csv`, extra files and `metrics.json`, each atomically (metrics.json last:
    a folder with a metrics.json is a complete result)."""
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
