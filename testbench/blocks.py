"""The block protocol: estimators, controllers and reference sources, their registry and a checker.

Every block has the same shape (do-mpc's `make_step`, Gymnasium's `reset(seed)`):

- `reset(seed, x0, u0)` before a run: seed for the block's own random draws, initial state and input;
- `make_step(...)` once per communication step (see each protocol for its arguments);
- `info`: a dict of floats about the last step (diagnostics such as `mpc_failed`); each key becomes a trace column.
  A block declares what its columns mean in `info_columns` (name -> `testbench.columns.InfoColumn`): a failure
  or hand-over flag is counted into the metric it names and drawn in the report, with no change elsewhere.

A reference source may also offer `metrics(trace, evaluate_from) -> dict` (e.g. the racing planner's lap times),
merged into the run's metrics, and a `track` (drawn in the report). Any block may offer `files(trace) -> dict`
(name -> text): result files written beside the run's trace.

Preview columns: a reference row is [vx_ref, omega_ref] (or [delta, a] for open-loop runs: `PLANT_INPUTS`). A
source that can give more, or the plant inputs, declares `columns` (the names of the columns its rows hold, the
first two being those), and a
controller that wants more declares `preview_columns` (`REFERENCE_COLUMNS`, e.g. the racing planner's lateral
error and track bounds for the MPC's lateral constraint). The master hands the controller exactly its
`preview_columns`, taken by name, NaN where the source has no such column; blocks that declare neither see the
two columns as before.

Timing contract (the master, `testbench.simulator`): at t_k the plant outputs are read, noise is added, the
estimator gets y_k = [vx_meas, omega_meas] and u_{k-1} (the input applied over [t_{k-1}, t_k)) and returns
x_hat_k; the reference source gives `preview` reference rows for t_k, t_k + h, ...; the controller returns u_k,
which is held over [t_k, t_k + h).

Blocks are found by name: the built-ins (`BUILTINS`: name -> "module:factory", imported only when a scenario
uses them, so one block's missing dependency affects that block alone); third-party packages declare entry
points in the groups `testbench.estimators`, `testbench.controllers`, `testbench.references` (each pointing to
a factory); a scenario may also name an explicit dotted path `package.module:factory`.
A factory is called as `factory(settings: dict, context: BlockContext)` and returns the block.
From Python, a scenario mapping may also give a block object or a factory itself instead of a name
(`supplied_blocks`).
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib
import itertools
import json
import typing
import zlib
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, Callable, Mapping, Protocol, runtime_checkable

import numpy as np
from pydantic import TypeAdapter, ValidationError

from testbench.columns import COLUMN_KINDS, InfoColumn
from testbench.context import RunContext
from testbench.envelope import STEP
from testbench.vehicle import Vehicle
from testbench.errors import InputError, suggestion

KINDS = ("estimator", "controller", "reference")
_GROUPS = {"estimator": "testbench.estimators", "controller": "testbench.controllers", "reference": "testbench.references"}


@runtime_checkable
class Estimator(Protocol):
    info: dict[str, float]

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None: ...

    def make_step(self, y: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """y = [vx_meas, omega_meas] at t_k, u_prev = u_{k-1} -> x_hat_k = [vx, vy, omega] (NaN if unknown)."""


REFERENCE_COLUMNS = {
    "vx_ref": "speed reference [m/s]",
    "omega_ref": "yaw-rate reference [rad/s]",
    "ey": "lateral error to the track centre line, positive left [m] (row 0: now)",
    "epsi": "heading error to the track centre line [rad] (row 0: now)",
    "kappa": "centre-line curvature at the row's predicted progress [1/m]",
    "ey_min": "lowest allowed lateral error at the row's predicted progress [m]",
    "ey_max": "highest allowed lateral error at the row's predicted progress [m]",
}
"""Reference column names with a meaning the built-in blocks share (`columns`, `preview_columns`)."""
DEFAULT_COLUMNS = ("vx_ref", "omega_ref")
PLANT_INPUTS = ("delta", "a")
"""The first two columns of an open loop: a source whose rows are the plant inputs declares them in `columns`,
a controller that applies its rows as the inputs (`open-loop`) in `preview_columns`."""


def preview_selector(source: Any, controller: Any) -> Callable[[np.ndarray], np.ndarray] | None:
    """How the master turns a source's rows into the controller's preview: None (pass them on as they are) or
    a function picking the controller's `preview_columns` by name (NaN for a column the source lacks)."""
    wanted = getattr(controller, "preview_columns", None)
    given = tuple(getattr(source, "columns", DEFAULT_COLUMNS))
    if wanted is None or tuple(wanted) == given:
        return None
    wanted = tuple(wanted)
    # (wanted column, given column, count) per run of columns that are adjacent on both sides: slices, which
    # cost a fraction of a fancy index (this runs every step)
    runs: list[list[int]] = []
    for i, name in enumerate(wanted):
        if name in given:
            j = given.index(name)
            if runs and runs[-1][0] + runs[-1][2] == i and runs[-1][1] + runs[-1][2] == j:
                runs[-1][2] += 1
            else:
                runs.append([i, j, 1])
    blank: dict[int, np.ndarray] = {}

    def select(rows: np.ndarray) -> np.ndarray:
        if rows.ndim != 2 or rows.shape[1] != len(given):
            raise ValueError(f"the reference gave rows of shape {rows.shape}, its columns are {given}")
        n = len(rows)
        empty = blank.get(n)
        if empty is None:
            empty = blank[n] = np.full((n, len(wanted)), np.nan)
        out = empty.copy()
        for i, j, count in runs:
            out[:, i:i + count] = rows[:, j:j + count]
        return out

    return select


@runtime_checkable
class Controller(Protocol):
    info: dict[str, float]
    preview: int
    """How many reference rows (t_k, t_k + h, ...) the controller wants at each step (>= 1)."""

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None: ...

    def make_step(self, x_hat: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """x_hat (3,), ref (preview, 2) -> u_k = [delta, a] (ref (preview, len(preview_columns)) for a controller
        that declares them). Open-loop controllers read ref as inputs."""


@runtime_checkable
class ReferenceSource(Protocol):
    info: dict[str, float]

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None: ...

    def make_step(self, t: float, plant: Mapping[str, float], n: int) -> np.ndarray:
        """Reference rows for t, t + h, ..., (n, 2): [vx_ref, omega_ref], or [delta, a] for open-loop runs
        ((n, len(columns)) for a source that declares `columns`).

        `plant` holds the measured plant signals at t (vx, omega and the pose X, Y, psi where available)."""


_PROTOCOLS: dict[str, type] = {"estimator": Estimator, "controller": Controller, "reference": ReferenceSource}


def implements(block: Any, kind: str) -> bool:
    """Whether `block` has the members of the `kind` protocol (`isinstance` against it)."""
    return isinstance(block, _PROTOCOLS[kind])


@dataclass
class BlockContext:
    """What a factory may use to build a block: the loop step, the scenario's folder and the model loader."""

    step: float = STEP
    base_dir: Path = field(default_factory=Path.cwd)
    model_path: Path | None = None
    seed: int = 0
    duration: float = 0.0
    vehicle: Vehicle = field(default_factory=Vehicle)
    """The car under test: every bound a block constrains or checks (inputs, rates per second, state region)."""
    folder_of: Callable[[str], Path] | None = field(default=None, repr=False)
    """The folder of the scenario file that wrote a key ('reference.vx.file'): with `extends:`, a path a block
    reads is relative to the file that wrote it."""
    files: list[Path] = field(default_factory=list, repr=False)
    """Every file the blocks read (table CSVs, track files, the model), in the order first read: part of the
    run's input hash (`--resume`) and of its provenance. A block that reads a file declares it with `read_file`."""
    settings: dict[str, Any] = field(default_factory=dict, repr=False)
    """Every block's effective settings (after defaults) by kind, once the loop is built (provenance)."""
    run_context: RunContext = field(default_factory=RunContext, repr=False)
    """What the run shares with the other runs of its suite (`cached`; default: nothing, a fresh context)."""
    _model: Any = field(default=None, repr=False)

    def folder(self, key: str) -> Path:
        """The folder relative to which the path at `key` is read."""
        return self.folder_of(key) if self.folder_of is not None else self.base_dir

    def read_file(self, path: str | Path, key: str | None = None) -> Path:
        """Declare a file a block reads (relative paths: to the folder of the scenario file that wrote `key`);
        returns its absolute path. Its content then counts in the run's input hash."""
        path = Path(path)
        if not path.is_absolute():
            path = self.folder(key) / path if key is not None else self.base_dir / path
        path = path.resolve()
        if path not in self.files:
            self.files.append(path)
        return path

    def rng(self, purpose: str) -> np.random.Generator:
        """A generator for one purpose ('noise', 'reference', ...), derived reproducibly from the run's seed."""
        return np.random.default_rng([self.seed, zlib.crc32(purpose.encode())])

    def cached(self, key: Any, make: Callable[[], Any]) -> Any:
        """`make()` once per key for every run of the run context (a value its blocks only read, such as a
        planned racing line: the key must name everything the value depends on)."""
        return self.run_context.cached(key, make)

    def model(self) -> Any:
        """The scenario's learned TS model (loaded once, shared by the blocks of a run, and by every run of the
        run context that reads the same file with the same content)."""
        if self._model is None:
            from testbench.model.tsmodel import TSModel
            from testbench.resources import shipped_model_path

            path = self.read_file(self.model_path or shipped_model_path())
            try:
                content = hashlib.sha256(path.read_bytes()).hexdigest()
            except OSError:  # TSModel.load says why
                self._model = TSModel.load(path)
            else:  # by content: a rewritten file is loaded again
                self._model = self.cached(("model", str(path), content), lambda: TSModel.load(path))
        return self._model

    def model_at_step(self) -> Any:
        """The scenario's TS model for a block that predicts with it at the loop's step: a model learned at another
        step is refused (an InputError at `step` naming both steps)."""
        model = self.model()
        if abs(model.step - self.step) > 1e-9:
            from testbench.resources import shipped_model_path

            name = (self.model_path or shipped_model_path()).name
            raise InputError(f"the TS model {name} is discrete at {model.step:.6g} s (the step it was learned at), "
                             f"the scenario's step is {self.step:.6g} s: learn a model at this step or run at "
                             f"{model.step:.6g} s", key="step")
        return model


Factory = Callable[[Mapping[str, Any], BlockContext], Any]

BUILTINS: dict[str, dict[str, str]] = {
    "estimator": {
        "measured": "testbench.estimator.measured:measured",
        "ts-mhe": "testbench.estimator.mhe:make_ts_mhe",
        "ekf": "testbench.estimator.kalman:make_ekf",
        "ukf": "testbench.estimator.kalman:make_ukf",
        "fmu": "testbench.estimator.fmu:fmu_estimator",
    },
    "controller": {
        "open-loop": "testbench.controller.openloop:open_loop",
        "pi": "testbench.controller.pi:pi_controller",
        "ts-mpc": "testbench.controller.mpc:ts_mpc",
        "ltv-mpc": "testbench.controller.mpc:ltv_mpc",
        "fmu": "testbench.controller.fmu:fmu_controller",
    },
    "reference": {
        "signals": "testbench.reference.signals:signals_reference",
        "racing": "testbench.reference.racing:racing_reference",
        "path": "testbench.reference.path:path_reference",
        "iso3888-2": "testbench.reference.iso3888:iso_lane_change",
        "replay": "testbench.reference.replay:replay_reference",
    },
}
"""The built-in blocks of each kind: name -> "module:factory"."""


def available(kind: str) -> list[str]:
    """Names a scenario may use for `kind`: built-ins and installed entry points."""
    return sorted(set(BUILTINS[kind]) | {ep.name for ep in entry_points(group=_GROUPS[kind])})


def _load(target: str, kind: str, name: str, where: str) -> Factory:
    module, _, attr = target.partition(":")
    try:
        factory: Factory = getattr(importlib.import_module(module), attr)
        return factory
    except ImportError as exc:
        missing = f" (missing package {exc.name!r})" if exc.name and not exc.name.startswith(module) else ""
        raise InputError(f"cannot load {kind} {name!r}{missing}: {exc}", key=where) from None
    except AttributeError as exc:
        raise InputError(f"cannot load {kind} {name!r}: {exc}", key=where) from None


def resolve(kind: str, name: str, where: str = "") -> Factory:
    """Find the factory for `name`: a built-in, an entry point, or an explicit `module:attr` path."""
    if name in BUILTINS[kind]:
        return _load(BUILTINS[kind][name], kind, name, where)
    for ep in entry_points(group=_GROUPS[kind]):
        if ep.name == name:
            factory: Factory = ep.load()
            return factory
    if ":" in name:
        return _load(name, kind, name, where)
    raise InputError(f"unknown {kind} {name!r}{suggestion(name, available(kind))}", key=where)


SUPPLIED_PREFIX = "python:"
"""The `type` a block given as a Python object is recorded under: `python:` and its factory's or class's name."""


def supplied_blocks(data: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Factory]]:
    """Split the blocks given as Python objects out of a scenario mapping (the notebook API).

    For each kind, the scenario may give a block object (an instance of its protocol), a factory, or a mapping
    whose `type` is either, the rest of it being the factory's settings. Returns the mapping with each such
    `type` replaced by a name (`SUPPLIED_PREFIX` + the object's qualified name: what the scenario's files record)
    and the factories by kind. A supplied block, and what a supplied factory makes, is checked with `check_block`
    when the loop is built; one that fails is an input error naming the kind."""
    out: dict[str, Any] = dict(data)
    factories: dict[str, Factory] = {}
    factory: Factory
    for kind in KINDS:
        value = out.get(kind)
        spec = dict(value) if isinstance(value, Mapping) else {"type": value}
        given = spec.get("type")
        if value is None or isinstance(given, str):
            continue
        if implements(given, kind) and not isinstance(given, type):
            if len(spec) > 1:
                raise InputError(f"a {kind} given as an object takes no settings, got "
                                 f"{sorted(k for k in spec if k != 'type')}", key=kind)
            factory, named = functools.partial(_given, given), type(given)
        elif callable(given):
            factory, named = given, given
        else:
            raise InputError(f"expected a block name, a factory or an object implementing the {kind} protocol, got "
                             f"{type(given).__name__}",
                             key=f"{kind}.type" if isinstance(value, Mapping) else kind)
        name = f"{getattr(named, '__module__', '')}.{getattr(named, '__qualname__', type(named).__name__)}"
        out[kind] = {**spec, "type": SUPPLIED_PREFIX + name}
        factories[kind] = functools.partial(_checked, factory, kind)
    return out, factories


def _given(block: Any, settings: Mapping[str, Any], context: BlockContext) -> Any:
    """The factory of a block given as an object: the object itself."""
    return block


def _checked(factory: Factory, kind: str, settings: Mapping[str, Any], context: BlockContext) -> Any:
    """The block `factory` makes, checked with `check_block` (a violation is an input error naming the kind)."""
    block = factory(settings, context)
    try:
        check_block(block, kind, context.step)
    except AssertionError as exc:
        raise InputError(f"the {kind} given is not a usable block: {exc}", key=kind) from None
    return block


@functools.lru_cache(maxsize=None)
def _adapter(cls: type) -> TypeAdapter[Any]:
    return TypeAdapter(cls)


def settings_from(cls: type, values: Mapping[str, Any], where: str = "") -> Any:
    """Build a settings dataclass from a scenario mapping, type-checked against its annotations (pydantic, in
    JSON-strict mode: a list may fill a tuple and an integer a float, but '2' is not a number).

    Unknown keys and values of the wrong type or shape are input errors naming the key path.
    """
    values = {k: v for k, v in values.items() if k != "type"}
    _check_keys(cls, values, where)
    try:
        return _adapter(cls).validate_json(json.dumps(values), strict=True)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = list(itertools.takewhile(lambda part: isinstance(part, str), first["loc"]))  # nested settings names
        path = ".".join(str(p) for p in loc)
        key = f"{where}.{path}" if where and path else (where or path)
        raise InputError(f"{first['msg'].lower()}, got {_at(values, loc)!r}", key=key) from None
    except (TypeError, ValueError) as exc:  # a settings __post_init__ that rejects a value
        raise InputError(str(exc), key=where) from None


def _check_keys(cls: type, values: Mapping[str, Any], where: str) -> None:
    """Unknown keys are errors at every level of nested settings dataclasses (pydantic would ignore them)."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = [k for k in values if k not in names]
    if unknown:
        raise InputError(f"unknown setting {unknown[0]!r}{suggestion(unknown[0], names)}",
                         key=f"{where}.{unknown[0]}" if where else unknown[0])
    hints = _hints(cls)
    for name, value in values.items():
        if dataclasses.is_dataclass(hints.get(name)) and isinstance(value, Mapping):
            _check_keys(hints[name], value, f"{where}.{name}" if where else name)


@functools.lru_cache(maxsize=None)
def _hints(cls: type) -> dict[str, Any]:
    """A settings class's type hints (evaluating them compiles every annotation: once per class)."""
    return typing.get_type_hints(cls)


def _at(values: Any, loc: list[Any]) -> Any:
    """The value at a pydantic error location inside the given settings (None where it is absent)."""
    for part in loc:
        try:
            values = values[part]
        except (KeyError, IndexError, TypeError):
            return None
    return values


def check_block(block: Any, kind: str, step: float = STEP) -> None:
    """Checker for third-party blocks (like Gymnasium's env checker): raises AssertionError on a violation."""
    assert implements(block, kind), f"{type(block).__name__} does not implement the {kind} protocol"
    x0, u0 = np.array([1.0, 0.0, 0.0]), np.zeros(2)
    block.reset(0, x0, u0)
    if kind == "estimator":
        out = np.asarray(block.make_step(np.array([1.0, 0.0]), u0))
        assert out.shape == (3,), f"estimator returned shape {out.shape}, expected (3,)"
    elif kind == "controller":
        assert int(block.preview) >= 1, "controller.preview must be >= 1"
        columns = tuple(getattr(block, "preview_columns", DEFAULT_COLUMNS))
        assert columns[:2] in (DEFAULT_COLUMNS, PLANT_INPUTS), \
            f"preview_columns must start with {DEFAULT_COLUMNS} (or {PLANT_INPUTS} in open loop), got {columns}"
        rows = np.full((block.preview, len(columns)), np.nan)  # what a plain source gives it: NaN beyond the two
        rows[:, :2] = [1.0, 0.0]
        out = np.asarray(block.make_step(x0, rows))
        assert out.shape == (2,) and np.all(np.isfinite(out)), f"controller returned {out!r}, expected 2 finite values"
    else:
        columns = tuple(getattr(block, "columns", DEFAULT_COLUMNS))
        out = np.asarray(block.make_step(0.0, {"vx": 1.0, "omega": 0.0, "X": 0.0, "Y": 0.0, "psi": 0.0}, 3))
        assert out.shape == (3, len(columns)), f"reference returned shape {out.shape}, expected {(3, len(columns))}"
    assert isinstance(block.info, dict) and all(isinstance(v, (int, float)) for v in block.info.values()), \
        "block.info must be a dict of numbers"
    declared = getattr(block, "info_columns", None) or {}
    assert isinstance(declared, Mapping), "info_columns must map column names to InfoColumn declarations"
    for name, column in declared.items():
        assert isinstance(column, InfoColumn), \
            f"info_columns[{name!r}] must be an InfoColumn (kinds: {', '.join(COLUMN_KINDS)}), got {column!r}"
        assert name in block.info, f"info_columns declares {name!r}, but info after a step has {sorted(block.info)}"
