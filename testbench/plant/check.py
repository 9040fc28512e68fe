"""Check an FMU for use as the bench's plant: the problems that keep it from being used (empty list = usable).

Mapping convention (`check_fmu(mapping=...)`, `FMUPlant(mapping=...)`): keys are the bench's names, values the
FMU's variable names (identity by default) -- the signals `delta, a, vx, vy, omega, X, Y, psi`, the start values
of the initial state `vx0, vy0, omega0, X0, Y0, psi0` and the parameter names used in `parameters`. The pose
(X, Y, psi) is optional: an FMU without it reads NaN there.
"""
from __future__ import annotations

import zipfile
from collections.abc import Iterable, Mapping
from pathlib import Path

import fmpy
from fmpy.model_description import ModelDescription
from fmpy.validation import validate_fmu

from testbench.envelope import INPUT_NAMES, POSE_NAMES, STATE_NAMES

REQUIRED_SIGNALS = INPUT_NAMES + STATE_NAMES
"""Signals every plant FMU must have: inputs delta, a; outputs vx, vy, omega."""
SIGNALS = REQUIRED_SIGNALS + POSE_NAMES
"""All bench signals; the pose X, Y, psi is optional (NaN when the FMU lacks it)."""



def check_fmu(path: Path, required: Iterable[str] = REQUIRED_SIGNALS,
              mapping: Mapping[str, str] | None = None) -> list[str]:
    """Problems of the FMU at `path` for use as a plant; an empty list means it is usable.

    Checks: a zip with a modelDescription.xml, FMI 2.0, co-simulation, fmpy's validation (schema, variable names,
    ModelStructure, start values, units), a binary for this platform, the `required` signals present (through
    `mapping`) with inputs of causality input and outputs of causality output; the pose X, Y, psi if present."""
    path = Path(path)
    problems, md = inspect_fmu(path)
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


def inspect_fmu(path: Path) -> tuple[list[str], ModelDescription | None]:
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
