"""`FMUPlant`: an FMU as the bench's plant (FMI 2.0 or 3.0; co-simulation, or model exchange integrated by the
master), over `testbench.plant.fmi.FMUInstance`.

Same interface as `testbench.plant.barc.BarcPlant` (`reset`, `do_step`, `outputs`) plus FMU state save/restore
where the FMU can. A co-simulation step costs one set, one doStep and one get through ctypes; a model-exchange
step integrates the FMU's state over the step (`testbench.plant.solver`). Any FMU error raises
`SimulationError` with the FMU's logged messages. Names follow the mapping convention of
`testbench.plant.check`.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Self

import numpy as np
from fmpy.fmi2 import fmi2Real, fmi2ValueReference

from testbench.envelope import INPUT_NAMES, POSE_NAMES
from testbench.errors import InputError, SimulationError
from testbench.plant.barc import STATE
from testbench.plant.check import SIGNALS, inspect_fmu
from testbench.plant.fmi import MODEL_EXCHANGE, FMUInstance
from testbench.plant.solver import ModelExchange, SolverSettings
from testbench.plant.variables import problem, shared_target

INITIAL_KEYS = STATE
"""Names in `initial` (the plant outputs); the FMU start variable of `s` is `mapping.get(s + "0", s + "0")`."""


class FMUPlant:
    """An FMU as the bench's plant (same interface as `BarcPlant`).

    path: the .fmu; mapping: bench name -> FMU variable name (see `testbench.plant.check`); parameters: FMU
    parameter values by bench name, applied at every reset; initial: the initial state by bench state name
    (`vx, vy, omega, X, Y, psi`, the rest keep the FMU's start values); interface: `co-simulation` or
    `model-exchange` (None: co-simulation where the FMU has it); solver: how the master integrates a
    model-exchange FMU (default `SolverSettings()`). Bad FMUs, names or values raise `InputError` naming the
    FMU file; failures while running raise `SimulationError` with the FMU's messages. The FMU is extracted once
    into a private temporary folder, removed by `close()` (or the context manager)."""

    def __init__(self, path: str | Path, mapping: Mapping[str, str] | None = None,
                 parameters: Mapping[str, float] | None = None, initial: Mapping[str, float] | None = None,
                 interface: str | None = None, solver: SolverSettings | None = None):
        self.path = Path(path)
        found = inspect_fmu(self.path, interface)
        if found.problems:
            raise InputError("; ".join(found.problems), file=str(self.path))
        self.model_description, self.interface = found.usable()
        if solver is not None and self.interface != MODEL_EXCHANGE:
            raise InputError("solver settings apply to model exchange only (interface: model-exchange)",
                             file=str(self.path))
        self.solver = solver or SolverSettings()
        self._vars = {v.name: v for v in self.model_description.modelVariables}
        self._mapping = dict(mapping or {})
        self._parameters = {k: self._number(v, f"parameters.{k}") for k, v in (parameters or {}).items()}
        unknown = set(self._mapping) - set(SIGNALS) - {f"{s}0" for s in INITIAL_KEYS} - set(self._parameters)
        if unknown:
            raise InputError(f"mapping key(s) {sorted(unknown)} are not bench signals ({', '.join(SIGNALS)}), "
                             f"initial-state names (vx0, ...) or given parameters", file=str(self.path),
                             key=f"mapping.{sorted(unknown)[0]}")
        self._in_vr = (fmi2ValueReference * 2)(*(self._variable(s, "input").valueReference for s in INPUT_NAMES))
        outs = [(s, self._variable(s, "output", optional=s in POSE_NAMES)) for s in STATE]
        self._out_names = tuple(s for s, v in outs if v is not None)
        self._out_vr = (fmi2ValueReference * len(self._out_names))(*(v.valueReference for _, v in outs if v))
        self._y = (fmi2Real * len(self._out_names))()
        self._u = (fmi2Real * 2)()
        self._nan = {s: float("nan") for s in STATE}
        self._param_vr = [self._variable(k, "parameter", key=f"parameters.{k}").valueReference
                          for k in self._parameters]
        self._start_vr, self._start_values = self._starts(initial or {})
        self._me: ModelExchange | None = None
        self._fmu = FMUInstance(self.path, self.model_description, self.interface, self.path.stem)
        try:
            self._start()
        except SimulationError as exc:
            self.close()
            raise InputError(str(exc).removeprefix(f"{self.path.name}: "), file=str(self.path)) from None
        except BaseException:
            self.close()
            raise

    # --- the plant interface

    def reset(self, initial: Mapping[str, float] | None = None) -> None:
        """Back to the initial state (a new `initial` replaces the previous one), time 0: reset + initialize."""
        if initial is not None:
            self._start_vr, self._start_values = self._starts(initial)
        self._fmu.reset()
        self._start()

    def do_step(self, t: float, h: float, u: np.ndarray) -> None:
        """Hold u = [delta, a] over [t, t + h]: one step of a co-simulation FMU, or the master's integration of a
        model-exchange one; then read the outputs."""
        fmu = self._fmu
        self._u[0], self._u[1] = u[0], u[1]
        fmu.set_reals(self._in_vr, self._u, 2, t)
        if self._me is None:
            fmu.do_step(t, h)
        else:
            self._me.advance(t, h)
        fmu.get_reals(self._out_vr, self._y, len(self._y))

    def outputs(self) -> dict[str, float]:
        """vx, vy, omega, X, Y, psi after the last step (NaN for signals the FMU lacks)."""
        out = dict(self._nan)
        out.update(zip(self._out_names, self._y))
        return out

    def get_state(self) -> Any:
        """A snapshot of the FMU (serialized bytes if the FMU can serialize, else a handle valid until close)."""
        return self._fmu.get_state()

    def set_state(self, state: Any) -> None:
        """Restore a snapshot of `get_state` (outputs and time included)."""
        self._fmu.set_state(state)
        if self._me is not None:
            self._me.resync()
        self._fmu.get_reals(self._out_vr, self._y, len(self._y))

    def close(self) -> None:
        """Free the instance, unload the library and remove the extracted files (idempotent)."""
        fmu = getattr(self, "_fmu", None)
        if fmu is not None:
            fmu.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- helpers

    def _start(self) -> None:
        """Set parameters and initial state, initialize at t = 0 and read the outputs."""
        vr = self._param_vr + self._start_vr
        values = list(self._parameters.values()) + self._start_values
        next_event = self._fmu.initialize((fmi2ValueReference * len(vr))(*vr), (fmi2Real * len(vr))(*values),
                                          len(vr))
        if self.interface == MODEL_EXCHANGE:
            self._me = ModelExchange(self._fmu, self.solver, next_event)
        self._fmu.get_reals(self._out_vr, self._y, len(self._y))

    def _starts(self, initial: Mapping[str, float]) -> tuple[list[int], list[float]]:
        """Value references and values of the FMU start variables for `initial` (bench state names)."""
        unknown = set(initial) - set(INITIAL_KEYS)
        if unknown:
            raise InputError(f"unknown initial state(s) {sorted(unknown)}; allowed: {', '.join(INITIAL_KEYS)}",
                             file=str(self.path), key=f"initial.{sorted(unknown)[0]}")
        vr, values = [], []
        for state, value in initial.items():
            value = self._number(value, f"initial.{state}")
            var = self._variable(f"{state}0", "start", optional=state in POSE_NAMES, key=f"initial.{state}")
            if var is None and state in self._out_names:
                raise InputError(f"the FMU has output {state!r} but no start parameter "
                                 f"{self._mapping.get(state + '0', state + '0')!r}", file=str(self.path),
                                 key=f"initial.{state}")
            if var is not None:
                vr.append(var.valueReference)
                values.append(value)
        self._one_writer(initial)
        return vr, values

    def _variable(self, name: str, role: str, optional: bool = False, key: str | None = None) -> Any:
        """The FMU variable for bench name `name` (through the mapping) in `role` (`testbench.plant.variables`);
        None if optional, absent and unmapped. Errors are located at `key` (relative to `plant`), else at the
        mapping entry that named the variable."""
        target = self._mapping.get(name, name)
        key = key or (f"mapping.{name}" if name in self._mapping else None)
        var = self._vars.get(target)
        if var is None:
            if optional and name not in self._mapping:
                return None
            raise InputError(f"the FMU has no variable {target!r} (for {name!r})", file=str(self.path), key=key)
        why = problem(self.model_description, var, role, self.interface)
        if why is not None:
            raise InputError(why + (f" (for {name!r})" if target != name else ""), file=str(self.path), key=key)
        return var

    def _one_writer(self, initial: Mapping[str, float]) -> None:
        """Each FMU variable the plant writes (inputs, parameters, initial-state starts) written by one name."""
        m = self._mapping
        inputs = sorted(INPUT_NAMES, key=lambda s: s in m)  # a same-named input first: the error names the mapping
        clash = shared_target([*((f"mapping.{s}", m.get(s, s)) for s in inputs),
                               *((f"parameters.{k}", m.get(k, k)) for k in self._parameters),
                               *((f"initial.{s}", m.get(f"{s}0", f"{s}0")) for s in initial)])
        if clash is not None:
            raise InputError(clash[1], file=str(self.path), key=clash[0])

    def _number(self, value: object, key: str) -> float:
        try:
            return float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise InputError(f"{value!r} is not a number", file=str(self.path), key=key) from None
