"""The `measured` estimator: passes the noisy measurements on; vy is unknown (NaN)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from testbench.blocks import BlockContext, settings_from


@dataclass
class MeasuredSettings:
    """No settings: the estimate is the measurement."""


@dataclass
class Measured:
    info: dict[str, float] = field(default_factory=dict)

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None:
        pass

    def make_step(self, y: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        return np.array([y[0], np.nan, y[1]])


def measured(settings: Mapping[str, Any], context: BlockContext) -> Measured:
    settings_from(MeasuredSettings, settings, "estimator")
    return Measured()
