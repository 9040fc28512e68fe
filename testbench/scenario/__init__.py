"""Scenario files: loading and validation (`load`), sweeps (`sweep`), YAML with key origins (`yamlio`)."""
from testbench.scenario.load import Scenario, load_scenario, schema
from testbench.scenario.sweep import expand

__all__ = ["Scenario", "expand", "load_scenario", "schema"]
