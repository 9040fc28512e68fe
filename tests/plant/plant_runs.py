"""Helpers of the plant tests: random piecewise-constant stimuli and the outputs of a plant run under them."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from testbench.envelope import STEP, U_MAX, U_MIN
from testbench.plant.barc import STATE
from testbench.plant.fmuplant import FMUPlant


def random_inputs(fmu: Path, seed: int, seconds: float, h: float = STEP) -> list[np.ndarray]:
    """Random piecewise-constant inputs inside U_MIN/U_MAX (held 3..30 steps); a steers vx into [0.6, 2.4]
    (fed back from a run of the BARC FMU `fmu` alongside: the inputs are only a stimulus, the tests compare
    other runs)."""
    rng, out = np.random.default_rng(seed), []
    with FMUPlant(fmu) as plant:
        while len(out) * h < seconds:
            vx = plant.outputs()["vx"]
            lo, hi = (1.5, U_MAX[1]) if vx < 0.6 else (U_MIN[1], 0.5) if vx > 2.4 else (0.0, 2.0)
            u = np.array([rng.uniform(U_MIN[0], U_MAX[0]), rng.uniform(lo, hi)])
            for _ in range(int(rng.integers(3, 31))):
                plant.do_step(len(out) * h, h, u)
                out.append(u)
    return out


def run_outputs(plant, inputs: list[np.ndarray], h: float = STEP) -> np.ndarray:
    """The bench outputs after each step, (len(inputs), 6) in the order of STATE."""
    rows = []
    for k, u in enumerate(inputs):
        plant.do_step(k * h, h, u)
        out = plant.outputs()
        rows.append([out[s] for s in STATE])
    return np.array(rows)
