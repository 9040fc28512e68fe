"""Scenario files: YAML -> a validated `Scenario` (schema, `extends:`, errors with file, key path and line)."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

import jsonschema

from testbench.envelope import PAPER_NOISE_VARIANCE, STEP
from testbench.errors import InputError
from testbench.resources import package_path
from testbench.vehicle import Vehicle
from testbench.scenario.messages import schema_error
from testbench.yamlio import KeyPath, Origins, format_path, load_yaml, locate

MEASURED = ("vx", "omega")


@lru_cache(maxsize=1)
def schema() -> dict[str, Any]:
    """The scenario JSON Schema (also for editors: `testbench validate --schema`)."""
    return json.loads(package_path("testbench.scenario", "scenario.schema.json").read_text(encoding="utf-8"))


@lru_cache(maxsize=1)
def _validator() -> jsonschema.Draft202012Validator:
    return jsonschema.Draft202012Validator(schema())


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. Block specs keep their settings as mappings; the runner builds the blocks."""

    name: str
    duration: float
    step: float
    seed: int
    description: str = ""
    tags: tuple[str, ...] = ()
    group: str | None = None
    time_limit: float | None = None
    evaluate_from: float = 0.0
    fmu: str | None = None
    """The plant: a builtin FMU's name (`BARC_HiFi`) or an absolute path (an .fmu or an FMU source folder);
    None: the default plant BARC."""
    parameters: Mapping[str, float] = field(default_factory=dict)
    parameter_file: Path | None = None
    """An SSP parameter set (.ssv) named by `plant.parameters`, and its optional mapping (.ssm)."""
    parameter_mapping: Path | None = None
    interface: str | None = None
    """`co-simulation` or `model-exchange`; None: the FMU's co-simulation interface where it has one."""
    solver: Mapping[str, Any] | None = None
    """Model exchange: the master's integrator settings (`testbench.plant.solver.SolverSettings`)."""
    initial: Mapping[str, float] = field(default_factory=dict)
    mapping: Mapping[str, str] = field(default_factory=dict)
    noise_std: Mapping[str, float] = field(default_factory=dict)
    reference: Mapping[str, Any] = field(default_factory=dict)
    estimator: Mapping[str, Any] = field(default_factory=lambda: {"type": "measured"})
    controller: Mapping[str, Any] = field(default_factory=lambda: {"type": "open-loop"})
    criteria: Mapping[str, Any] = field(default_factory=dict)
    """metric -> {max, min, from, to, mode} or a list of them (`testbench.metrics.parse_criteria`)."""
    stop_when: Mapping[str, Any] | None = None
    """`stop_when` as written (signal -> {below, above}, time_after, hold), or None: the run lasts `duration`."""
    model: Path | None = None
    vehicle: Mapping[str, Any] = field(default_factory=dict)
    """The `vehicle:` section as written (validated; `testbench.vehicle.Vehicle.from_mapping`); the loop puts it
    over the plant FMU's declared input limits and BARC's envelope (`testbench.loop.scenario_vehicle`)."""
    abstract: bool = False
    source: str = "<mapping>"
    data: Mapping[str, Any] = field(default_factory=dict, repr=False)
    """The merged scenario as plain data (after `extends:`), e.g. for hashing a run's inputs."""
    origins: Origins = field(default_factory=dict, repr=False, compare=False)
    blocks: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)
    """Blocks given as Python objects (`run_scenario` with a mapping, `testbench.blocks.supplied_blocks`): kind
    -> factory, used instead of the one the spec's `type` names."""
    sweep_point: Mapping[str, Any] | None = None
    """For a run expanded from a sweep: the base scenario's name, the run index and the values it set."""

    @property
    def steps(self) -> int:
        return round(self.duration / self.step)

    def error(self, message: str, path: KeyPath | str = ()) -> InputError:
        """An input error located at `path` ('controller.horizon' or a tuple) in the file that set it."""
        path = _key_path(path)
        file, line = locate(self.origins, path)
        return InputError(message, file=file or self.source, key=format_path(path) or None, line=line)

    def folder_of(self, path: KeyPath | str) -> Path:
        """The folder of the file that wrote the key at `path` (the working folder for a mapping)."""
        file, _ = locate(self.origins, _key_path(path))
        return Path(file).parent if file and not file.startswith("<") else Path.cwd()

    def resolve_path(self, path: KeyPath, value: str) -> Path:
        """A path written in the scenario, relative to the file that wrote it."""
        return (self.folder_of(path) / value).resolve()


def _model_path(sc: Scenario, value: Any) -> Path:
    """The file of `model:`: a path relative to the scenario that names it, else a shipped model by its name
    (`car_ts` or `car_ts.json`: the files in testbench's models/)."""
    path = sc.resolve_path(("model",), value)
    if path.exists() or not isinstance(value, str) or "/" in value or "\\" in value:
        return path
    from testbench.resources import package_path

    name = value if value.endswith(".json") else f"{value}.json"
    shipped = package_path("testbench.model.shipped", name)
    return shipped if shipped.is_file() else path


def _key_path(path: KeyPath | str) -> KeyPath:
    """'reference.vx.of[1].file' -> ('reference', 'vx', 'of', 1, 'file')."""
    if not isinstance(path, str):
        return path
    return tuple(int(p) if p.isdigit() else p for p in path.replace("[", ".").replace("]", "").split(".") if p)


def load_scenario(source: str | Path | Mapping[str, Any]) -> Scenario:
    """Read and validate a scenario file (or a mapping of the same shape)."""
    if isinstance(source, Mapping):
        data = dict(source)
        if "extends" in data:
            raise InputError("`extends` needs a scenario file, not a mapping", key="extends")
        return build(data, {}, "<mapping>", str(data.get("name", "scenario")))
    path = Path(source)
    data, origins = _load_merged(path, ())
    return build(data, origins, str(path), path.stem)


def _load_merged(path: Path, stack: tuple[Path, ...]) -> tuple[dict[str, Any], Origins]:
    data, origins = load_yaml(path)
    if not isinstance(data, dict):
        raise InputError("a scenario must be a mapping of keys to values", file=str(path), line=1)
    if "extends" not in data:
        return data, origins
    parent = data.pop("extends")
    if not isinstance(parent, str):
        raise InputError("`extends` must be a file name", file=str(path), key="extends", line=origins[("extends",)][1])
    parent_path = (path.parent / parent).resolve()
    if parent_path in stack or parent_path == path.resolve():
        raise InputError(f"`extends` forms a cycle through {parent}", file=str(path), key="extends",
                         line=origins[("extends",)][1])
    if not parent_path.is_file():
        raise InputError(f"extended file not found: {parent}", file=str(path), key="extends",
                         line=origins[("extends",)][1])
    base, base_origins = _load_merged(parent_path, stack + (path.resolve(),))
    base.pop("abstract", None)
    return _merge(base, data), {**base_origins, **origins}


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        if value is None:  # `key: null` removes an inherited key (e.g. a criterion that does not apply)
            out.pop(key, None)
        elif isinstance(value, dict) and isinstance(out.get(key), dict) and value.get("type", out[key].get("type")) \
                == out[key].get("type"):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value  # a block with a new `type` replaces the inherited block whole
    return out


def build(data: dict[str, Any], origins: Origins, source: str, default_name: str) -> Scenario:
    probe = Scenario(name=default_name, duration=1.0, step=STEP, seed=0, source=source, origins=origins)
    found = schema_error(list(_validator().iter_errors(data)), schema(), lambda path: locate(origins, path)[1])
    if found is not None:
        raise probe.error(*found)
    step = float(data.get("step", STEP))
    duration = float(data["duration"])
    n = duration / step
    if abs(n - round(n)) > 1e-6 * max(1.0, n) or round(n) < 1:
        raise probe.error(f"duration {duration} s is not a whole number of steps of {step} s", ("duration",))
    plant = data.get("plant", {})
    sc = Scenario(
        name=str(data.get("name", default_name)),
        description=str(data.get("description", "")),
        tags=tuple(data.get("tags", ())),
        group=data.get("group"),
        duration=duration,
        step=step,
        seed=int(data.get("seed", 0)),
        time_limit=data.get("time_limit"),
        evaluate_from=float(data.get("evaluate_from", 0.0)),
        parameters=dict(plant["parameters"]) if isinstance(plant.get("parameters"), dict) else {},
        interface=plant.get("interface"),
        solver=dict(plant["solver"]) if "solver" in plant else None,
        initial=dict(plant.get("initial", {})),
        mapping=dict(plant.get("mapping", {})),
        noise_std=_noise(data.get("noise", "paper")),
        reference=dict(data.get("reference", {"type": "signals"})),
        estimator=dict(data.get("estimator", {"type": "measured"})),
        controller=dict(data.get("controller", {"type": "open-loop"})),
        criteria=dict(data.get("criteria", {})),
        stop_when=data.get("stop_when"),
        vehicle=dict(data.get("vehicle", {})),
        abstract=bool(data.get("abstract", False)),
        source=source,
        data=data,
        origins=origins,
    )
    if "fmu" in plant:
        from testbench.plant.build import is_builtin

        fmu = plant["fmu"] if is_builtin(plant["fmu"]) else str(sc.resolve_path(("plant", "fmu"), plant["fmu"]))
        object.__setattr__(sc, "fmu", fmu)
    if isinstance(plant.get("parameters"), str):
        object.__setattr__(sc, "parameter_file", sc.resolve_path(("plant", "parameters"), plant["parameters"]))
    if "parameter_mapping" in plant:
        if sc.parameter_file is None:
            raise sc.error("plant.parameter_mapping maps the names of an .ssv parameter set: plant.parameters must "
                           "name one", ("plant", "parameter_mapping"))
        object.__setattr__(sc, "parameter_mapping",
                           sc.resolve_path(("plant", "parameter_mapping"), plant["parameter_mapping"]))
    object.__setattr__(sc, "model", _model_path(sc, data["model"]) if "model" in data else None)
    if sc.evaluate_from >= sc.duration:
        raise sc.error(f"evaluate_from ({sc.evaluate_from:g} s) must be earlier than the end of the run (duration "
                       f"{sc.duration:g} s)", ("evaluate_from",))
    Vehicle.from_mapping(sc.vehicle, error=sc.error)
    _check_stop_when(sc)
    _check_criteria(sc)
    return sc


def _check_criteria(sc: Scenario) -> None:
    """What the schema cannot say about criteria: a bound to check, a window inside the run. (Metric and mode
    names are checked with the blocks, which may report metrics of their own: `testbench.run.check_criteria_names`.)"""
    for metric, spec in sc.criteria.items():
        for i, item in enumerate(spec if isinstance(spec, list) else [spec]):
            path = ("criteria", metric) + ((i,) if isinstance(spec, list) else ())
            if "max" not in item and "min" not in item:
                raise sc.error("a criterion needs a bound: max and/or min", path)
            start, end = item.get("from", 0.0), item.get("to", sc.duration)
            if not start < end:
                raise sc.error(f"the window is empty: from ({start}) must be earlier than to ({end})", path)
            if start >= sc.duration:
                raise sc.error(f"the window starts at or after the end of the run ({sc.duration} s)", path + ("from",))


def _check_stop_when(sc: Scenario) -> None:
    """What the schema cannot say about `stop_when`: a signal to test, bounds that can hold, a time in the run."""
    stop = sc.stop_when
    if stop is None:
        return
    signals = [k for k in stop if k not in ("time_after", "hold")]
    if not signals:
        raise sc.error("stop_when needs at least one signal condition, e.g. vx: {below: 0.05}", ("stop_when",))
    for name in signals:
        bounds = stop[name]
        if "above" in bounds and "below" in bounds and not bounds["above"] < bounds["below"]:
            raise sc.error(f"above ({bounds['above']}) must be less than below ({bounds['below']}): the condition "
                           "could never hold", ("stop_when", name))
    if stop.get("time_after", 0.0) >= sc.duration:
        raise sc.error(f"time_after ({stop['time_after']}) must be earlier than the end of the run ({sc.duration})",
                       ("stop_when", "time_after"))


def _noise(spec: str | Mapping[str, Any]) -> dict[str, float]:
    """Noise std per measured signal from 'paper' | 'none' | {preset, scale, vx: {std|variance}, omega: ...}."""
    if isinstance(spec, str):
        spec = {"preset": spec}
    preset = spec.get("preset", "paper")
    variance = {k: (PAPER_NOISE_VARIANCE[k] if preset == "paper" else 0.0) for k in MEASURED}
    for k in MEASURED:
        if k in spec:
            level = spec[k]
            variance[k] = level["variance"] if "variance" in level else level["std"] ** 2
    scale = float(spec.get("scale", 1.0))
    return {k: (v * scale) ** 0.5 for k, v in variance.items()}
