"""The `data:` block of identification settings: which recordings, and how to read them (docs/logs.md)."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from testbench.logs import LogFormat, LogReading, normalized


@dataclass(frozen=True)
class DataSettings(LogReading):
    """The `data:` block of identification settings (the recordings and how to read them)."""

    logs: tuple[tuple[str, ...], ...] = ()
    """One entry per recording: its files (a folder: every .csv, .csv.gz, .mf4 file in it)."""
    min_steps: int = 32
    window: int = 60
    """Steps per training window (at least the evaluation horizon + 2)."""
    train_on: str = "smoothed"
    """`smoothed` (the smoother's states: the measurement noise removed) or `measured` (the resampled
    measurements)."""
    align: float = 0.2
    """Largest input latency searched [s]: for delta and a without a `delay`, the delay in [0, align] (steps of
    `ALIGN_STEP`) that best explains the response on the training recordings (`find_delays`); 0: none."""
    noise_std: dict[str, float] = field(default_factory=dict)
    """Measurement noise std per measured state for the smoother (default: estimated from each recording)."""
    process_std: tuple[float, float, float] = (0.01, 0.01, 0.03)
    """Std per step of what the physics model misses of the car, per state (the smoother's process noise)."""

    def __post_init__(self) -> None:
        if self.train_on not in ("smoothed", "measured"):
            raise ValueError(f"train_on must be smoothed or measured, got {self.train_on!r}")
        if self.window < 4:
            raise ValueError(f"window must be at least 4 steps, got {self.window}")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], where: str = "data") -> DataSettings:
        """From the settings' `data:` mapping (a recording may be one file or folder instead of a list)."""
        from testbench.blocks import settings_from

        values = normalized(values)
        if isinstance(values.get("logs"), list):
            values["logs"] = [[r] if isinstance(r, str) else r for r in values["logs"]]
        made = settings_from(cls, values, where)
        made.log_format(where)  # the format's own checks, named under `where`
        return made

    def log_format(self, where: str = "data", **extra: Any) -> LogFormat:
        return super().log_format(where, min_steps=self.min_steps, **extra)
