"""The `fmu` controller: a controller brought as a co-simulation FMU (FMI 2.0 or 3.0), stepped at the loop step.

Block inputs (map each to an FMU input with `inputs:`, or give the FMU inputs these names): the estimate
`vx_hat, vy_hat, omega_hat` and the reference preview rows `vx_ref, omega_ref` (row 0, the reference of this
step) and `vx_ref[i], omega_ref[i]` for row i (t_k + i*h); the block asks the reference source for as many rows as
the highest row it maps. Outputs: `delta, a` (required). Timing: see `testbench.plant.block`.

```yaml
controller: {type: fmu, fmu: PI_Controller, parameters: {kp_speed: 2.0}}
controller: {type: fmu, fmu: my_mpc.fmu, inputs: {vx_hat: v_est, "vx_ref[5]": v_target_5}, outputs: {delta: steer}}
```
"""
from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from testbench.blocks import BlockContext, settings_from
from testbench.plant.block import FMUBlockSettings, SteppedFMU, resolve_fmu

STATE_INPUTS = ("vx_hat", "vy_hat", "omega_hat")
OUTPUTS = ("delta", "a")
_ROW = re.compile(r"^(vx_ref|omega_ref)(?:\[(\d+)\])?$")


def preview_inputs(names: Any) -> tuple[str, ...]:
    """The reference inputs a mapping uses, with every row up to its highest (at least row 0)."""
    rows = max([int(m.group(2) or 0) for m in map(_ROW.match, names) if m] + [0])
    return tuple(f"{s}{f'[{i}]' if i else ''}" for i in range(rows + 1) for s in ("vx_ref", "omega_ref"))


@dataclass
class FMUController:
    fmu: SteppedFMU
    preview: int
    info: dict[str, float] = field(default_factory=dict)

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None:
        self.fmu.reset()

    def make_step(self, x_hat: np.ndarray, ref: np.ndarray) -> np.ndarray:
        values = dict(zip(STATE_INPUTS, x_hat.tolist()))
        for i in range(self.preview):
            values[f"vx_ref[{i}]" if i else "vx_ref"], values[f"omega_ref[{i}]" if i else "omega_ref"] = ref[i, :2]
        out = self.fmu.step(values)
        return np.array([out["delta"], out["a"]])

    def close(self) -> None:
        self.fmu.close()


def fmu_controller(settings: Mapping[str, Any], context: BlockContext) -> FMUController:
    s = settings_from(FMUBlockSettings, settings, "controller")
    path = resolve_fmu(s.fmu, context, "controller")
    rows = preview_inputs(s.inputs)
    names = (*STATE_INPUTS, *rows)
    block = SteppedFMU(path, s, inputs=names, outputs=OUTPUTS, optional_outputs=(), step=context.step,
                       where="controller")
    return FMUController(block, preview=len(rows) // 2)
