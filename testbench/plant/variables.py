"""Which FMU variable a bench name may connect to: one rule for the plant (`check.py`, `fmuplant.py`) and the FMU
blocks (`block.py`), so the same mistake gets the same message wherever it is made.

A bench connection has a role: an `input` the bench sets every step, an `output` it reads, a `parameter` it sets
before initialization (causality parameter, or an input used as a start value) or a `start` value of the initial
state (causality parameter). Each must be a scalar of the FMU's real type (FMI 2.0 Real, FMI 3.0 Float64), not
an array and not clocked (the bench drives no FMI 3.0 clocks). Under model exchange the bench sets its inputs in
continuous-time mode, where the standard lets a tool set continuous inputs only: a discrete input is refused
there (co-simulation sets it at the communication points). One FMU variable may have one writer only: two bench
names mapped to one FMU input would overwrite each other.

Messages use the terms of the FMU's own FMI version and say what the variable is and what the role allows.
"""
from __future__ import annotations

from collections.abc import Iterable

from fmpy.model_description import ModelDescription, ModelVariable

from testbench.plant.fmi import MODEL_EXCHANGE

REAL_TYPES = ("Real", "Float64")
"""The variable types the bench reads and writes (FMI 2.0 Real, FMI 3.0 Float64)."""
ROLES: dict[str, tuple[str, ...]] = {"input": ("input",), "output": ("output",), "parameter": ("parameter", "input"),
                                     "start": ("parameter",)}
"""The causalities each bench role accepts."""


def real_type(md: ModelDescription) -> str:
    """The name of the type the bench uses in this FMU's FMI version."""
    return REAL_TYPES[md.fmiVersion.startswith("3")]


def dimensions(md: ModelDescription, var: ModelVariable) -> list[str]:
    """An array variable's dimensions ([] for a scalar): a fixed size as its number, one set by a structural
    parameter as `name=start` (`m=3`)."""
    by_vr = {v.valueReference: v for v in md.modelVariables}
    out = []
    for d in var.dimensions or ():
        if d.start is not None:
            out.append(str(d.start))
        else:
            ref = by_vr.get(d.valueReference)
            out.append(f"{ref.name}={ref.start}" if ref is not None else f"valueReference {d.valueReference}")
    return out


def type_text(md: ModelDescription, var: ModelVariable) -> str:
    """The variable's type with its dimensions: `Float64`, `Float64[3]`, `Float64[m=3]`."""
    dims = dimensions(md, var)
    return f"{var.type}[{', '.join(dims)}]" if dims else str(var.type)


def describe(md: ModelDescription, var: ModelVariable) -> str:
    """What the variable is, in its FMI version's terms: 'a Float64 discrete output', 'an array Float64[3]
    continuous input', 'a clocked Float64 discrete input (clocks: tick)'."""
    dims = dimensions(md, var)
    clocks = [c.name for c in getattr(var, "clocks", None) or ()]
    words = ["clocked" if clocks else "", "array" if dims else "", type_text(md, var), var.variability or "",
             var.causality or ""]
    text = " ".join(w for w in words if w) + (f" (clocks: {', '.join(clocks)})" if clocks else "")
    return f"{'an' if text[0] in 'aeiouAEIOU' else 'a'} {text}"


def allowed(md: ModelDescription, role: str) -> str:
    """What a role accepts, in the FMU's terms: 'a scalar Float64 parameter or input'."""
    return f"a scalar {real_type(md)} {' or '.join(ROLES[role])}"


def inherited(var: ModelVariable, attribute: str) -> str | None:
    """A variable's `unit`, `min`, `max`, ...: its own, else the one of its declared type (None if neither)."""
    own = getattr(var, attribute, None)
    return own if own is not None else getattr(var.declaredType, attribute, None)


def problem(md: ModelDescription, var: ModelVariable, role: str, interface: str | None = None) -> str | None:
    """Why `var` cannot serve in `role` through `interface` (None: it can), starting with the variable's name."""
    name = repr(var.name)
    if var.causality not in ROLES[role] or var.type not in REAL_TYPES or var.dimensions:
        return f"FMU variable {name} is {describe(md, var)}; {_role_text(role)} must be {allowed(md, role)}"
    if getattr(var, "clocks", None):
        return (f"FMU variable {name} is {describe(md, var)}: the bench drives no clocks, so "
                f"{_role_text(role)} must be unclocked")
    if role == "input" and interface == MODEL_EXCHANGE and var.variability == "discrete":
        return (f"FMU variable {name} is {describe(md, var)}: under model exchange the bench sets inputs in "
                f"continuous-time mode, where a discrete input cannot be set; map a continuous input or use the "
                f"co-simulation interface")
    return None


def shared_target(targets: Iterable[tuple[str, str]]) -> tuple[str, str] | None:
    """The first FMU variable two bench keys write, as (the second key, why it cannot), or None (each variable has
    one writer). `targets`: (bench key, FMU variable name) of everything the bench writes, in order."""
    writer: dict[str, str] = {}
    for key, name in targets:
        if name in writer and writer[name] != key:
            return key, (f"{writer[name]!r} and {key!r} are both connected to FMU variable {name!r}: one would "
                         f"overwrite the other; connect each to its own variable")
        writer.setdefault(name, key)
    return None


def _role_text(role: str) -> str:
    return {"input": "a bench input", "output": "a bench output", "parameter": "a parameter",
            "start": "an initial-state start value"}[role]

