"""The plant of a scenario as identification's plant (`testbench identify --plant SCENARIO`): the loop's own plant
build (FMU kind, mapping, parameters, .ssv, interface), the scenario's vehicle envelope and step."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from testbench.context import RunContext
from testbench.provenance import file_digest
from testbench.identify.dataset import PlantFactory
from testbench.identify.settings import IdentifySettings
from testbench.vehicle import Vehicle


def scenario_plant(settings: IdentifySettings, scenario: str | Path) -> tuple[IdentifySettings, PlantFactory,
                                                                              dict[str, Any]]:
    """The settings for that plant (the scenario's envelope under the settings' own `vehicle:` keys, the settings'
    `step` else the scenario's), a factory of the plant and its description for the model's provenance (the FMU
    as the scenario names it, its sha256, the mapping and parameter values, the interface)."""
    from testbench.loop import build_plant, fmu_path, plant_mapping, plant_name, plant_parameters, scenario_vehicle
    from testbench.scenario.load import load_scenario

    sc = load_scenario(scenario)
    context = RunContext(kept_plants=0)
    vehicle = Vehicle.from_mapping(settings.vehicle, base=scenario_vehicle(sc, context))
    settings = replace(settings, vehicle=vehicle.to_dict(), step=settings.step if settings.step is not None
                       else sc.step)
    plant = build_plant(sc, context)  # input errors here, at the scenario's keys, before any run
    plant.close()
    fmu = fmu_path(sc, context)
    info = {"kind": "fmu", "scenario": Path(scenario).name, "file": plant_name(sc),
            "sha256": file_digest(Path(fmu)), "mapping": plant_mapping(sc),
            "parameters": plant_parameters(sc), "interface": sc.interface}
    return settings, (lambda: build_plant(sc, context)), info  # a context that keeps no plants: a new one each time
