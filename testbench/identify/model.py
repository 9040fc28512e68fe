"""The complete identification (`testbench identify`): learn the TS model, then design and store the MPC's
terminal ingredients for it, so a Python caller gets the same model file the command line writes."""
from __future__ import annotations

import time
from typing import Any

from threadpoolctl import threadpool_limits

from testbench.controller.terminal import design_terminals
from testbench.controller.weights import stage_weights
from testbench.identify.dataset import Dataset, PlantFactory
from testbench.identify.learn import identify
from testbench.identify.settings import IdentifySettings
from testbench.model.tsmodel import TSModel
from testbench.vehicle import learned_for


def identify_model(settings: IdentifySettings | None = None, plant: PlantFactory | None = None,
                   plant_info: dict[str, Any] | None = None,
                   dataset: Dataset | None = None) -> tuple[TSModel, dict[str, Any]]:
    """`identify` (data, training, vertex constraint, scores, consistency check), then the terminal designs of
    the MPC's default weights and the input-deviation limits of the model's envelope (a quarter of each input's
    range: BARC's `DEFAULT_INPUT_DEVIATION` for BARC) stored as `model.terminal` (the polytopic one only where
    identification constrained the vertex systems: proving its LMIs infeasible otherwise costs the SDP solver
    minutes).

    Returns (model, report); the report adds `terminal` (the designs made, by linearization),
    `terminal_missing` (why any other is missing) and the design's time. Same arguments as `identify`, and as
    reproducible: the designs run with one BLAS/OpenMP thread too."""
    model, report = identify(settings, plant, plant_info, dataset)
    vehicle = learned_for(model)
    q, r = stage_weights(None, None, vehicle, model.step)
    deviation = (vehicle.u_max - vehicle.u_min) / 4.0  # the sets' input-deviation limits, as BARC's defaults are
    started = time.perf_counter()
    with threadpool_limits(1):
        model.terminal, missing = design_terminals(model, q, r, vertices="vertices" in model.provenance,
                                                   u_min=-deviation, u_max=deviation)
    report["timing"]["terminal_s"] = time.perf_counter() - started
    report["terminal"] = {lin: sorted(designs) for lin, designs in model.terminal.items()}
    report["terminal_missing"] = missing
    return model, report
