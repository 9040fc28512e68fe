"""FMU plants: build an FMI 2.0 co-simulation FMU from its C sources, check an FMU for use as a plant, run one.

- `build_fmu` / `ensure_built` / `default_fmu_path`: compile a folder in the layout of the Modelica Reference-FMUs
  (`modelDescription.xml`, `sources/*.c`; FMI headers from `fmus/include/`, the shared FMI plumbing
  `fmi2_slave.c/.h` from `fmus/common/`) with the system C compiler and zip it, atomically, into an `.fmu` that
  keeps all its sources (any FMI tool can rebuild it from `sources/` alone) and the content hash of what it was
  built from (`resources/source_hash.txt`), so `ensure_built` rebuilds exactly when the sources change.
- `check_fmu`: the problems that keep an FMU from being used as the bench's plant (empty list = usable).
- `FMUPlant`: the plant over fmpy's low-level `FMU2Slave`, with the interface of `testbench.plant.barc.BarcPlant`
  (`reset`, `do_step`, `outputs`) plus FMU state save/restore. A step costs one fmi2SetReal, one fmi2DoStep and
  one fmi2GetReal through ctypes; any FMU error raises `SimulationError` with the FMU's logged messages.

Mapping convention (`FMUPlant(mapping=...)`, `check_fmu(mapping=...)`): keys are the bench's names, values the
FMU's variable names (identity by default) -- the signals `delta, a, vx, vy, omega, X, Y, psi`, the start values
of the initial state `vx0, vy0, omega0, X0, Y0, psi0` (what `initial={"vx": ...}` sets) and the parameter names
used in `parameters`. The pose (X, Y, psi) is optional: an FMU without it reads NaN there.
"""
from __future__ import annotations

import contextlib
import ctypes
import hashlib
import itertools
import logging
import os
import shutil
import subprocess
import tempfile
import weakref
import zipfile
from collections import deque
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path, PurePosixPath
from typing import Self

import fmpy
import numpy as np
from fmpy.fmi1 import FMICallException, printLogMessage
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2FMUstate, fmi2Real, fmi2ValueReference,
                       free)
from fmpy.logging import addLoggerProxy
from fmpy.model_description import ModelDescription
from fmpy.validation import validate_fmu

from testbench.envelope import INPUT_NAMES, POSE_NAMES, STATE_NAMES
from testbench.errors import InputError, SimulationError
from testbench.plant.barc import STATE

FMUS = Path(__file__).resolve().parents[2] / "fmus"
"""The repository's FMU source folders (one per FMU) and their build output `<modelIdentifier>.fmu`."""
FMI_INCLUDE = FMUS / "include"
"""The vendored FMI 2.0 headers (BSD-2-Clause, Modelica Association); packed into every built FMU's sources/."""
FMI_COMMON = FMUS / "common"
"""The FMI 2.0 co-simulation functions shared by our models (`fmi2_slave.c/.h`: a model defines `MODEL`, its
variable table and hooks); packed into every built FMU's sources/, a model lists `fmi2_slave.c` in SourceFiles."""
BARC_SOURCES = FMUS / "barc"

REQUIRED_SIGNALS = INPUT_NAMES + STATE_NAMES
"""Signals every plant FMU must have: inputs delta, a; outputs vx, vy, omega."""
SIGNALS = REQUIRED_SIGNALS + POSE_NAMES
"""All bench signals; the pose X, Y, psi is optional (NaN when the FMU lacks it)."""
INITIAL_KEYS = STATE
"""Names in `initial` (the plant outputs); the FMU start variable of `s` is `mapping.get(s + "0", s + "0")`."""

CFLAGS = ("-shared", "-fPIC", "-O2", "-fvisibility=hidden")
LIBS = ("-lm",)
HASH_ENTRY = "resources/source_hash.txt"

_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_FMI_WARNING = 1
_log = logging.getLogger(__name__)


class FMUBuildError(RuntimeError):
    """An FMU source folder could not be compiled or packed (the message holds the compiler's output)."""


# ------------------------------------------------------------------------------------------------- building


def build_fmu(source_dir: Path = BARC_SOURCES, out: Path | None = None) -> Path:
    """Compile `source_dir` into `out` (default `<source_dir>/../<modelIdentifier>.fmu`) and return its path.

    The model identifier and the C files come from `modelDescription.xml` (its `SourceFiles`, each in the
    folder's `sources/` or in `fmus/common/`; else every `sources/*.c`); the library is built with `cc` (or `$CC`)
    `-shared -fPIC -O2 ... -lm`."""
    source_dir = Path(source_dir)
    identifier, c_files = _build_inputs(source_dir)
    out = _out_path(source_dir, identifier, out)
    files = _packed_files(source_dir)
    digest = _digest(files)
    with tempfile.TemporaryDirectory(prefix="fmubuild-") as tmp:
        library = Path(tmp) / f"{identifier}{fmpy.sharedLibraryExtension}"
        _compile(source_dir, c_files, library)
        members = dict(files)
        members[f"binaries/{fmpy.platform}/{library.name}"] = library
        _write_zip_atomically(out, members, {HASH_ENTRY: digest + "\n"})
    return out


def ensure_built(source_dir: Path = BARC_SOURCES, out: Path | None = None) -> Path:
    """The FMU of `source_dir`, built on first use and rebuilt when its sources (or build flags) change.

    Safe with concurrent processes: each build writes a private temporary file and renames it over `out`."""
    source_dir = Path(source_dir)
    identifier, _ = _build_inputs(source_dir)
    out = _out_path(source_dir, identifier, out)
    if _stored_hash(out) == _digest(_packed_files(source_dir)):
        return out
    return build_fmu(source_dir, out)


def default_fmu_path() -> Path:
    """The BARC plant FMU `fmus/BARC.fmu`, built from `fmus/barc/` if missing or stale."""
    return ensure_built(BARC_SOURCES)


def plant_fmu(path: Path) -> Path:
    """`path`, rebuilt first if it is the build output of an FMU source folder beside it (e.g. the
    `fmus/BARC_HiFi.fmu` of `fmus/barc_hifi/`), so scenarios can name our FMUs before they are built."""
    path = Path(path)
    if path.parent.is_dir():
        for folder in sorted(path.parent.iterdir()):
            if (folder / "modelDescription.xml").is_file():
                try:
                    identifier, _ = _build_inputs(folder)
                except FMUBuildError:
                    continue
                if f"{identifier}.fmu" == path.name:
                    return ensure_built(folder, path)
    return path


def _build_inputs(source_dir: Path) -> tuple[str, list[Path]]:
    """Model identifier and C files of an FMU source folder."""
    xml = source_dir / "modelDescription.xml"
    if not xml.is_file():
        raise FMUBuildError(f"{source_dir}: no modelDescription.xml (not an FMU source folder)")
    try:
        md = fmpy.read_model_description(str(xml), validate=False)
    except Exception as exc:  # noqa: BLE001 (fmpy raises plain Exception)
        raise FMUBuildError(f"{xml}: cannot read the model description: {exc}") from None
    identifiers = {i.modelIdentifier for i in (md.coSimulation, md.modelExchange) if i is not None}
    if len(identifiers) != 1:
        raise FMUBuildError(f"{xml}: need exactly one model identifier for the shared library, got {identifiers}")
    identifier = identifiers.pop()
    names = [f for bc in md.buildConfigurations if bc.modelIdentifier == identifier
             for fs in bc.sourceFileSets for f in fs.sourceFiles]
    packed = _packed_files(source_dir)
    c_files = ([packed.get(f"sources/{n}", source_dir / "sources" / n) for n in names]
               or sorted((source_dir / "sources").glob("*.c")))
    missing = [str(f) for f in c_files if not f.is_file()]
    if not c_files or missing:
        raise FMUBuildError(f"{source_dir}: missing C sources {missing or ['sources/*.c']}")
    return identifier, c_files


def _out_path(source_dir: Path, identifier: str, out: Path | None) -> Path:
    return Path(out) if out is not None else source_dir.parent / f"{identifier}.fmu"


def _packed_files(source_dir: Path) -> dict[str, Path]:
    """Archive name -> file for everything an FMU carries besides its binary (sorted, so hashes are stable)."""
    files = {"modelDescription.xml": source_dir / "modelDescription.xml"}
    files.update({f"sources/{h.name}": h for h in sorted(FMI_INCLUDE.glob("*.h"))})
    files.update({f"sources/{f.name}": f for f in sorted(FMI_COMMON.glob("*.[ch]"))})
    for folder in ("sources", "resources"):
        for f in sorted((source_dir / folder).rglob("*")):
            if f.is_file() and "__pycache__" not in f.parts:
                files[f"{folder}/{f.relative_to(source_dir / folder).as_posix()}"] = f
    files.pop(HASH_ENTRY, None)
    return dict(sorted(files.items()))


def _digest(files: Mapping[str, Path]) -> str:
    """Content hash of the packed files, the build flags and the platform."""
    h = hashlib.sha256(repr((CFLAGS, LIBS, fmpy.platform)).encode())
    for name, path in files.items():
        h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def _stored_hash(fmu: Path) -> str | None:
    try:
        with zipfile.ZipFile(fmu) as zf:
            return zf.read(HASH_ENTRY).decode().strip()
    except (OSError, KeyError, zipfile.BadZipFile):
        return None


def _compile(source_dir: Path, c_files: list[Path], library: Path) -> None:
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise FMUBuildError(f"no C compiler {cc!r} on PATH (install one or set CC) to build {source_dir}")
    cmd = [cc, *CFLAGS, "-I", str(source_dir / "sources"), "-I", str(FMI_COMMON), "-I", str(FMI_INCLUDE),
           *map(str, c_files), "-o", str(library), *LIBS]
    result = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=300)
    if result.returncode != 0:
        raise FMUBuildError(f"compiling {source_dir} failed (exit {result.returncode}): {' '.join(cmd)}\n"
                            f"{result.stderr.strip() or result.stdout.strip()}")


def _write_zip_atomically(out: Path, files: Mapping[str, Path], texts: Mapping[str, str]) -> None:
    """Zip into a temporary file beside `out`, then rename it over `out` (readers never see a partial FMU)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            with zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as zf:
                # fixed member times and order: the same sources give the same FMU bytes (reproducible builds)
                members = {**{n: p.read_bytes() for n, p in files.items()}, **{n: t.encode() for n, t in texts.items()}}
                for name in sorted(members):
                    info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
                    info.compress_type = zipfile.ZIP_DEFLATED
                    info.external_attr = 0o644 << 16
                    zf.writestr(info, members[name])
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


# ------------------------------------------------------------------------------------------------- checking


def check_fmu(path: Path, required: Iterable[str] = REQUIRED_SIGNALS,
              mapping: Mapping[str, str] | None = None) -> list[str]:
    """Problems of the FMU at `path` for use as a plant; an empty list means it is usable.

    Checks: a zip with a modelDescription.xml, FMI 2.0, co-simulation, fmpy's validation (schema, variable names,
    ModelStructure, start values, units), a binary for this platform, the `required` signals present (through
    `mapping`) with inputs of causality input and outputs of causality output; the pose X, Y, psi if present."""
    path = Path(path)
    problems, md = _inspect(path)
    if md is None or md.fmiVersion != "2.0":
        return problems
    problems += [f"modelDescription.xml: {p}" for p in validate_fmu(str(path))]
    variables = {v.name: v for v in md.modelVariables}
    mapping = dict(mapping or {})
    for sig in dict.fromkeys([*required, *POSE_NAMES]):
        name = mapping.get(sig, sig)
        var = variables.get(name)
        if var is None:
            if sig in required:
                problems.append(f"required variable {name!r} (bench signal {sig!r}) is missing")
            continue
        want = "input" if sig in INPUT_NAMES else "output"
        if var.causality != want:
            problems.append(f"variable {name!r} (bench signal {sig!r}) has causality {var.causality!r}, "
                            f"expected {want!r}")
        if var.type != "Real":
            problems.append(f"variable {name!r} (bench signal {sig!r}) is {var.type}, expected Real")
    return problems


def _inspect(path: Path) -> tuple[list[str], ModelDescription | None]:
    """Structural problems (file, zip, model description, FMI version, interface, binary) and the description."""
    if not path.is_file():
        return ["no such file"], None
    if not zipfile.is_zipfile(path):
        return ["not an FMU: not a zip file"], None
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
    if "modelDescription.xml" not in names:
        return ["not an FMU: no modelDescription.xml in the zip"], None
    try:
        md = fmpy.read_model_description(str(path), validate=False)
    except Exception as exc:  # noqa: BLE001 (fmpy raises plain Exception)
        return [f"cannot read modelDescription.xml: {exc}"], None
    if md.fmiVersion != "2.0":
        note = " (FMI 3 FMUs are not supported yet)" if md.fmiVersion.startswith("3") else ""
        return [f"FMI version {md.fmiVersion}: the bench runs FMI 2.0 co-simulation FMUs{note}"], md
    if md.coSimulation is None:
        return ["no co-simulation interface (model exchange only): the bench needs FMI 2.0 co-simulation"], md
    library = f"binaries/{fmpy.platform}/{md.coSimulation.modelIdentifier}{fmpy.sharedLibraryExtension}"
    if library not in names:
        found = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
        return [f"no binary for this platform: {library} is missing (binaries for: {found or 'none'})"], md
    return [], md


# ------------------------------------------------------------------------------------------------- running

_LOGS: dict[int, deque[str]] = {}
"""Messages with status >= warning of each live FMUPlant, keyed by its componentEnvironment."""
_KEYS = itertools.count(1)


def _log_message(env: int | None, instance: bytes, status: int, category: bytes, message: bytes) -> None:
    """The one ctypes logger (fmpy's native proxy formats the message first and keeps a single target)."""
    log = _LOGS.get(env or 0)
    if log is None:  # an FMU instantiated by fmpy itself: print as fmpy does
        printLogMessage(env, instance, status, category, message)
        return
    text = (message or b"").decode("utf-8", "replace")
    label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
    _log.debug("%s [%s] %s: %s", (instance or b"").decode("utf-8", "replace"), label,
               (category or b"").decode("utf-8", "replace"), text)
    if status >= _FMI_WARNING:
        log.append(text)


def _closed(*_: object) -> int:
    """Stands in for the FMI functions of a closed plant (calling into an unloaded library would crash)."""
    raise SimulationError("the FMU plant is closed")


_LOGGER = fmi2CallbackLoggerTYPE(_log_message)
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)


class FMUPlant:
    """An FMI 2.0 co-simulation FMU as the bench's plant (same interface as `BarcPlant`).

    path: the .fmu; mapping: bench name -> FMU variable name (see the module docstring); parameters: FMU
    parameter values by bench name, applied at every reset; initial: the initial state by bench state name
    (`vx, vy, omega, X, Y, psi`, the rest keep the FMU's start values). Bad FMUs, names or values raise
    `InputError` naming the FMU file; failures while running raise `SimulationError` with the FMU's messages.
    The FMU is extracted once into a private temporary folder, removed by `close()` (or the context manager)."""

    def __init__(self, path: str | Path, mapping: Mapping[str, str] | None = None,
                 parameters: Mapping[str, float] | None = None, initial: Mapping[str, float] | None = None):
        self.path = Path(path)
        problems, md = _inspect(self.path)
        if problems:
            raise InputError("; ".join(problems), file=str(self.path))
        self.model_description: ModelDescription = md
        self._vars = {v.name: v for v in md.modelVariables}
        self._mapping = dict(mapping or {})
        self._parameters = {k: self._number(v, f"parameters.{k}") for k, v in (parameters or {}).items()}
        unknown = set(self._mapping) - set(SIGNALS) - {f"{s}0" for s in INITIAL_KEYS} - set(self._parameters)
        if unknown:
            raise InputError(f"mapping key(s) {sorted(unknown)} are not bench signals ({', '.join(SIGNALS)}), "
                             f"initial-state names (vx0, ...) or given parameters", file=str(self.path))
        self._in_vr = (fmi2ValueReference * 2)(*(self._variable(s, ("input",)).valueReference for s in INPUT_NAMES))
        outs = [(s, self._variable(s, ("output",), optional=s in POSE_NAMES)) for s in STATE]
        self._out_names = tuple(s for s, v in outs if v is not None)
        self._out_vr = (fmi2ValueReference * len(self._out_names))(*(v.valueReference for _, v in outs if v))
        self._y = (fmi2Real * len(self._out_names))()
        self._u = (fmi2Real * 2)()
        self._nan = {s: float("nan") for s in STATE}
        self._param_vr = [self._variable(k, ("parameter", "input")).valueReference for k in self._parameters]
        self._start_vr, self._start_values = self._starts(initial or {})
        self._states: list[fmi2FMUstate] = []  # unserializable FMU states handed out, freed by close()
        self._messages: deque[str] = deque(maxlen=20)
        self._key = next(_KEYS)
        self._slave: FMU2Slave | None = None
        self._dir = tempfile.mkdtemp(prefix="testbench-fmu-")
        self._cleanup = weakref.finalize(self, shutil.rmtree, self._dir, True)
        try:
            self._open()
            self._start()
        except SimulationError as exc:
            self.close()
            raise InputError(str(exc).removeprefix(f"{self.path.name}: "), file=str(self.path)) from None
        except BaseException:
            self.close()
            raise

    # --- the plant interface

    def reset(self, initial: Mapping[str, float] | None = None) -> None:
        """Back to the initial state (a new `initial` replaces the previous one), time 0: fmi2Reset + init."""
        if initial is not None:
            self._start_vr, self._start_values = self._starts(initial)
        slave = self._live()
        with self._calling("fmi2Reset"):
            slave.reset()
        self._start()

    def do_step(self, t: float, h: float, u: np.ndarray) -> None:
        """Hold u = [delta, a] over [t, t + h] (one setReal, one doStep, one getReal)."""
        c = self._component
        self._u[0], self._u[1] = u[0], u[1]
        status = self._set_real(c, self._in_vr, 2, self._u)
        if status > _FMI_WARNING:
            self._raise("fmi2SetReal", status, f"u={list(self._u)} at t={t:.4f}")
        status = self._do_step(c, t, h, 1)
        if status > _FMI_WARNING:
            self._raise("fmi2DoStep", status, f"t={t:.4f}, h={h:g}")
        self._read_outputs()

    def outputs(self) -> dict[str, float]:
        """vx, vy, omega, X, Y, psi after the last step (NaN for signals the FMU lacks)."""
        out = dict(self._nan)
        out.update(zip(self._out_names, self._y))
        return out

    def get_state(self) -> bytes | fmi2FMUstate:
        """A snapshot of the FMU (serialized bytes if the FMU can serialize, else a handle valid until close)."""
        slave, cs = self._live(), self.model_description.coSimulation
        if not cs.canGetAndSetFMUstate:
            raise SimulationError(f"{self.path.name}: the FMU cannot save its state (canGetAndSetFMUstate false)")
        with self._calling("fmi2GetFMUstate"):
            state = slave.getFMUstate()
        if not cs.canSerializeFMUstate:
            self._states.append(state)
            return state
        try:
            with self._calling("fmi2SerializeFMUstate"):
                return slave.serializeFMUstate(state)
        finally:
            with self._calling("fmi2FreeFMUstate"):
                slave.freeFMUstate(state)

    def set_state(self, state: bytes | fmi2FMUstate) -> None:
        """Restore a snapshot of `get_state` (outputs and time included)."""
        slave = self._live()
        if isinstance(state, bytes):
            with self._calling("fmi2DeSerializeFMUstate"):
                handle = slave.deSerializeFMUstate(state)
            try:
                with self._calling("fmi2SetFMUstate"):
                    slave.setFMUstate(handle)
            finally:
                with self._calling("fmi2FreeFMUstate"):
                    slave.freeFMUstate(handle)
        else:
            with self._calling("fmi2SetFMUstate"):
                slave.setFMUstate(state)
        self._read_outputs()

    def close(self) -> None:
        """Free the instance, unload the library and remove the extracted files (idempotent)."""
        slave, self._slave = self._slave, None
        self._set_real = self._do_step = self._get_real = _closed  # the library is about to be unloaded
        if slave is not None and slave.component is not None:
            for state in self._states:
                with contextlib.suppress(FMICallException):
                    slave.freeFMUstate(state)
            self._states.clear()
            slave.freeInstance()
        elif slave is not None:
            slave.freeLibrary()
        _LOGS.pop(self._key, None)
        self._cleanup()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- helpers

    def _open(self) -> None:
        """Extract the FMU, load its library and instantiate it with our logger."""
        with zipfile.ZipFile(self.path) as zf:
            bad = [n for n in zf.namelist() if ".." in PurePosixPath(n).parts]
        if bad:
            raise InputError(f"unsafe path(s) in the FMU: {bad}", file=str(self.path))
        cs = self.model_description.coSimulation
        try:
            fmpy.extract(str(self.path), self._dir)
            self._slave = FMU2Slave(guid=self.model_description.guid, unzipDirectory=self._dir,
                                    modelIdentifier=cs.modelIdentifier, instanceName=self.path.stem)
        except Exception as exc:  # noqa: BLE001 (fmpy raises plain Exception)
            raise InputError(f"cannot load the FMU: {exc}", file=str(self.path)) from None
        dll = self._slave.dll  # the ctypes functions fmpy configured (argtypes set): the per-step fast path
        self._set_real, self._do_step, self._get_real = dll.fmi2SetReal, dll.fmi2DoStep, dll.fmi2GetReal
        self._callbacks = fmi2CallbackFunctions(logger=_LOGGER, allocateMemory=_ALLOCATE, freeMemory=_FREE,
                                                componentEnvironment=self._key)
        addLoggerProxy(ctypes.byref(self._callbacks))  # re-installs our logger as the proxy's target
        _LOGS[self._key] = self._messages
        try:
            self._slave.instantiate(callbacks=self._callbacks)
        except Exception:  # noqa: BLE001 (fmpy raises plain Exception)
            raise InputError(f"fmi2Instantiate failed: {self._take_messages() or 'no message from the FMU'}",
                             file=str(self.path)) from None
        self._component = self._slave.component

    def _start(self) -> None:
        """Set parameters and initial state, initialize at t = 0 and read the outputs."""
        slave, vr = self._live(), self._param_vr + self._start_vr
        if vr:
            values = list(self._parameters.values()) + self._start_values
            with self._calling("fmi2SetReal"):
                slave.setReal(vr, values)
        with self._calling("fmi2SetupExperiment"):
            slave.setupExperiment(startTime=0.0)
        with self._calling("fmi2EnterInitializationMode"):
            slave.enterInitializationMode()
        with self._calling("fmi2ExitInitializationMode"):
            slave.exitInitializationMode()
        self._read_outputs()

    def _live(self) -> FMU2Slave:
        if self._slave is None:
            raise SimulationError(f"{self.path.name}: the FMU plant is closed")
        return self._slave

    def _read_outputs(self) -> None:
        status = self._get_real(self._component, self._out_vr, len(self._y), self._y)
        if status > _FMI_WARNING:
            self._raise("fmi2GetReal", status, "")

    def _starts(self, initial: Mapping[str, float]) -> tuple[list[int], list[float]]:
        """Value references and values of the FMU start variables for `initial` (bench state names)."""
        unknown = set(initial) - set(INITIAL_KEYS)
        if unknown:
            raise InputError(f"unknown initial state(s) {sorted(unknown)}; allowed: {', '.join(INITIAL_KEYS)}",
                             file=str(self.path))
        vr, values = [], []
        for state, value in initial.items():
            value = self._number(value, f"initial.{state}")
            var = self._variable(f"{state}0", ("parameter",), optional=state in POSE_NAMES)
            if var is None and state in self._out_names:
                raise InputError(f"the FMU has output {state!r} but no start parameter "
                                 f"{self._mapping.get(state + '0', state + '0')!r}", file=str(self.path))
            if var is not None:
                vr.append(var.valueReference)
                values.append(value)
        return vr, values

    def _variable(self, key: str, causalities: tuple[str, ...], optional: bool = False):
        """The FMU variable for bench name `key` (through the mapping); None if optional, absent and unmapped."""
        name = self._mapping.get(key, key)
        var = self._vars.get(name)
        if var is None:
            if optional and key not in self._mapping:
                return None
            raise InputError(f"the FMU has no variable {name!r} (for {key!r})", file=str(self.path))
        if var.causality not in causalities or var.type != "Real":
            raise InputError(f"variable {name!r} (for {key!r}) is a {var.type} {var.causality}, expected a Real "
                             f"{' or '.join(causalities)}", file=str(self.path))
        return var

    def _number(self, value: object, key: str) -> float:
        try:
            return float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise InputError(f"{value!r} is not a number", file=str(self.path), key=key) from None

    @contextlib.contextmanager
    def _calling(self, function: str) -> Iterator[None]:
        """Turn fmpy's FMICallException of `function` into a SimulationError with the FMU's messages."""
        try:
            yield
        except FMICallException as exc:
            self._raise(function, exc.status, "")

    def _raise(self, function: str, status: int, where: str) -> None:
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        at = f" ({where})" if where else ""
        raise SimulationError(f"{self.path.name}: {function} failed with status {label}{at}: "
                              f"{self._take_messages() or 'no message from the FMU'}") from None

    def _take_messages(self) -> str:
        text = " | ".join(self._messages)
        self._messages.clear()
        return text
