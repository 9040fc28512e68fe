"""testbench: co-simulation test bench for vehicle controllers and estimators.

Data flow: scenario (YAML) -> plant FMU + blocks -> co-simulation master -> trace -> metrics -> report.
The stable Python API (docs/api.md): `TSModel` and `run_scenario`, imported on first use (importing
`testbench` stays cheap for the command line); type checkers and `dir()` see them all the same.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

from testbench.version import VERSION as __version__

if TYPE_CHECKING:
    from testbench.model.tsmodel import TSModel
    from testbench.run import run_scenario

__all__ = ["TSModel", "run_scenario", "__version__"]

_LAZY = {"TSModel": "testbench.model.tsmodel", "run_scenario": "testbench.run"}
"""The lazily imported names and the modules they come from."""


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'testbench' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
