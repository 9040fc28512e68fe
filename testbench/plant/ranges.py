"""A scenario's plant values against the ranges the FMU declares for them.

FMI variables may declare `min` and `max` (the BARC FMUs do for every physical parameter and the initial speed).
The runner checks `plant.parameters` and `plant.initial` against them before the FMU is instantiated, so a bad
value is reported at its own key and line, with what the variable means:
`plant.parameters.mu: rolling resistance coefficient (a deceleration mu*g, not tyre-road friction), must be >= 0
(got -0.1)`. Values the FMU does not know are left to the FMU plant, which names the missing variable.
"""
from __future__ import annotations

from collections.abc import Iterator, Mapping

from fmpy.model_description import ModelDescription

from testbench.errors import phrase
from testbench.plant.variables import inherited


def range_problems(md: ModelDescription, values: Mapping[str, float],
                   variables: Mapping[str, str]) -> Iterator[tuple[str, str]]:
    """(key, message) for each value outside the declared range of its FMU variable `variables[key]`."""
    by_name = {v.name: v for v in md.modelVariables}
    for key, value in values.items():
        var = by_name.get(variables.get(key, key))
        if var is None or not isinstance(value, (int, float)):
            continue
        unit = f" {inherited(var, 'unit')}" if inherited(var, "unit") else ""
        low, high = (float(b) if b is not None else None for b in (inherited(var, "min"), inherited(var, "max")))
        for bound, op, outside in ((low, ">=", low is not None and value < low),
                                   (high, "<=", high is not None and value > high)):
            if outside:
                yield key, f"{phrase(var.description or var.name)}, must be {op} {bound:g}{unit} (got {value:g})"
                break
