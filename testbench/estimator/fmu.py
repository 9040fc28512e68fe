"""The `fmu` estimator: an estimator brought as a co-simulation FMU (FMI 2.0 or 3.0), stepped at the loop step.

Block inputs (map each to an FMU input with `inputs:`, or give the FMU inputs these names): the measurement
`vx_meas, omega_meas` and the previous input `delta_prev, a_prev`. Outputs: `vx_hat, omega_hat` (required),
`vy_hat` (NaN when the FMU has none). Timing: see `testbench.plant.block`.

```yaml
estimator: {type: fmu, fmu: my_observer.fmu, inputs: {vx_meas: v_meas}, outputs: {vy_hat: v_lat_est}}
```
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from testbench.blocks import BlockContext, settings_from
from testbench.plant.block import FMUBlockSettings, SteppedFMU, resolve_fmu

INPUTS = ("vx_meas", "omega_meas", "delta_prev", "a_prev")
OUTPUTS = ("vx_hat", "omega_hat")
OPTIONAL_OUTPUTS = ("vy_hat",)


@dataclass
class FMUEstimator:
    fmu: SteppedFMU
    info: dict[str, float] = field(default_factory=dict)

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None:
        self.fmu.reset()

    def make_step(self, y: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        out = self.fmu.step(dict(zip(INPUTS, (*y.tolist(), *np.asarray(u_prev, dtype=float).tolist()))))
        return np.array([out["vx_hat"], out.get("vy_hat", np.nan), out["omega_hat"]])

    def close(self) -> None:
        self.fmu.close()


def fmu_estimator(settings: Mapping[str, Any], context: BlockContext) -> FMUEstimator:
    s = settings_from(FMUBlockSettings, settings, "estimator")
    path = resolve_fmu(s.fmu, context, "estimator")
    return FMUEstimator(SteppedFMU(path, s, inputs=INPUTS, outputs=OUTPUTS, optional_outputs=OPTIONAL_OUTPUTS,
                                   step=context.step, where="estimator"))
