"""testbench: co-simulation test bench for vehicle controllers and estimators.

Data flow: scenario (YAML) -> plant FMU + blocks -> co-simulation master -> trace -> metrics -> report.
"""
from __future__ import annotations

__version__ = "0.1.0"
