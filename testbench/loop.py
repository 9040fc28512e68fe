"""A scenario's loop: its plant FMU and blocks built from the scenario, checked against it, and released.

Input errors name the scenario file, key and line. What the loop shares with other runs (resolved FMU files,
TS models, racing lines, idle plants, the files its blocks read) lives in the `RunContext` it is built with.
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from testbench.blocks import DEFAULT_COLUMNS, PLANT_INPUTS, BlockContext, resolve
from testbench.columns import counted, declared as declared_columns
from testbench.context import RunContext
from testbench.errors import InputError, suggestion
from testbench.metrics import KNOWN_METRICS
from testbench.scenario import Scenario, load_scenario
from testbench.simulator import Loop
from testbench.vehicle import Vehicle


def _block(sc: Scenario, kind: str, spec: Mapping[str, Any], context: BlockContext) -> Any:
    try:
        factory = sc.blocks.get(kind) or resolve(kind, str(spec["type"]), where=f"{kind}.type")
        return factory(spec, context)
    except InputError as exc:
        message = exc.message if exc.file in (None, sc.source) else f"{exc.file}: {exc.message}"
        raise sc.error(message, exc.key or kind) from None


def fmu_path(sc: Scenario, context: RunContext) -> Path:
    """The scenario's plant FMU file (resolved once per context: a builtin name hashes its sources)."""
    from testbench.plant.build import plant_fmu

    return context.cached(("fmu", sc.fmu), lambda: plant_fmu(sc.fmu))


def plant_mapping(sc: Scenario) -> dict[str, str]:
    """The scenario's plant mapping over the builtin FMU's own (for `plant: {fmu: BARC_HiFi}`)."""
    from testbench.plant.build import builtin_mapping, is_builtin

    base = builtin_mapping(sc.fmu) if sc.fmu is not None and is_builtin(sc.fmu) else {}
    return {**base, **sc.mapping}


def build_spec(sc: Scenario) -> str:
    """What building a scenario's loop depends on (runs with the same spec build the same blocks and plant)."""
    return json.dumps([sc.reference, sc.estimator, sc.controller, str(sc.fmu), sc.parameters, sc.initial,
                       sc.mapping, str(sc.model), sc.step, sc.duration, sc.interface, sc.solver,
                       str(sc.parameter_file), str(sc.parameter_mapping), sc.vehicle], sort_keys=True, default=str)


def scenario_vehicle(sc: Scenario, context: RunContext) -> Vehicle:
    """The scenario's `vehicle:` over its defaults: the input limits the plant FMU declares (`min`/`max` on the
    variables `delta` and `a` map to), else BARC's envelope. An FMU that cannot be read here declares nothing (the
    plant's own build reports why)."""
    from testbench.plant.variables import inherited

    base = Vehicle()
    try:
        md = _model_description(fmu_path(sc, context), context)
    except Exception:  # noqa: BLE001 - any unreadable FMU: `build_plant` reports it at its key and line
        md = None
    if md is not None:
        mapping = plant_mapping(sc)
        by_name = {v.name: v for v in md.modelVariables}

        def declared(signal: str) -> tuple[float | None, float | None] | None:
            var = by_name.get(mapping.get(signal, signal))
            if var is None or var.causality != "input":
                return None
            low, high = (inherited(var, bound) for bound in ("min", "max"))
            return (float(low) if low is not None else None, float(high) if high is not None else None)

        base = base.with_input_limits(declared("delta"), declared("a"))
    learned = _model_vehicle(sc)
    if learned is None:
        return Vehicle.from_mapping(sc.vehicle, base=base, error=sc.error)
    if sc.vehicle is None:
        return learned
    vehicle = Vehicle.from_mapping(sc.vehicle, base=learned, error=sc.error)
    outside = learned.uncovered(vehicle)
    if outside:
        model = Path(sc.model).name if sc.model is not None else "shipped"
        raise sc.error(f"the TS model {model} is learned for the vehicle envelope "
                       f"{_envelope_text(learned, outside)}, the scenario's vehicle has {_envelope_text(vehicle, outside)}:"
                       " learn a model for this envelope (testbench identify --plant) or drive inside it", "vehicle")
    return vehicle


def _envelope_text(vehicle: Vehicle, keys: list[str]) -> str:
    return ", ".join(f"{k} {getattr(vehicle, k)}" for k in keys)


def _model_vehicle(sc: Scenario) -> Vehicle | None:
    """The envelope recorded in the scenario's `model:` file (`identify --plant`), None without one (BARC's
    shipped model, a model learned without a vehicle); an unreadable file records none (the blocks that load it
    say why)."""
    if sc.model is None:
        return None
    try:
        recorded = json.loads(Path(sc.model).read_text()).get("provenance", {}).get("vehicle")
        return None if recorded is None else Vehicle.from_mapping(recorded)
    except (OSError, ValueError, AttributeError):
        return None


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


def plant_key(sc: Scenario, fmu: Path, mapping: Mapping[str, str], parameters: Mapping[str, float]) -> str:
    """A plant's configuration: runs with the same key can share one instance (reset between them): the FMU
    file, the mapping, the parameter values and the rest of the scenario's `plant` section but `initial`."""
    plant = {k: v for k, v in sc.data.get("plant", {}).items() if k != "initial"}
    return json.dumps([str(fmu), dict(mapping), dict(parameters), plant, sc.source], sort_keys=True, default=str)


def build_plant(sc: Scenario, context: RunContext | None = None) -> Any:
    """The scenario's plant FMU, opened: the context's idle plant of the same configuration, reset, else a new
    one (None: a new one; input errors name the scenario file, key and line)."""
    from testbench.blocks import settings_from
    from testbench.plant.build import FMUBuildError
    from testbench.plant.fmuplant import FMUPlant
    from testbench.plant.solver import SolverSettings

    context = context or RunContext(kept_plants=0)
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
        fmu = fmu_path(sc, context)
    except (InputError, FMUBuildError) as exc:
        raise _plant_error(sc, None, exc, key) from None
    mapping = plant_mapping(sc)
    check_plant_values(sc, fmu, mapping, context)

    def new() -> FMUPlant:
        return FMUPlant(fmu, mapping=mapping, parameters=parameters, initial=sc.initial, interface=sc.interface,
                        solver=solver)

    try:
        return context.plant(plant_key(sc, fmu, mapping, parameters), sc.initial, new)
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


def build_loop(sc: Scenario, context: RunContext | None = None) -> tuple[Loop, BlockContext]:
    """The plant and blocks of a scenario, sharing what `context` keeps (None: nothing shared); input errors
    name the scenario file, key and line. The block context holds the files the blocks read (also noted in
    `context` under the scenario's build spec) and, in `settings`, every block's effective settings."""
    context = context or RunContext(kept_plants=0)
    blocks = BlockContext(step=sc.step, base_dir=Path(sc.source).parent if sc.source != "<mapping>" else Path.cwd(),
                          model_path=sc.model, seed=sc.seed, duration=sc.duration, folder_of=sc.folder_of,
                          run_context=context, vehicle=scenario_vehicle(sc, context))
    reference = _block(sc, "reference", sc.reference, blocks)
    estimator = _block(sc, "estimator", sc.estimator, blocks)
    controller = _block(sc, "controller", sc.controller, blocks)
    check_criteria_names(sc, (reference, estimator, controller))
    if getattr(estimator, "min_speed", None) is not None:  # a model with an envelope: kinematic below it
        from testbench.estimator.kinematic import LowSpeedEstimate

        estimator = LowSpeedEstimate(estimator)
    if getattr(controller, "min_speed", None) is not None:  # the PI law below the model's envelope
        from testbench.controller.handover import LowSpeedHandover

        controller = LowSpeedHandover(controller, sc.step, blocks.vehicle)
    # an open loop: the controller applies the source's rows as the plant inputs (both declare PLANT_INPUTS)
    open_loop = tuple(getattr(controller, "preview_columns", DEFAULT_COLUMNS))[:2] == PLANT_INPUTS
    if (tuple(getattr(reference, "columns", DEFAULT_COLUMNS))[:2] == PLANT_INPUTS) != open_loop:
        want = "delta and a (the plant inputs)" if open_loop else "vx and omega (references)"
        raise sc.error(f"with controller {sc.controller['type']!r} the reference channels must be {want}",
                       "reference")
    initial = getattr(reference, "initial", None)  # a replay starts the plant where its recording starts
    plant = build_plant(dataclasses.replace(sc, initial={**initial, **sc.initial}) if initial else sc, context)
    for path in plant_files(sc):
        blocks.read_file(path)
    context.note_files(build_spec(sc), blocks.files)
    blocks.settings = {kind: effective_settings(block, spec) for kind, block, spec in
                       (("estimator", estimator, sc.estimator), ("controller", controller, sc.controller),
                        ("reference", reference, sc.reference))}
    blocks.settings["vehicle"] = blocks.vehicle.to_dict()
    return Loop(plant=plant, reference=reference, estimator=estimator, controller=controller,
                noise_std=sc.noise_std, open_loop=open_loop), blocks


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


def _model_description(fmu: Path, context: RunContext) -> Any:
    """An FMU's model description (read once per context, without fmpy's schema validation, as the plant reads
    it: an FMU the bench runs despite a schema finding keeps its declared limits and range checks)."""
    import fmpy

    return context.cached(("model description", str(fmu)),
                          lambda: fmpy.read_model_description(str(fmu), validate=False))


def check_plant_values(sc: Scenario, fmu: Path, mapping: Mapping[str, str], context: RunContext) -> None:
    """`plant.parameters` and `plant.initial` inside the ranges the FMU declares (an input error at the key)."""
    from testbench.plant.info import unknown_parameter
    from testbench.plant.ranges import range_problems

    try:
        md = _model_description(fmu, context)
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
    """Every criterion names a metric the bench computes or a block declares (`metric_names`, or a flag's metric
    in `info_columns`), and every window mode one of the reference source's `modes`. A name nobody declares is
    accepted only when a block reports metrics without declaring them (`metrics` but no `metric_names`): it is
    then checked after the run, where a missing metric fails its check."""
    declared = set(KNOWN_METRICS).union(*(getattr(b, "metric_names", ()) for b in blocks),
                                        counted(declared_columns(blocks)).values())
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


def close(loop: Loop, context: RunContext | None = None, reusable: bool = False) -> None:
    """Release what the plant and blocks hold (FMU instances, their extracted files); the plant goes back to
    `context`, which keeps it for the next run of its configuration when `reusable` (its run ended without an
    error) and it keeps plants at all (else it is closed)."""
    (context or RunContext(kept_plants=0)).release(loop.plant, reusable)
    for part in (loop.estimator, loop.controller, loop.reference):
        closer = getattr(part, "close", None)
        if closer is not None:
            closer()


def validate(source: str | Path | Mapping[str, Any] | Scenario, context: RunContext | None = None) -> Scenario:
    """Load a scenario and build its blocks and plant without running it (raises InputError)."""
    sc = source if isinstance(source, Scenario) else load_scenario(source)
    loop, _ = build_loop(sc, context)
    close(loop, context)
    return sc


def files_read(sc: Scenario, context: RunContext) -> tuple[Path, ...]:
    """The files a scenario's blocks read: those `context` noted for its build spec, else found by building its
    loop (once: it is noted then)."""
    files = context.files(build_spec(sc))
    if files is None:
        close(build_loop(sc, context)[0], context)
        files = context.files(build_spec(sc))
    return files or ()
