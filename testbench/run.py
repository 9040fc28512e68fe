"""One run: build a scenario's plant and blocks, simulate, compute metrics, check criteria, write its files.

`execute(scenario)` never raises for a failure during the run (the result says `error`); bad input raises
`InputError` naming the scenario file, key and line. `run_scenario` is the Python API of one run.
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import platform
import subprocess
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from testbench import reuse
from testbench.atomic import write_json, write_text
from testbench.blocks import BlockContext, resolve, supplied_blocks
from testbench.errors import InputError, suggestion
from testbench.metrics import KNOWN_METRICS, Criterion, check_criteria, compute_metrics, parse_criteria
from testbench.results import RunResult, Status
from testbench.scenario import Scenario, load_scenario
from testbench.simulator import Loop, RunAborted, StopWhen, simulate
from testbench.trace import UNITS_FILE
from testbench.version import VERSION


def _block(sc: Scenario, kind: str, spec: Mapping[str, Any], context: BlockContext) -> Any:
    try:
        factory = sc.blocks.get(kind) or resolve(kind, str(spec["type"]), where=f"{kind}.type")
        return factory(spec, context)
    except InputError as exc:
        message = exc.message if exc.file in (None, sc.source) else f"{exc.file}: {exc.message}"
        raise sc.error(message, exc.key or kind) from None


def fmu_path(sc: Scenario) -> Path:
    """The scenario's plant FMU file (resolved once per `reuse` scope: a builtin name hashes its sources)."""
    from testbench.plant.build import plant_fmu

    scope = reuse.current()
    return plant_fmu(sc.fmu) if scope is None else scope.cached(("fmu", sc.fmu), lambda: plant_fmu(sc.fmu))


def plant_mapping(sc: Scenario) -> dict[str, str]:
    """The scenario's plant mapping over the builtin FMU's own (for `plant: {fmu: BARC_HiFi}`)."""
    from testbench.plant.build import builtin_mapping, is_builtin

    base = builtin_mapping(sc.fmu) if sc.fmu is not None and is_builtin(sc.fmu) else {}
    return {**base, **sc.mapping}


def build_spec(sc: Scenario) -> str:
    """What building a scenario's loop depends on (runs with the same spec build the same blocks and plant)."""
    return json.dumps([sc.reference, sc.estimator, sc.controller, str(sc.fmu), sc.parameters, sc.initial,
                       sc.mapping, str(sc.model), sc.step, sc.duration, sc.interface, sc.solver,
                       str(sc.parameter_file), str(sc.parameter_mapping)], sort_keys=True, default=str)


_FILES_READ: dict[str, tuple[Path, ...]] = {}
"""The files the blocks read, by build spec (filled by `build_loop`): `input_hash` needs them before a run."""


def plant_parameters(sc: Scenario) -> dict[str, float]:
    """The plant's parameter values: an .ssp's own set, then an .ssv named by `plant.parameters` (through its
    .ssm), then the values written in the scenario."""
    from testbench.plant.ssp import read_parameter_set, read_ssp

    values: dict[str, float] = {}
    try:
        if sc.fmu is not None and sc.fmu.lower().endswith(".ssp"):
            values.update(read_ssp(sc.fmu).parameters)
        if sc.parameter_file is not None:
            values.update(read_parameter_set(sc.parameter_file, sc.parameter_mapping))
    except InputError as exc:
        raise sc.error(str(exc), "plant.parameters" if sc.parameter_file else "plant.fmu") from None
    return {**values, **sc.parameters}


def plant_files(sc: Scenario) -> list[Path]:
    """The files the plant's parameters come from (an .ssp, an .ssv and its .ssm): part of the input hash."""
    ssp = [Path(sc.fmu)] if sc.fmu is not None and sc.fmu.lower().endswith(".ssp") else []
    return ssp + [p for p in (sc.parameter_file, sc.parameter_mapping) if p is not None]


def build_plant(sc: Scenario) -> Any:
    """The scenario's plant FMU, opened; in a `reuse` scope an idle plant of the same configuration, reset
    (input errors name the scenario file, key and line)."""
    from testbench.blocks import settings_from
    from testbench.plant.build import FMUBuildError
    from testbench.plant.fmuplant import FMUPlant
    from testbench.plant.solver import SolverSettings

    key = "plant.fmu" if sc.fmu else "plant"
    solver = None
    if sc.solver is not None:
        if sc.interface != "model-exchange":
            raise sc.error("plant.solver applies to model exchange: set plant.interface: model-exchange",
                           "plant.solver")
        try:
            solver = settings_from(SolverSettings, sc.solver, "plant.solver")
        except InputError as exc:
            raise sc.error(exc.message, exc.key or "plant.solver") from None
    parameters = plant_parameters(sc)
    try:
        fmu = fmu_path(sc)
    except (InputError, FMUBuildError) as exc:
        raise _plant_error(sc, None, exc, key) from None
    mapping = plant_mapping(sc)
    check_plant_values(sc, fmu, mapping)

    def new() -> FMUPlant:
        return FMUPlant(fmu, mapping=mapping, parameters=parameters, initial=sc.initial, interface=sc.interface,
                        solver=solver)

    scope = reuse.current()
    try:
        return new() if scope is None else scope.plant(reuse.plant_key(sc, fmu, mapping, parameters), sc.initial,
                                                       new)
    except (InputError, FMUBuildError) as exc:
        raise _plant_error(sc, fmu, exc, key) from None


def plant_name(sc: Scenario) -> str:
    """The plant FMU as the scenario names it (a builtin's name, or the path as written): messages name it so,
    never by the per-user cache folder a builtin or a source folder is built into."""
    from testbench.plant.build import DEFAULT_PLANT

    plant = sc.data.get("plant")
    written = plant.get("fmu") if isinstance(plant, Mapping) else None
    return str(written) if written is not None else sc.fmu or DEFAULT_PLANT


def _plant_error(sc: Scenario, fmu: Path | None, exc: Exception, key: str) -> InputError:
    """A plant error located in the scenario: at the key it names (`plant.parameters.m`), the FMU named as
    the scenario names it (`plant_name`) where the error gives the FMU file."""
    if isinstance(exc, InputError):
        where = f"plant.{exc.key}" if exc.key else key  # located at the plant key it names, else plant.fmu
        if fmu is not None and exc.file is not None and Path(exc.file) == fmu:
            return sc.error(f"{plant_name(sc)}: {exc.message}", where)
        return sc.error(str(InputError(exc.message, file=exc.file)), where)
    return sc.error(str(exc), key)


def build_loop(sc: Scenario) -> tuple[Loop, BlockContext]:
    """The plant and blocks of a scenario; input errors name the scenario file, key and line. The context
    holds the files the blocks read and, in `settings`, every block's effective settings."""
    context = BlockContext(step=sc.step, base_dir=Path(sc.source).parent if sc.source != "<mapping>" else Path.cwd(),
                           model_path=sc.model, seed=sc.seed, duration=sc.duration, folder_of=sc.folder_of)
    reference = _block(sc, "reference", sc.reference, context)
    estimator = _block(sc, "estimator", sc.estimator, context)
    controller = _block(sc, "controller", sc.controller, context)
    check_criteria_names(sc, (reference, estimator, controller))
    if getattr(estimator, "min_speed", None) is not None:  # a model with an envelope: kinematic below it
        from testbench.estimator.kinematic import LowSpeedEstimate

        estimator = LowSpeedEstimate(estimator)
    if getattr(controller, "min_speed", None) is not None:  # the PI law below the model's envelope
        from testbench.controller.handover import LowSpeedHandover

        controller = LowSpeedHandover(controller, sc.step)
    open_loop = sc.controller["type"] == "open-loop"
    channels = getattr(reference, "names", None)
    if channels is not None and (tuple(channels) == ("delta", "a")) != open_loop:
        want = "delta and a (the plant inputs)" if open_loop else "vx and omega (references)"
        raise sc.error(f"with controller {sc.controller['type']!r} the reference channels must be {want}",
                       "reference")
    initial = getattr(reference, "initial", None)  # a replay starts the plant where its recording starts
    plant = build_plant(dataclasses.replace(sc, initial={**initial, **sc.initial}) if initial else sc)
    for path in plant_files(sc):
        context.read_file(path)
    _FILES_READ[build_spec(sc)] = tuple(context.files)
    context.settings = {kind: effective_settings(block, spec) for kind, block, spec in
                        (("estimator", estimator, sc.estimator), ("controller", controller, sc.controller),
                         ("reference", reference, sc.reference))}
    return Loop(plant=plant, reference=reference, estimator=estimator, controller=controller,
                noise_std=sc.noise_std, open_loop=open_loop), context


def effective_settings(block: Any, spec: Mapping[str, Any]) -> dict[str, Any]:
    """A block's settings after defaults: its `settings` dataclass when it keeps one, else the scenario's keys."""
    settings = getattr(block, "settings", None)
    values = dataclasses.asdict(settings) if dataclasses.is_dataclass(settings) and not isinstance(settings, type) \
        else {k: v for k, v in spec.items() if k != "type"}
    return {"type": str(spec.get("type")), **json.loads(json.dumps(values, default=_plain))}


def _plain(value: Any) -> Any:
    """JSON for what settings hold besides plain data (arrays, paths, enums)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return str(value)


def _model_description(fmu: Path) -> Any:
    """An FMU's model description (read once per `reuse` scope)."""
    import fmpy

    scope = reuse.current()
    def read() -> Any:
        return fmpy.read_model_description(str(fmu))

    return read() if scope is None else scope.cached(("model description", str(fmu)), read)


def check_plant_values(sc: Scenario, fmu: Path, mapping: Mapping[str, str]) -> None:
    """`plant.parameters` and `plant.initial` inside the ranges the FMU declares (an input error at the key)."""
    from testbench.plant.info import unknown_parameter
    from testbench.plant.ranges import range_problems

    try:
        md = _model_description(fmu)
    except Exception:  # noqa: BLE001 - not a readable FMU: FMUPlant reports it with its reason
        return
    variables = {v.name: v for v in md.modelVariables}
    for key in sc.parameters:
        if mapping.get(key, key) not in variables:
            via = f" (plant.mapping maps {key!r} to it)" if mapping.get(key, key) != key else ""
            raise sc.error(unknown_parameter(md, mapping.get(key, key), plant_name(sc), via),
                           ("plant", "parameters", key))
    initial = {f"{k}0": v for k, v in sc.initial.items()}
    for section, values in (("parameters", sc.parameters), ("initial", initial)):
        for key, message in range_problems(md, values, {k: mapping.get(k, k) for k in values}):
            raise sc.error(message, ("plant", section, key.removesuffix("0") if section == "initial" else key))


def check_criteria_names(sc: Scenario, blocks: tuple[Any, ...]) -> None:
    """Every criterion names a metric the bench computes or a block declares (`metric_names`), and every window
    mode one of the reference source's `modes`. A name nobody declares is accepted only when a block reports
    metrics without declaring them (`metrics` but no `metric_names`): it is then checked after the run, where a
    missing metric fails its check."""
    declared = set(KNOWN_METRICS).union(*(getattr(b, "metric_names", ()) for b in blocks))
    undeclared = any(callable(getattr(b, "metrics", None)) and getattr(b, "metric_names", None) is None
                     for b in blocks)
    modes = tuple(getattr(blocks[0], "modes", ()))
    for metric, spec in sc.criteria.items():
        if metric not in declared and not undeclared:
            raise sc.error(f"unknown metric {metric!r}{suggestion(metric, declared, KNOWN_METRICS)}",
                           ("criteria", metric))
        for i, item in enumerate(spec if isinstance(spec, list) else [spec]):
            mode = item.get("mode")
            if mode is not None and mode not in modes:
                path = ("criteria", metric) + ((i,) if isinstance(spec, list) else ()) + ("mode",)
                known = f"; its modes: {', '.join(modes)}" if modes else " (it has none)"
                raise sc.error(f"unknown mode {mode!r} of the reference {sc.reference.get('type')!r}{known}", path)


def close(loop: Loop, reusable: bool = False) -> None:
    """Release what the plant and blocks hold (FMU instances, their extracted files); in a `reuse` scope the
    plant is kept for the next run of its configuration when `reusable` (its run ended without an error)."""
    scope = reuse.current()
    if scope is not None:
        scope.release(loop.plant, reusable)
    for part in (loop.estimator, loop.controller, loop.reference) if scope is not None else (
            loop.plant, loop.estimator, loop.controller, loop.reference):
        closer = getattr(part, "close", None)
        if closer is not None:
            closer()


def validate(source: str | Path | Mapping[str, Any] | Scenario) -> Scenario:
    """Load a scenario and build its blocks and plant without running it (raises InputError)."""
    sc = source if isinstance(source, Scenario) else load_scenario(source)
    loop, _ = build_loop(sc)
    close(loop)
    return sc


def scenario_meta(sc: Scenario) -> dict[str, Any]:
    """What a result records of the scenario itself (also for a run that never ran: `results.not_run`)."""
    return {"description": sc.description, "tags": list(sc.tags), "group": sc.group,
            "plant": Path(sc.fmu).name if sc.fmu else "BARC", "reference": str(sc.reference.get("type")),
            "estimator": str(sc.estimator.get("type")), "controller": str(sc.controller.get("type")),
            "duration": sc.duration, "step": sc.step, "seed": sc.seed, "criteria": sc.criteria,
            "sweep": sc.sweep_point}


def meta(sc: Scenario, context: BlockContext | None = None, files: Sequence[Path] | None = None) -> dict[str, Any]:
    """What metrics.json records about the scenario besides the outcome (`context`: of the run's built loop)."""
    files = tuple(context.files) if context is not None else files_read(sc) if files is None else files
    return {**scenario_meta(sc), "input_hash": input_hash(sc, files),
            "provenance": provenance(sc, files, context.settings if context is not None else None)}


def _file_digest(path: Path | None) -> str | None:
    if path is None or not path.is_file():
        return None
    stat = path.stat()
    return _digest_of(path.resolve(), (stat.st_mtime_ns, stat.st_ctime_ns, stat.st_size, stat.st_ino, stat.st_dev))


@functools.lru_cache(maxsize=256)
def _digest_of(path: Path, identity: tuple[int, ...]) -> str:
    """sha256 of a file, again when its identity (mtime, ctime, size, inode, device) changed: a rewrite with the
    same size and modification time still changes the ctime, which tools that keep mtimes cannot set back."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def files_read(sc: Scenario) -> tuple[Path, ...]:
    """The files a scenario's blocks read (its loop is built once per build spec to find them)."""
    spec = build_spec(sc)
    if spec not in _FILES_READ:
        close(build_loop(sc)[0])
    return _FILES_READ[spec]


def note_files_read(sc: Scenario, files: Sequence[Path]) -> None:
    """Record the files a scenario's blocks read, found by building its loop in another process."""
    _FILES_READ[build_spec(sc)] = tuple(files)


def input_hash(sc: Scenario, files: Sequence[Path] | None = None) -> str:
    """What a run's result depends on: the merged scenario data, the package version, the plant FMU and every
    file its blocks read (`files`, default: found by building its loop), by content."""
    read = files_read(sc) if files is None else files
    parts = {"scenario": sc.data, "name": sc.name, "version": VERSION, "fmu": _file_digest(fmu_path(sc)),
             "files": sorted((p.name, _file_digest(p)) for p in read)}
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()


_PROVENANCE: dict[str, Any] = {}


def process_provenance() -> dict[str, Any]:
    """Where this process's results come from: the testbench version, the git commit of the checkout the
    package runs from (and whether it has uncommitted changes; null when it is not a git checkout), Python
    and platform (found once per process; a worker gets its suite's through `set_process_provenance`)."""
    if not _PROVENANCE:
        commit, dirty = _checkout()
        _PROVENANCE.update({"testbench_version": VERSION, "git_commit": commit, "git_dirty": dirty,
                            "python": platform.python_version(), "platform": platform.platform()})
    return dict(_PROVENANCE)


def set_process_provenance(provenance: Mapping[str, Any] | None) -> None:
    """Take the provenance of the process that started this one (a worker runs the same checkout); None:
    forget it (found again on the next call)."""
    _PROVENANCE.clear()
    _PROVENANCE.update(provenance or {})


def _checkout() -> tuple[str | None, bool | None]:
    """(commit, dirty) of the git work tree whose top folder holds this package, or (None, None)."""
    root = Path(__file__).resolve().parents[1]

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=20)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return done.stdout if done.returncode == 0 else None

    top = git("rev-parse", "--show-toplevel", "HEAD")
    if top is None or len(top.split()) != 2 or Path(top.split()[0]).resolve() != root:
        return None, None
    status = git("status", "--porcelain")
    return top.split()[1], None if status is None else bool(status.strip())


@functools.lru_cache(maxsize=16)
def _fmu_identity(path: Path, digest: str) -> dict[str, Any]:
    import fmpy

    md = fmpy.read_model_description(str(path), validate=False)
    kinds = [k for k in (md.coSimulation, md.modelExchange) if k is not None]
    return {"file": path.name, "sha256": digest, "model_identifier": kinds[0].modelIdentifier if kinds else None,
            "fmi_version": md.fmiVersion}


def provenance(sc: Scenario, files: Sequence[Path], settings: Mapping[str, Any] | None) -> dict[str, Any]:
    """The `provenance` of a run's metrics.json (docs/results.md): the process's, the seed, the FMU's and the
    model's identity, every file the blocks read and the blocks' effective settings (null when the run could
    not build them)."""
    from testbench.resources import shipped_model_path

    path = fmu_path(sc)
    digest = _file_digest(path)
    fmu = _fmu_identity(path.resolve(), digest) if digest else {"file": path.name, "sha256": None,
                                                              "model_identifier": None, "fmi_version": None}
    model_path = (sc.model or shipped_model_path()).resolve()
    model = {"file": model_path.name, "sha256": _file_digest(model_path)} if model_path in files else None
    return {**process_provenance(), "seed": sc.seed, "fmu": fmu, "model": model,
            "files": [{"file": p.name, "sha256": _file_digest(p)} for p in files],
            "settings": dict(settings) if settings is not None else None}


def stop_condition(sc: Scenario) -> StopWhen | None:
    """The scenario's `stop_when` for the master (None: the run lasts its duration)."""
    if sc.stop_when is None:
        return None
    inf = float("inf")
    bounds = {k: (float(v.get("above", -inf)), float(v.get("below", inf))) for k, v in sc.stop_when.items()
              if k not in ("time_after", "hold")}
    return StopWhen(bounds, float(sc.stop_when.get("time_after", 0.0)), float(sc.stop_when.get("hold", 0.0)))


def execute(sc: Scenario) -> RunResult:
    """Run a loaded scenario. Never raises for a failure during the run: the result says `error`."""
    loop, context = build_loop(sc)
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
        close(loop, reusable=finished)  # a plant that failed (or was interrupted) is never reused
    wall = time.perf_counter() - start
    stopped = None
    if stop is not None and error is None and len(trace) < sc.steps:
        stopped = {"time": float(trace.time[-1]), "condition": stop.describe()}
    metrics = run_metrics(trace, sc, loop)
    metrics.update(wall_time_s=wall, realtime_factor=len(trace) * sc.step / wall if wall > 0 else float("nan"))
    if stop is not None:
        metrics["stop_time_s"] = stopped["time"] if stopped else float("nan")
    criteria = parse_criteria(sc.criteria)
    metrics.update(window_metrics(trace, sc, loop, criteria))
    files = {}
    block_files = getattr(loop.reference, "files", None)
    if callable(block_files):
        files.update(block_files(trace))
    track = getattr(loop.reference, "track", None)
    if track is not None:
        metrics["track_half_width"] = track.half_width
        files["track.csv"] = _track_csv(track, getattr(loop.reference, "path", None))
    checks = check_criteria(metrics, criteria)
    return RunResult(sc.name, Status.of(error, checks), error, metrics, checks,
                     {**meta(sc, context), "stopped": stopped}, trace=trace, files=files)


def run_metrics(trace: Any, sc: Scenario, loop: Loop) -> dict[str, Any]:
    """The metrics of a trace (or part of one) and those its blocks report (`metrics(trace, evaluate_from)`)."""
    metrics = compute_metrics(trace, evaluate_from=sc.evaluate_from, preview=int(loop.controller.preview))
    for block in (loop.reference, loop.estimator, loop.controller):
        reported = getattr(block, "metrics", None)
        if callable(reported):
            metrics.update(reported(trace, sc.evaluate_from))
    return metrics


def window_metrics(trace: Any, sc: Scenario, loop: Loop, criteria: list[Criterion]) -> dict[str, Any]:
    """The value of each windowed criterion's metric on its window's rows, under the criterion's key."""
    out: dict[str, Any] = {}
    modes = tuple(getattr(loop.reference, "modes", ()))
    for window in dict.fromkeys(c.window for c in criteria if c.window is not None):
        rows = window.rows(trace, modes)
        metrics = run_metrics(trace.select(rows), sc, loop) if rows.any() else {}
        for c in criteria:
            if c.window == window:
                out[c.key] = metrics.get(c.metric, float("nan"))
    return out


def failed(sc: Scenario, reason: str) -> RunResult:
    """The result of a run that could not be executed at all (its worker died, it could not be built, ...)."""
    try:
        files = files_read(sc)
    except Exception:  # noqa: BLE001 - the loop cannot be built (the reason of this result)
        files = ()
    return RunResult(sc.name, Status.ERROR, reason, meta=meta(sc, files=files))


def execute_safely(sc: Scenario) -> RunResult:
    """`execute`, with any exception (a block that fails while being built) turned into an `error` result."""
    try:
        return execute(sc)
    except Exception as exc:  # noqa: BLE001 - one run's failure must never stop the others
        return failed(sc, f"{type(exc).__name__}: {exc}")


def _track_csv(track: Any, path: Any = None) -> str:
    """Centre line and borders of a track, and the racing line when the planner follows one (a path with
    `points()`), for the report's XY plot; with varying widths also the progress s and the widths there."""
    left, right = track.borders()
    s = np.linspace(0.0, track.length, len(left))
    x, y, _ = track.centerline(s)
    columns, header = [x, y, left, right], "X,Y,X_left,Y_left,X_right,Y_right"
    if track.widths is not None:  # widths that vary: the lateral error plot's bounds along the progress
        columns += [s[:, None], *(w[:, None] for w in track.widths_at(s))]
        header += ",s,width_left,width_right"
    if hasattr(path, "points"):
        at = np.linspace(0.0, path.length, len(left))
        columns += [np.interp(at, path.sigma, p)[:, None] for p in path.points()]
        header += ",X_line,Y_line"
    rows = np.column_stack(columns)
    return header + "\n" + "\n".join(",".join(f"{v:.5f}" for v in r) for r in rows) + "\n"


def write_result(result: RunResult, out_dir: Path) -> str:
    """Write `<out>/<scenario>/trace.csv` with its units (`trace.units.json`), extra files and `metrics.json`,
    each atomically (metrics.json last: a folder with a metrics.json is a complete result); returns the text of
    metrics.json. Not flushed through a power cut (`atomic.write_text`): a run is cheap to repeat, and `--resume` repeats one whose metrics.json
    does not read back."""
    folder = out_dir / result.scenario
    folder.mkdir(parents=True, exist_ok=True)
    if result.trace is not None:
        result.trace.to_csv(folder / "trace.csv", durable=False)
        write_json(folder / UNITS_FILE, result.trace.units(), durable=False)
    for name, text in result.files.items():
        write_text(folder / name, text, durable=False)
    return write_json(folder / "metrics.json", result.to_json(), durable=False)


def run_scenario(source: str | Path | Mapping[str, Any], out_dir: str | Path | None = None) -> RunResult:
    """Python API: run one scenario (file or mapping, whose blocks may be Python objects: `supplied_blocks`);
    with `out_dir`, write its result files there."""
    if isinstance(source, Mapping):
        data, blocks = supplied_blocks(source)
        result = execute(dataclasses.replace(load_scenario(data), blocks=blocks))
    else:
        result = execute(load_scenario(source))
    if out_dir is not None:
        write_result(result, Path(out_dir))
    return result
