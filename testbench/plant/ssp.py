"""SSP (System Structure and Parameterization 1.0) for plants: parameter sets (.ssv), parameter mappings (.ssm),
and an .ssp holding one FMU with its parameter set.

Reading is fmpy's (`fmpy.ssp.ssd`: `read_ssv`, `read_ssm`, `read_ssd`, which validate against the SSP 1.0 schemas
fmpy ships); this module applies what they read: an .ssm maps parameter names of the set (source) to FMU
variable names (target), optionally through a linear transformation (value * factor + offset); parameters of a
system-level binding are named `<component>.<variable>`, those of a component's binding by the variable (after
the binding's `prefix`). fmpy has no writer: `write_ssv` writes an FMU's parameters as a parameter set, which the
tests read back through fmpy and validate against the same schema.
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from testbench.errors import InputError
from testbench.resources import cache_dir

SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
_FMU_TYPE = "application/x-fmu-sharedlibrary"


def _fmpy_ssd() -> Any:
    from fmpy.ssp import ssd  # lxml and the SSP schemas: loaded only for SSP files

    return ssd


def read_parameter_set(ssv: str | os.PathLike, ssm: str | os.PathLike | None = None) -> dict[str, float]:
    """The Real parameters of an .ssv file (name -> value), renamed and transformed by an optional .ssm."""
    ssd = _fmpy_ssd()
    try:
        parameter_set = ssd.read_ssv(str(ssv))
    except OSError as exc:
        raise InputError(f"cannot read the parameter set: {exc}", file=str(ssv)) from None
    except Exception as exc:  # noqa: BLE001 (fmpy raises plain Exception for schema errors)
        raise InputError(f"not a valid SSP parameter set: {_first_line(exc)}", file=str(ssv)) from None
    values = _reals(parameter_set, str(ssv))
    if ssm is None:
        return values
    try:
        mapping = ssd.read_ssm(str(ssm))
    except OSError as exc:
        raise InputError(f"cannot read the parameter mapping: {exc}", file=str(ssm)) from None
    except Exception as exc:  # noqa: BLE001
        raise InputError(f"not a valid SSP parameter mapping: {_first_line(exc)}", file=str(ssm)) from None
    return _mapped(values, mapping, str(ssm))


@dataclass(frozen=True)
class SSPPlant:
    """What an .ssp gives the bench: its one FMU (extracted into the cache) and the parameter values bound to it."""

    fmu: Path
    parameters: dict[str, float]
    component: str


def read_ssp(path: str | os.PathLike) -> SSPPlant:
    """The FMU and parameter set of an .ssp that holds one FMU component (InputError otherwise)."""
    path = Path(path)
    if not zipfile.is_zipfile(path):
        raise InputError("not an SSP: not a zip file" if path.is_file() else "no such file", file=str(path))
    with zipfile.ZipFile(path) as zf:
        if "SystemStructure.ssd" not in zf.namelist():
            raise InputError("not an SSP: no SystemStructure.ssd in the zip", file=str(path))
    ssd = _fmpy_ssd()
    try:
        description = ssd.read_ssd(str(path))
    except KeyError as exc:  # a parameter set or mapping it names
        raise InputError(f"the SSP names a file it does not hold: {exc.args[0]}", file=str(path)) from None
    except Exception as exc:  # noqa: BLE001
        raise InputError(f"not a valid SSP: {_first_line(exc)}", file=str(path)) from None
    system = description.system
    components = ssd.find_components(system)
    fmus = [c for c in components if (c.type or _FMU_TYPE) == _FMU_TYPE and (c.source or "").endswith(".fmu")]
    if len(fmus) != 1 or len(components) != 1:
        raise InputError(f"the bench runs an SSP holding one FMU; this one has {len(components)} component(s) "
                         f"({', '.join(c.name for c in components) or 'none'})", file=str(path))
    component = fmus[0]
    values: dict[str, float] = {}
    for binding in system.parameterBindings:  # system level: <component>.<variable>
        for name, value in _binding(binding, str(path)).items():
            if name.startswith(component.name + "."):
                values[name[len(component.name) + 1:]] = value
    for binding in component.parameterBindings:
        values.update(_binding(binding, str(path)))
    return SSPPlant(_extract(path, component.source), values, component.name)


def write_ssv(md: Any, out: str | os.PathLike) -> int:
    """Write the parameters of an FMU's model description (causality parameter, with a start value) as an SSP
    1.0 parameter set, atomically; returns how many were written."""
    from testbench.atomic import write_text
    from testbench.plant.variables import inherited

    element = {"Real": "Real", "Float64": "Real", "Float32": "Real", "Integer": "Integer", "Int32": "Integer",
               "Boolean": "Boolean", "String": "String", "Enumeration": "Enumeration"}
    rows: list[str] = []
    units: set[str] = set()
    for v in md.modelVariables:
        kind = element.get(v.type)
        if v.causality != "parameter" or v.start is None or kind is None:
            continue
        value = str(v.start).lower() if kind == "Boolean" else str(v.start)
        declared = inherited(v, "unit") if kind == "Real" else None
        unit = f" unit={quoteattr(declared)}" if declared else ""
        units.update([declared] if declared else [])
        rows.append(f"    <ssv:Parameter name={quoteattr(v.name)}><ssv:{kind} value={quoteattr(value)}{unit}/>"
                    f"</ssv:Parameter>")
    definitions = {u.name: u for u in md.unitDefinitions}
    unit_rows = [f"    <ssc:Unit name={quoteattr(name)}><ssc:BaseUnit{_base_unit(definitions[name])}/></ssc:Unit>"
                 for name in sorted(units) if name in definitions]
    text = (f'<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<ssv:ParameterSet xmlns:ssv="{SSV_NS}" xmlns:ssc="{SSC_NS}" version="1.0" '
            f'name={quoteattr(md.modelName)}>\n  <ssv:Parameters>\n' + "".join(r + "\n" for r in rows)
            + "  </ssv:Parameters>\n"
            + ("  <ssv:Units>\n" + "".join(r + "\n" for r in unit_rows) + "  </ssv:Units>\n" if unit_rows else "")
            + "</ssv:ParameterSet>\n")
    write_text(Path(out), text)
    return len(rows)


# --- helpers


def _first_line(exc: Exception) -> str:
    lines = [line for line in str(exc).splitlines() if line.strip()]
    return " ".join(lines[:2]) if lines else type(exc).__name__


def _reals(parameter_set: Any, where: str) -> dict[str, float]:
    values = {}
    for p in parameter_set.parameters:
        if p.type != "Real":
            raise InputError(f"parameter {p.name!r} is {p.type or 'untyped'}: the bench sets Real parameters only",
                             file=where)
        values[p.name] = float(p.value)
    return values


def _mapped(values: Mapping[str, float], mapping: Any, where: str) -> dict[str, float]:
    """Rename (and transform) parameters by an SSP parameter mapping; unmapped names stay as they are."""
    out = dict(values)
    for entry in mapping.mappingEntries:
        if entry.source not in values:
            raise InputError(f"mapping entry source {entry.source!r} is not in the parameter set", file=where)
        value = out.pop(entry.source)
        t = entry.transformation
        if t is not None:
            value = value * float(t.factor) + float(t.offset)
        out[entry.target] = value
    return out


def _binding(binding: Any, where: str) -> dict[str, float]:
    """The values of one SSD parameter binding (its parameter sets through its mappings, prefix removed)."""
    values: dict[str, float] = {}
    for parameter_set in binding.parameterValues:
        values.update(_reals(parameter_set, where))
    for mapping in binding.parameterMapping:
        values = _mapped(values, mapping, where)
    prefix = binding.prefix or ""
    return {name.removeprefix(prefix): value for name, value in values.items()}


def _base_unit(unit: Any) -> str:
    base = unit.baseUnit
    if base is None:
        return ""
    names = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
    attrs = [f' {n}="{getattr(base, n)}"' for n in names if getattr(base, n, 0)]
    attrs += [f' {n}="{getattr(base, n)}"' for n, default in (("factor", 1.0), ("offset", 0.0))
              if getattr(base, n, default) != default]
    return "".join(attrs)


def _extract(ssp: Path, member: str) -> Path:
    """The FMU `member` of an .ssp, extracted once into the cache: `<cache>/ssp/<hash>/<name>.fmu`."""
    digest = hashlib.sha256(ssp.read_bytes()).hexdigest()[:16]
    out = cache_dir() / "ssp" / digest / Path(member).name
    if out.is_file():
        return out
    with zipfile.ZipFile(ssp) as zf:
        if member not in zf.namelist():
            raise InputError(f"the SSP names {member!r}, which it does not contain", file=str(ssp))
        data = zf.read(member)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, out)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return out
