"""`FMUPlant`: an FMI 2.0 co-simulation FMU as the bench's plant, over fmpy's low-level `FMU2Slave`.

Same interface as `testbench.plant.barc.BarcPlant` (`reset`, `do_step`, `outputs`) plus FMU state
save/restore. A step costs one fmi2SetReal, one fmi2DoStep and one fmi2GetReal through ctypes; any FMU error
raises `SimulationError` with the FMU's logged messages. Names follow the mapping convention of
`testbench.plant.check`.

FMU log messages: fmpy's native logger proxy formats each message and forwards it to one ctypes callback;
ours routes it, by the instance's componentEnvironment, to the deque of the plant that made it (`_LOGS`).
"""
from __future__ import annotations

import contextlib
import ctypes
import itertools
import logging
import shutil
import tempfile
import weakref
import zipfile
from collections import deque
from collections.abc import Iterator, Mapping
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

from testbench.envelope import INPUT_NAMES, POSE_NAMES
from testbench.errors import InputError, SimulationError
from testbench.plant.barc import STATE
from testbench.plant.check import SIGNALS, inspect_fmu

INITIAL_KEYS = STATE
"""Names in `initial` (the plant outputs); the FMU start variable of `s` is `mapping.get(s + "0", s + "0")`."""

_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_FMI_WARNING = 1
_log = logging.getLogger(__name__)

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
        problems, md = inspect_fmu(self.path)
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
