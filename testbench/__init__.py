"""testbench: co-simulation test bench for vehicle controllers and estimators.

Data flow: scenario (YAML) -> plant FMU + blocks -> co-simulation master -> trace -> metrics -> report.
The stable Python API (docs/api.md): `TSModel` and `run_scenario`, imported on first use.
"""
from __future__ import annotations

from typing import Any

from testbench.version import VERSION as __version__

__all__ = ["TSModel", "run_scenario", "__version__"]


def __getattr__(name: str) -> Any:
    if name == "TSModel":
        from testbench.model.tsmodel import TSModel

        return TSModel
    if name == "run_scenario":
        from testbench.run import run_scenario

        return run_scenario
    raise AttributeError(f"module 'testbench' has no attribute {name!r}")
