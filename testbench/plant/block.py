"""An FMU stepped at the loop step as a block: what the `fmu` controller and estimator share.

At each loop step t_k the block's inputs are set on the FMU, its outputs read (they may depend directly on the
inputs, as the FMI standard allows), then `doStep(t_k, h)` advances the FMU to the next loop step. So a
controller FMU whose outputs follow its inputs acts within the step, like a Python block; one whose outputs do
not (declared without dependencies on the inputs) answers a step late, as it would on any master. Co-simulation
FMUs only (FMI 2.0 or 3.0): a controller exported from a tool is a discrete-time system with its own solver.

Names: the scenario maps each block input and output (bench names, e.g. `vx_hat`, `vx_ref[2]`) to an FMU variable;
a name it does not map connects to the FMU variable of the same name if there is one and neither a mapping nor a
parameter names that variable. Each connection must suit its role (`testbench.plant.variables`: a scalar Real /
Float64 input, output or parameter), and one FMU variable has one writer: two mapped inputs, or an input and a
parameter, on one variable are refused.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fmpy.fmi2 import fmi2Real, fmi2ValueReference

from testbench.errors import InputError, SimulationError
from testbench.plant.check import inspect_fmu
from testbench.plant.fmi import CO_SIMULATION, FMUInstance
from testbench.plant.info import unknown_parameter
from testbench.plant.variables import problem, shared_target


@dataclass
class FMUBlockSettings:
    """An FMU as a block (scenario: `controller: {type: fmu, fmu: ..., inputs: ..., outputs: ...}`)."""

    fmu: str
    """A builtin FMU's name (e.g. PI_Controller), an .fmu file or an FMU source folder (relative to the scenario)."""
    inputs: dict[str, str] = field(default_factory=dict)
    """Block input -> FMU input variable (unmapped inputs connect to an FMU input of the same name, if any)."""
    outputs: dict[str, str] = field(default_factory=dict)
    """Block output -> FMU output variable (default: the same name)."""
    parameters: dict[str, float] = field(default_factory=dict)
    """FMU parameter values, applied at every reset."""


def resolve_fmu(spec: str, context: Any, where: str) -> Path:
    """The FMU file of a block's `fmu` setting: a builtin name, or a path (an .fmu, an FMU source folder, built
    into the cache) relative to the scenario file that wrote it; declared as a file the block reads."""
    from testbench.plant.build import is_builtin, plant_fmu

    try:
        path = plant_fmu(spec if is_builtin(spec) else (context.folder(f"{where}.fmu") / spec).resolve())
    except InputError as exc:
        raise InputError(str(exc), key=f"{where}.fmu") from None
    return context.read_file(path) if path.is_file() else path  # its content counts in the run's input hash


class SteppedFMU:
    """Opens the FMU, resolves the names and steps it: `step(values) -> outputs` once per loop step."""

    def __init__(self, path: Path, settings: FMUBlockSettings, inputs: Sequence[str], outputs: Sequence[str],
                 optional_outputs: Sequence[str], step: float, where: str):
        found = inspect_fmu(path, CO_SIMULATION)
        if found.problems:
            raise InputError("; ".join(found.problems), file=str(path), key=f"{where}.fmu")
        md, _ = found.usable()
        self.path, self.h, self._where = path, step, where
        self._md, self._variables = md, {v.name: v for v in md.modelVariables}
        self._check_names(settings.inputs, inputs, "inputs")
        self._check_names(settings.outputs, [*outputs, *optional_outputs], "outputs")
        unknown = sorted(set(settings.parameters) - set(self._variables))
        if unknown:
            raise InputError(unknown_parameter(md, unknown[0], settings.fmu), key=f"{where}.parameters.{unknown[0]}")
        params = [self._var({}, name, "parameter", "parameters", required=True) for name in settings.parameters]
        mapped = [(f"inputs.{name}", target) for name, target in settings.inputs.items()]
        clash = shared_target([*mapped, *((f"parameters.{name}", name) for name in settings.parameters)])
        if clash is not None:
            raise InputError(clash[1], key=f"{where}.{clash[0]}")
        claimed = {target for _, target in mapped} | set(settings.parameters)
        self.inputs = [(name, self._var(settings.inputs, name, "input", "inputs")) for name in inputs
                       if name in settings.inputs or name not in claimed]  # a same-named one yields to a mapping
        self.inputs = [(name, v) for name, v in self.inputs if v is not None]
        self.outputs = [(name, self._var(settings.outputs, name, "output", "outputs",
                                         required=name not in optional_outputs)) for name in (*outputs, *optional_outputs)]
        self.outputs = [(name, v) for name, v in self.outputs if v is not None]
        self._param_vr = (fmi2ValueReference * len(params))(*(v.valueReference for v in params))
        self._param_values = (fmi2Real * len(params))(*settings.parameters.values())
        self._in_vr = (fmi2ValueReference * len(self.inputs))(*(v.valueReference for _, v in self.inputs))
        self._in = (fmi2Real * len(self.inputs))()
        self._out_vr = (fmi2ValueReference * len(self.outputs))(*(v.valueReference for _, v in self.outputs))
        self._out = (fmi2Real * len(self.outputs))()
        self._fmu = FMUInstance(path, md, CO_SIMULATION, path.stem)
        self._k = 0
        try:
            self._start()
        except SimulationError as exc:
            self.close()
            raise InputError(str(exc), key=f"{where}.fmu") from None

    @property
    def input_names(self) -> list[str]:
        return [name for name, _ in self.inputs]

    def reset(self) -> None:
        """Back to t = 0: fmiReset, the parameters, initialization."""
        self._fmu.reset()
        self._start()

    def _start(self) -> None:
        self._fmu.initialize(self._param_vr, self._param_values, len(self._param_vr))
        self._k = 0

    def step(self, values: Mapping[str, float]) -> dict[str, float]:
        """Set the inputs of t_k, read the outputs, advance the FMU to t_k + h."""
        for i, (name, _) in enumerate(self.inputs):
            self._in[i] = values[name]
        t = self._k * self.h
        self._fmu.set_reals(self._in_vr, self._in, len(self._in), t)
        self._fmu.get_reals(self._out_vr, self._out, len(self._out))
        out = dict(zip((name for name, _ in self.outputs), self._out))
        if not all(math.isfinite(v) for v in out.values()):
            raise SimulationError(f"{self.path.name}: non-finite outputs at t={t:.4f}: {out}")
        self._fmu.do_step(t, self.h)
        self._k += 1
        return out

    def close(self) -> None:
        fmu = getattr(self, "_fmu", None)
        if fmu is not None:
            fmu.close()

    def _check_names(self, given: Mapping[str, str], allowed: Sequence[str], what: str) -> None:
        unknown = sorted(set(given) - set(allowed))
        if unknown:
            raise InputError(f"unknown block {what[:-1]} {unknown[0]!r}; known: {', '.join(allowed)}",
                             key=f"{self._where}.{what}.{unknown[0]}")

    def _var(self, mapping: Mapping[str, str], name: str, role: str, what: str, required: bool = False) -> Any:
        """The FMU variable for block name `name` in `role` (`testbench.plant.variables`): mapped ones must exist
        and fit; unmapped ones are optional unless `required` (a same-named variable that does not fit the role
        is then no connection)."""
        target = mapping.get(name, name)
        var = self._variables.get(target)
        explicit = name in mapping or required
        key = f"{self._where}.{what}.{name}" if name in mapping or what == "parameters" else f"{self._where}.{what}"
        if var is None:
            if explicit:
                raise InputError(f"the FMU has no variable {target!r} (for {what[:-1]} {name!r})", key=key)
            return None
        why = problem(self._md, var, role)
        if why is None:
            return var
        if not explicit:
            return None
        raise InputError(why + (f" (for block {what[:-1]} {name!r})" if target != name else ""), key=key)
