"""One FMU instance through fmpy: FMI 2.0 or 3.0, co-simulation or model exchange, errors with the FMU's words.

What the plant (`fmuplant.py`) and the FMU blocks (`controller/fmu.py`, `estimator/fmu.py`) share: extracting an
FMU into a private folder, loading fmpy's FMU2Slave / FMU2Model / FMU3Slave / FMU3Model, instantiating it with a
logger that keeps its messages, initializing it, and the per-step calls through ctypes (fmpy's configured
functions, called directly: one C call per operation). Any status worse than warning raises `SimulationError`
with the function, the status and the FMU's logged messages; problems while opening raise `InputError` naming
the FMU file.

FMU log messages: FMI 2.0 loggers are variadic, so fmpy's native logger proxy formats each message and forwards it
to one ctypes callback; ours routes it, by the instance's componentEnvironment, to the instance that made it
(`_LOGS`). FMI 3.0 loggers take the formatted text: each instance gets its own callback.
"""
from __future__ import annotations

import contextlib
import ctypes
import itertools
import logging
import shutil
import signal
import subprocess
import sys
import tempfile
import weakref
import zipfile
from collections import deque
from collections.abc import Iterator
from pathlib import Path, PurePosixPath
from typing import Any, Self

import fmpy
from fmpy.fmi1 import FMICallException, printLogMessage
from fmpy.fmi2 import (FMU2Model, FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
from fmpy.fmi3 import FMU3Model, FMU3Slave, fmi3Boolean, fmi3Float64
from fmpy.logging import addLoggerProxy
from fmpy.model_description import ModelDescription

from testbench.errors import InputError, SimulationError

CO_SIMULATION = "co-simulation"
MODEL_EXCHANGE = "model-exchange"
INTERFACES = (CO_SIMULATION, MODEL_EXCHANGE)

_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_FMI_WARNING = 1
_log = logging.getLogger(__name__)

_LOGS: dict[int, deque[str]] = {}
"""Messages with status >= warning of each live FMI 2.0 instance, keyed by its componentEnvironment."""
_KEYS = itertools.count(1)


def _record(log: deque[str], instance: str, status: int, category: bytes | None, message: bytes | None) -> None:
    text = (message or b"").decode("utf-8", "replace")
    label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
    _log.debug("%s [%s] %s: %s", instance, label, (category or b"").decode("utf-8", "replace"), text)
    if status >= _FMI_WARNING:
        log.append(text)


def _log_fmi2(env: int | None, instance: bytes, status: int, category: bytes, message: bytes) -> None:
    """The one FMI 2.0 ctypes logger (fmpy's native proxy formats the message first and keeps a single target)."""
    log = _LOGS.get(env or 0)
    if log is None:  # an FMU instantiated by fmpy itself: print as fmpy does
        printLogMessage(env, instance, status, category, message)
        return
    _record(log, (instance or b"").decode("utf-8", "replace"), status, category, message)


_LOGGER = fmi2CallbackLoggerTYPE(_log_fmi2)
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)


_PROBE = """
import ctypes, pathlib, sys, tempfile, zipfile
fmu, member = sys.argv[1], sys.argv[2]
folder = member.rsplit("/", 1)[0] + "/"
with tempfile.TemporaryDirectory() as tmp, zipfile.ZipFile(fmu) as zf:
    zf.extractall(tmp, [n for n in zf.namelist() if n.startswith(folder) and ".." not in n])
    library = str(pathlib.Path(tmp, member))
    try:
        ctypes.CDLL(library)
    except OSError as exc:
        print(str(exc).replace(library + ": ", ""), file=sys.stderr)
        sys.exit(3)
"""
"""Load an FMU's shared library (with the other files of its binaries folder, which it may link to) and exit."""
PROBE_TIMEOUT = 60.0
_PROBED: dict[tuple[str, int, int, int, int], str | None] = {}
"""Probe outcomes by library and FMU file (device, inode, size, mtime): each is loaded in a child once per
process."""


def library_problem(path: Path, member: str) -> str | None:
    """Why the FMU's shared library `member` cannot be loaded (None: it loads). Found in a child process first:
    a corrupt or foreign binary can kill the process that maps it (a truncated one with a bus error) before any
    error can be reported, and that process must not be the bench's."""
    stat = path.stat()
    key = (member, stat.st_dev, stat.st_ino, stat.st_size, stat.st_mtime_ns)
    if key not in _PROBED:
        _PROBED[key] = _probe(path, member)
    return _PROBED[key]


def _probe(path: Path, member: str) -> str | None:
    try:
        done = subprocess.run([sys.executable, "-I", "-S", "-c", _PROBE, str(path), member], capture_output=True,
                              text=True, timeout=PROBE_TIMEOUT)
    except subprocess.TimeoutExpired:
        return f"loading it did not finish within {PROBE_TIMEOUT:g} s"
    if done.returncode == 0:
        return None
    if done.returncode < 0:
        name = signal.Signals(-done.returncode).name
        return f"loading it crashed the process that tried ({name}): the file is corrupt or not a library for " \
               f"this system"
    return done.stderr.strip().splitlines()[-1] if done.stderr.strip() else f"exit status {done.returncode}"


def _closed(*_: object) -> int:
    """Stands in for the FMI functions of a closed instance (calling into an unloaded library would crash)."""
    raise SimulationError("the FMU is closed")


def interfaces(md: ModelDescription) -> tuple[str, ...]:
    """The interfaces an FMU declares, co-simulation first."""
    return tuple(name for name, element in ((CO_SIMULATION, md.coSimulation), (MODEL_EXCHANGE, md.modelExchange))
                 if element is not None)


def binary_path(md: ModelDescription, interface: str) -> str:
    """The archive path of the shared library for this platform (FMI 2.0: binaries/linux64, 3.0: x86_64-linux)."""
    element = md.coSimulation if interface == CO_SIMULATION else md.modelExchange
    platform = fmpy.platform if md.fmiVersion == "2.0" else fmpy.platform_tuple
    return f"binaries/{platform}/{element.modelIdentifier}{fmpy.sharedLibraryExtension}"


class FMUInstance:
    """An instantiated FMU. `interface`: CO_SIMULATION or MODEL_EXCHANGE (the FMU must declare it).

    Real values go through `set_reals` / `get_reals` with ctypes arrays of value references and values (FMI 2.0
    Real, FMI 3.0 Float64). `initialize(vr, values)` sets start values, initializes at t = 0 and, for model
    exchange, runs the initial event iteration and enters continuous-time mode. Close it (or use it as a context
    manager): the library is unloaded and the extracted files removed."""

    def __init__(self, path: Path, md: ModelDescription, interface: str, name: str):
        if interface not in interfaces(md):
            raise InputError(f"the FMU has no {interface} interface (it has: {', '.join(interfaces(md))})",
                             file=str(path))
        self.path, self.md, self.interface = path, md, interface
        self.version = 3 if md.fmiVersion.startswith("3") else 2
        self.element = md.coSimulation if interface == CO_SIMULATION else md.modelExchange
        self.nx = md.numberOfContinuousStates if interface == MODEL_EXCHANGE else 0
        self.nz = md.numberOfEventIndicators if interface == MODEL_EXCHANGE else 0
        self._messages: deque[str] = deque(maxlen=20)
        self._key = next(_KEYS)
        self._fmu: Any = None
        self._states: list[Any] = []  # unserializable FMU states handed out, freed by close()
        self._dir = tempfile.mkdtemp(prefix="testbench-fmu-")
        self._cleanup = weakref.finalize(self, shutil.rmtree, self._dir, True)
        try:
            self._open(name)
        except BaseException:
            self.close()
            raise

    # --- values and steps (the per-step fast path)

    def set_reals(self, vr: ctypes.Array, values: ctypes.Array, n: int, t: float | None = None) -> None:
        """Set n Real values (at time t, for the message should it fail)."""
        status = self._set(self._c, vr, n, values, n) if self.version == 3 else self._set(self._c, vr, n, values)
        if status > _FMI_WARNING:
            at = "" if t is None else f" at t={t:.4f}"
            self._raise(self._names[0], status, f"values {list(values)[:n]}{at}")

    def get_reals(self, vr: ctypes.Array, out: ctypes.Array, n: int) -> None:
        status = self._get(self._c, vr, n, out, n) if self.version == 3 else self._get(self._c, vr, n, out)
        if status > _FMI_WARNING:
            self._raise(self._names[1], status, "")

    def do_step(self, t: float, h: float) -> None:
        """Co-simulation: one communication step from t to t + h."""
        if self.version == 3:
            status = self._step(self._c, t, h, True, self._event, self._terminate, self._early, self._last)
            if status <= _FMI_WARNING and self._terminate_flag.value:
                raise SimulationError(f"{self.path.name}: fmi3DoStep asked to terminate the simulation at "
                                      f"t={self._last_time.value:.4f}: {self._take_messages() or 'no message'}")
        else:
            status = self._step(self._c, t, h, 1)
        if status > _FMI_WARNING:
            self._raise(self._names[2], status, f"t={t:.4f}, h={h:g}")

    # --- model exchange

    def set_time(self, t: float) -> None:
        status = self._set_time(self._c, t)
        if status > _FMI_WARNING:
            self._raise(f"fmi{self.version}SetTime", status, f"t={t:.6f}")

    def set_states(self, x: Any) -> None:
        """x: a ctypes pointer or array of nx doubles."""
        status = self._set_x(self._c, x, self.nx)
        if status > _FMI_WARNING:
            self._raise(f"fmi{self.version}SetContinuousStates", status, "")

    def get_states(self, x: Any) -> None:
        status = self._get_x(self._c, x, self.nx)
        if status > _FMI_WARNING:
            self._raise(f"fmi{self.version}GetContinuousStates", status, "")

    def derivatives(self, dx: Any) -> None:
        status = self._get_dx(self._c, dx, self.nx)
        if status > _FMI_WARNING:
            self._raise("fmi2GetDerivatives" if self.version == 2 else "fmi3GetContinuousStateDerivatives", status, "")

    def event_indicators(self, z: Any) -> None:
        status = self._get_z(self._c, z, self.nz)
        if status > _FMI_WARNING:
            self._raise(f"fmi{self.version}GetEventIndicators", status, "")

    def nominals(self, x: Any) -> None:
        with self._calling(f"fmi{self.version}GetNominalsOfContinuousStates"):
            self._fmu.getNominalsOfContinuousStates(x, self.nx)

    def completed_integrator_step(self) -> bool:
        """After an accepted integrator step: whether the FMU asks for an event (raises if it asks to stop)."""
        if not self.element.needsCompletedIntegratorStep:
            return False
        with self._calling(f"fmi{self.version}CompletedIntegratorStep"):
            enter_event, terminate = self._fmu.completedIntegratorStep()
        if terminate:
            raise SimulationError(f"{self.path.name}: the FMU asked to terminate the simulation: "
                                  f"{self._take_messages() or 'no message'}")
        return bool(enter_event)

    def handle_event(self) -> float | None:
        """Event mode, the discrete-state iteration, back to continuous-time mode; the next time event or None."""
        with self._calling(f"fmi{self.version}EnterEventMode"):
            self._fmu.enterEventMode()
        return self._event_iteration()

    # --- lifecycle

    def initialize(self, vr: ctypes.Array, values: ctypes.Array, n: int) -> float | None:
        """Set `n` start values, initialize at t = 0 and (model exchange) enter continuous-time mode; returns the
        first time event (model exchange) or None."""
        fmu = self._fmu
        if n:
            self.set_reals(vr, values, n)
        if self.version == 2:
            with self._calling("fmi2SetupExperiment"):
                fmu.setupExperiment(startTime=0.0)
            with self._calling("fmi2EnterInitializationMode"):
                fmu.enterInitializationMode()
        else:
            with self._calling("fmi3EnterInitializationMode"):
                fmu.enterInitializationMode(startTime=0.0)
        with self._calling(f"fmi{self.version}ExitInitializationMode"):
            fmu.exitInitializationMode()
        return self._event_iteration() if self.interface == MODEL_EXCHANGE else None

    def reset(self) -> None:
        with self._calling(f"fmi{self.version}Reset"):
            self._live().reset()

    def get_state(self) -> Any:
        """A snapshot (serialized bytes if the FMU can serialize, else a handle valid until close)."""
        fmu = self._live()
        if not self.element.canGetAndSetFMUstate:
            raise SimulationError(f"{self.path.name}: the FMU cannot save its state (canGetAndSetFMUState false)")
        v = self.version
        with self._calling(f"fmi{v}GetFMU{'State' if v == 3 else 'state'}"):
            state = fmu.getFMUState() if v == 3 else fmu.getFMUstate()
        if not self.element.canSerializeFMUstate:
            self._states.append(state)
            return state
        try:
            with self._calling(f"fmi{v}SerializeFMU{'State' if v == 3 else 'state'}"):
                return fmu.serializeFMUState(state) if v == 3 else fmu.serializeFMUstate(state)
        finally:
            self._free_state(state)

    def set_state(self, state: Any) -> None:
        fmu, v = self._live(), self.version
        handle = state
        if isinstance(state, bytes):
            with self._calling(f"fmi{v}DeserializeFMUState" if v == 3 else "fmi2DeSerializeFMUstate"):
                handle = fmu.deserializeFMUState(state) if v == 3 else fmu.deSerializeFMUstate(state)
        try:
            with self._calling(f"fmi{v}SetFMU{'State' if v == 3 else 'state'}"):
                fmu.setFMUState(handle) if v == 3 else fmu.setFMUstate(handle)
        finally:
            if handle is not state:
                self._free_state(handle)

    def close(self) -> None:
        """Free the instance, unload the library and remove the extracted files (idempotent)."""
        fmu, self._fmu = self._fmu, None
        # the library is about to be unloaded: the fast paths must not call into it any more
        self._set = self._get = self._step = self._set_time = self._set_x = self._get_x = _closed
        self._get_dx = self._get_z = _closed
        if fmu is not None and fmu.component is not None:
            for state in self._states:
                with contextlib.suppress(FMICallException):
                    fmu.freeFMUState(state) if self.version == 3 else fmu.freeFMUstate(state)
            self._states.clear()
            fmu.freeInstance()
        elif fmu is not None:
            fmu.freeLibrary()
        _LOGS.pop(self._key, None)
        self._cleanup()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- helpers

    def _open(self, name: str) -> None:
        with zipfile.ZipFile(self.path) as zf:
            bad = [n for n in zf.namelist() if ".." in PurePosixPath(n).parts]
        if bad:
            raise InputError(f"unsafe path(s) in the FMU: {bad}", file=str(self.path))
        md, v = self.md, self.version
        cls = {(2, CO_SIMULATION): FMU2Slave, (2, MODEL_EXCHANGE): FMU2Model, (3, CO_SIMULATION): FMU3Slave,
               (3, MODEL_EXCHANGE): FMU3Model}[(v, self.interface)]
        token = md.guid if v == 2 else (md.instantiationToken or md.guid)
        library = binary_path(md, self.interface)
        why = library_problem(self.path, library)
        if why is not None:
            raise InputError(f"cannot load the shared library {library}: {why}", file=str(self.path))
        try:
            fmpy.extract(str(self.path), self._dir)
            self._fmu = cls(guid=token, unzipDirectory=self._dir, modelIdentifier=self.element.modelIdentifier,
                            instanceName=name)
        except Exception as exc:  # noqa: BLE001 (fmpy raises plain Exception)
            raise InputError(f"cannot load the FMU: {exc}", file=str(self.path)) from None
        dll = self._fmu.dll  # the ctypes functions fmpy configured (argtypes set): the per-step fast path
        try:
            if v == 2:
                self._callbacks = fmi2CallbackFunctions(logger=_LOGGER, allocateMemory=_ALLOCATE, freeMemory=_FREE,
                                                        componentEnvironment=self._key)
                addLoggerProxy(ctypes.byref(self._callbacks))  # re-installs our logger as the proxy's target
                _LOGS[self._key] = self._messages
                self._fmu.instantiate(callbacks=self._callbacks)
            else:
                self._fmu.instantiate(logMessage=self._log_fmi3)
        except Exception:  # noqa: BLE001 (fmpy raises plain Exception)
            raise InputError(f"fmi{v}Instantiate failed: {self._take_messages() or 'no message from the FMU'}",
                             file=str(self.path)) from None
        self._c = self._fmu.component
        if v == 2:
            self._names = ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep")
            self._set, self._get = dll.fmi2SetReal, dll.fmi2GetReal
            self._step = dll.fmi2DoStep
        else:
            self._names = ("fmi3SetFloat64", "fmi3GetFloat64", "fmi3DoStep")
            self._set, self._get = dll.fmi3SetFloat64, dll.fmi3GetFloat64
            self._step = dll.fmi3DoStep
            self._flags = [fmi3Boolean() for _ in range(3)]
            self._terminate_flag, self._last_time = self._flags[1], fmi3Float64()
            self._event, self._terminate, self._early = (ctypes.byref(f) for f in self._flags)
            self._last = ctypes.byref(self._last_time)
        if self.interface == MODEL_EXCHANGE:
            self._set_time = getattr(dll, f"fmi{v}SetTime")
            self._set_x = getattr(dll, f"fmi{v}SetContinuousStates")
            self._get_x = getattr(dll, f"fmi{v}GetContinuousStates")
            self._get_dx = dll.fmi2GetDerivatives if v == 2 else dll.fmi3GetContinuousStateDerivatives
            self._get_z = getattr(dll, f"fmi{v}GetEventIndicators")

    def _log_fmi3(self, env: Any, status: int, category: bytes, message: bytes) -> None:
        _record(self._messages, self.path.name, status, category, message)

    def _event_iteration(self) -> float | None:
        """Update the discrete states until the FMU needs no more; enter continuous-time mode; the next time event."""
        fmu, v = self._fmu, self.version
        update = fmu.newDiscreteStates if v == 2 else fmu.updateDiscreteStates
        function = "fmi2NewDiscreteStates" if v == 2 else "fmi3UpdateDiscreteStates"
        for _ in range(1000):
            with self._calling(function):
                needed, terminate, _nominals, _values, defined, next_time = update()
            if terminate:
                raise SimulationError(f"{self.path.name}: the FMU asked to terminate the simulation in event mode: "
                                      f"{self._take_messages() or 'no message'}")
            if not needed:
                break
        else:
            raise SimulationError(f"{self.path.name}: the discrete states did not settle after 1000 iterations")
        with self._calling(f"fmi{v}EnterContinuousTimeMode"):
            fmu.enterContinuousTimeMode()
        return float(next_time) if defined else None

    def _free_state(self, state: Any) -> None:
        v = self.version
        with self._calling(f"fmi{v}FreeFMU{'State' if v == 3 else 'state'}"):
            self._fmu.freeFMUState(state) if v == 3 else self._fmu.freeFMUstate(state)

    def _live(self) -> Any:
        if self._fmu is None:
            raise SimulationError(f"{self.path.name}: the FMU is closed")
        return self._fmu

    @contextlib.contextmanager
    def _calling(self, function: str) -> Iterator[None]:
        """Turn fmpy's FMICallException of `function` into a SimulationError with the FMU's messages."""
        self._live()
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
