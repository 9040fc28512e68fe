"""Check an FMU for use as the bench's plant: rejections (the bench cannot use it) apart from warnings (it breaks a
rule of the standard but runs).

Rejections: not a file, not a zip, no or an unreadable modelDescription.xml, an FMI version other than 2.0 or
3.0, no co-simulation or model-exchange interface (or not the one asked for), no binary for this platform or one
that cannot be loaded (`testbench.plant.fmi.library_problem`), a required signal missing (through the mapping)
or not fit for its role (`testbench.plant.variables`: causality, type, array, clocked, a discrete input under
model exchange), two input signals on one FMU variable. Warnings: whatever fmpy's
validation finds besides (schema violations, a missing ModelStructure/InitialUnknowns as in FMUs made with
pythonfmu 0.7, variable names, start values, units), since fmpy runs such FMUs regardless.

Mapping convention (`check_fmu(mapping=...)`, `FMUPlant(mapping=...)`): keys are the bench's names, values the
FMU's variable names (identity by default) -- the signals `delta, a, vx, vy, omega, X, Y, psi`, the start values
of the initial state `vx0, vy0, omega0, X0, Y0, psi0` and the parameter names used in `parameters`. The pose
(X, Y, psi) is optional: an FMU without it reads NaN there.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import fmpy
from fmpy.model_description import ModelDescription
from fmpy.validation import validate_fmu

from testbench.envelope import INPUT_NAMES, POSE_NAMES, STATE_NAMES
from testbench.plant.fmi import CO_SIMULATION, INTERFACES, binary_path, interfaces, library_problem
from testbench.plant.variables import problem, shared_target

REQUIRED_SIGNALS = INPUT_NAMES + STATE_NAMES
"""Signals every plant FMU must have: inputs delta, a; outputs vx, vy, omega."""
SIGNALS = REQUIRED_SIGNALS + POSE_NAMES
"""All bench signals; the pose X, Y, psi is optional (NaN when the FMU lacks it)."""


@dataclass
class FMUCheck:
    """The outcome of `check_fmu`: what keeps the FMU from being used, and what it breaks but runs with."""

    problems: list[str] = field(default_factory=list)
    """Rejections: the bench cannot use the FMU (empty: usable)."""
    warnings: list[str] = field(default_factory=list)
    """Rules of the standard the FMU breaks, which do not keep it from running."""
    model_description: ModelDescription | None = None
    interface: str | None = None
    """The interface the bench would use (the one asked for, else co-simulation where the FMU has it)."""

    def usable(self) -> tuple[ModelDescription, str]:
        """The model description and interface of an FMU the check found usable (ValueError: it has problems)."""
        if self.problems or self.model_description is None or self.interface is None:
            raise ValueError(f"the FMU is not usable: {'; '.join(self.problems)}")
        return self.model_description, self.interface


def check_fmu(path: Path, required: Iterable[str] = REQUIRED_SIGNALS, mapping: Mapping[str, str] | None = None,
              interface: str | None = None) -> FMUCheck:
    """Check the FMU at `path` for use as a plant through `interface` (None: its default; see `inspect_fmu`):
    the file and its description, fmpy's validation (as warnings), the `required` signals present (through
    `mapping`) with inputs of causality input and outputs of causality output, the pose X, Y, psi if present."""
    path = Path(path)
    check = inspect_fmu(path, interface)
    if check.problems:
        return check
    md, _ = check.usable()
    check.warnings += [f"modelDescription.xml: {p}" for p in validate_fmu(str(path))]
    variables = {v.name: v for v in md.modelVariables}
    mapping = dict(mapping or {})
    for sig in dict.fromkeys([*required, *POSE_NAMES]):
        name = mapping.get(sig, sig)
        var = variables.get(name)
        if var is None:
            if sig in required:
                check.problems.append(f"required variable {name!r} (bench signal {sig!r}) is missing")
            continue
        why = problem(md, var, "input" if sig in INPUT_NAMES else "output", check.interface)
        if why is not None:
            check.problems.append(f"{why} (bench signal {sig!r})")
    clash = shared_target((sig, mapping.get(sig, sig)) for sig in sorted(INPUT_NAMES, key=lambda s: s in mapping))
    if clash is not None:
        check.problems.append(clash[1])
    return check


def inspect_fmu(path: Path, interface: str | None = None) -> FMUCheck:
    """The structural rejections (file, zip, model description, FMI version, interface, binary), the description
    and the interface to use: `interface` if given (it must exist), else co-simulation if the FMU has it, else
    model exchange."""
    if not path.is_file():
        return FMUCheck(["no such file"])
    if not zipfile.is_zipfile(path):
        return FMUCheck(["not an FMU: not a zip file"])
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
        if "modelDescription.xml" not in names:
            return FMUCheck(["not an FMU: no modelDescription.xml in the zip"])
        try:
            version = ET.fromstring(zf.read("modelDescription.xml")).get("fmiVersion", "")
        except ET.ParseError as exc:
            return FMUCheck([f"cannot read modelDescription.xml: {exc}"])
    if version != "2.0" and not version.startswith("3."):
        return FMUCheck([f"FMI version {version or '(none)'}: the bench runs FMI 2.0 and 3.0 FMUs"])
    try:
        md = fmpy.read_model_description(str(path), validate=False)
    except Exception as exc:  # noqa: BLE001 (fmpy raises plain Exception)
        return FMUCheck([f"cannot read modelDescription.xml: {exc}"])
    has = interfaces(md)
    if interface is not None and interface not in INTERFACES:
        return FMUCheck([f"unknown interface {interface!r}; known: {', '.join(INTERFACES)}"], model_description=md)
    if not has:
        return FMUCheck(["no co-simulation or model-exchange interface (scheduled execution only)"],
                        model_description=md)
    if interface is not None and interface not in has:
        return FMUCheck([f"no {interface} interface (the FMU has: {', '.join(has)})"], model_description=md)
    chosen = interface or (CO_SIMULATION if CO_SIMULATION in has else has[0])
    library = binary_path(md, chosen)
    if library not in names:
        found = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
        return FMUCheck([f"no binary for this platform: {library} is missing (binaries for: {found or 'none'})"],
                        model_description=md, interface=chosen)
    why = library_problem(path, library)
    if why is not None:
        return FMUCheck([f"cannot load the shared library {library}: {why}"], model_description=md,
                        interface=chosen)
    return FMUCheck(model_description=md, interface=chosen)
