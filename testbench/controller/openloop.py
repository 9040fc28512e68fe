"""The `open-loop` controller: applies the reference channels [delta, a] as the plant inputs, unchanged (columns
after them, a replay's vx and omega, are the trace's references, not inputs)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from testbench.blocks import PLANT_INPUTS, BlockContext, settings_from


@dataclass
class OpenLoopSettings:
    """No settings: the manoeuvre is the input (bounds are not enforced, violations are counted)."""


@dataclass
class OpenLoop:
    preview: int = 1
    info: dict[str, float] = field(default_factory=dict)
    preview_columns: tuple[str, str] = PLANT_INPUTS
    """Its rows are the plant inputs (the master then records no references)."""

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None:
        pass

    def make_step(self, x_hat: np.ndarray, ref: np.ndarray) -> np.ndarray:
        return ref[0, :2].copy()


def open_loop(settings: Mapping[str, Any], context: BlockContext) -> OpenLoop:
    settings_from(OpenLoopSettings, settings, "controller")
    return OpenLoop()
