"""Settings of `testbench identify`: everything that determines the learned model (`identify.yaml`)."""
from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from testbench.blocks import settings_from
from testbench.controller.weights import stage_weights
from testbench.envelope import PAPER_NOISE_VARIANCE, STEP
from testbench.errors import InputError
from testbench.model.anfis import AnfisSettings
from testbench.resources import package_path
from testbench.vehicle import BARC, Vehicle
from testbench.yamlio import load_yaml, locate

_VX_STD = math.sqrt(PAPER_NOISE_VARIANCE["vx"])
_OMEGA_STD = math.sqrt(PAPER_NOISE_VARIANCE["omega"])


def default_settings_path() -> Path:
    """The identification settings of the shipped model: `identify.yaml` beside it."""
    return package_path("testbench.model.shipped", "identify.yaml")


def plant_settings_path() -> Path:
    """The default settings of `identify --plant` (a plant of the user's own): `plant_identify.yaml`, with which
    the shipped car model is made."""
    return package_path("testbench.model.shipped", "plant_identify.yaml")


@dataclass(frozen=True)
class IdentifySettings:
    """Everything that determines the learned model; the defaults are `models/identify.yaml`."""

    seed: int = 1
    """Seed of the excitation signals and the noise (trajectory k uses the stream (seed, k))."""
    trajectories: int = 300
    """Number of excitation runs (about 135k samples: enough that the 1e-3 m/s noise on vy no longer
    limits the consequents' accuracy)."""
    steps: int = 450
    """Steps per run (at the 1/30 s loop step: 15 s)."""
    split: tuple[float, float, float] = (0.6, 0.2, 0.2)
    """Fractions of the runs for train / check / test (split by run, never inside a run)."""
    noise_std: tuple[float, float, float] = (_VX_STD, _VX_STD, _OMEGA_STD)
    """Measurement noise std on [vx, vy, omega] (the paper's vx and omega levels; vy takes vx's)."""
    speed_range: tuple[float, float] = (0.3, 2.7)
    """Range of the random speed target [m/s]: the envelope [0.1, 2.7] up to its top, where racing at the limits
    drives (the acceleration dither fades out near the bounds, so vx stays inside)."""
    speed_hold: tuple[float, float] = (1.0, 4.0)
    """Range of the hold time of each speed target [s] (the target itself is then low-pass filtered)."""
    speed_gain: float = 2.0
    """Gain of the speed-keeping P-law a = mu g + gain (v_target - vx) + dither [1/s]."""
    accel_dither: float = 2.0
    """Amplitude of the random acceleration dither [m/s^2] (fades out near the speed limits)."""
    steer_hold: tuple[float, float] = (0.1, 1.0)
    """Range of the hold time of each random steering target [s] (and of each acceleration dither value)."""
    steer_gain: tuple[float, float] = (0.05, 1.0)
    """Range of the per-step gain with which the steering approaches its target (1: rate-limited step)."""
    steer_rate: tuple[float, float] = (0.5, 1.0)
    """Range of the steering rate limit of each target, as a fraction of DU_MAX[0] = 0.05 rad/step."""
    yaw_rate_limit: float = 2.0
    """Steering targets are scaled to |delta| <= yaw_rate_limit (lf + lr) / vx, so the kinematic yaw rate
    stays near the envelope |omega| <= 1.96 rad/s where the controller works [rad/s]."""
    predict_change: bool = True
    """ANFIS predicts the change x_j+ - x_j (the exported TS form still is x+ = A x + B u + C)."""
    horizon: int = 30
    """Open-loop evaluation horizon [steps]."""
    anfis: AnfisSettings = field(default_factory=AnfisSettings)
    """Structure and training of each sub-system (MFs per input, method, epochs, regularization)."""
    vertex_contraction: float | None = 0.999
    """The consequents are solved again so that every vertex system's closed loop under a common gain contracts
    by this factor in one metric (`testbench.identify.vertices`): then the paper's polytopic LMI over the vertex
    systems is feasible (`terminal: vertices`). null: no constraint, no such design."""
    vertex_Q: tuple[float, float, float] | None = None
    """State weights of that gain's LMI design over the model's steady-state local models; None: the TS-MPC's
    default Q for the settings' vehicle (`controller.weights.stage_weights`), so the gain is the one its sampled
    terminal design has."""
    vertex_R: tuple[float, float] | None = None
    """Input weights of that design; None: the TS-MPC's default R for the vehicle at the loop step."""
    compare_methods: bool = False
    """Also train the other method (hybrid <-> lm) and report both methods' figures."""
    compare_epochs: int = 300
    """Epochs of the other method in the comparison (the hybrid method needs many more than lm)."""
    data: dict[str, Any] | None = None
    """Learn from recorded logs instead of excitation runs on a plant: `testbench.identify.recordings.DataSettings`
    (recordings, time columns, signal mapping, unit factors); null: excitation runs."""

    vehicle: dict[str, Any] | None = None
    """The envelope to learn the model in (the scenario's `vehicle:` keys, `testbench.vehicle.Vehicle`): the
    excitation scales to it and the model file records it; null: BARC's excitation (the settings' speed_range,
    accel_dither and yaw_rate_limit), no envelope recorded."""
    step: float | None = None
    """The step the model is learned at [s] (null: the loop's 1/30 s)."""

    def __post_init__(self) -> None:
        if self.step is not None and not self.step > 0:
            raise ValueError(f"step must be > 0 s, got {self.step}")
        if self.trajectories < 3 or self.steps < self.horizon + 2:
            raise ValueError("need trajectories >= 3 and steps >= horizon + 2")
        if len(self.split) != 3 or min(self.split) <= 0 or abs(sum(self.split) - 1.0) > 1e-9:
            raise ValueError("split must be three positive fractions summing to 1")
        if len(self.noise_std) != 3 or min(self.noise_std) < 0:
            raise ValueError("noise_std must be three non-negative numbers")
        if self.vertex_contraction is not None and not 0.0 < self.vertex_contraction < 1.0:
            raise ValueError(f"vertex_contraction must be in (0, 1) or null, got {self.vertex_contraction}")

    @property
    def loop_step(self) -> float:
        """The step the data are sampled at and the model is discrete at."""
        return STEP if self.step is None else self.step

    def vertex_weights(self) -> tuple[tuple[float, float, float], tuple[float, float]]:
        """(Q, R) of the vertex constraint's LMI design: `vertex_Q`, `vertex_R`, else the TS-MPC's defaults."""
        return stage_weights(self.vertex_Q, self.vertex_R, self.envelope() or BARC, self.loop_step)

    def envelope(self) -> Vehicle | None:
        """The `vehicle:` envelope over BARC's (None: none given)."""
        return None if self.vehicle is None else Vehicle.from_mapping(self.vehicle)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], where: str = "") -> IdentifySettings:
        """Settings from a (YAML) mapping, type-checked like every block's (`settings_from`), the `vehicle:` keys
        like a scenario's."""
        made = settings_from(cls, values, where)
        prefix = f"{where}." if where else ""
        Vehicle.from_mapping(made.vehicle, error=lambda message, key: InputError(message, key=prefix + key))
        return made

    @classmethod
    def load(cls, path: str | Path | None = None) -> IdentifySettings:
        """Settings from a YAML file (default: the shipped `identify.yaml`); errors name the file, key and line."""
        path = Path(path) if path is not None else default_settings_path()
        values, origins = load_yaml(path)
        if not isinstance(values, dict):
            raise InputError("settings must be a mapping of keys to values", file=str(path), line=1)
        try:
            made = settings_from(cls, values)
            Vehicle.from_mapping(made.vehicle, error=lambda message, key: InputError(message, key=key))
            if made.data is not None:
                from testbench.identify.recordings import DataSettings

                DataSettings.from_mapping(made.data)
            return made
        except InputError as exc:
            key = tuple(int(p) if p.isdigit() else p for p in (exc.key or "").split(".") if p)
            _, line = locate(origins, key)
            raise InputError(exc.message, file=str(path), key=exc.key, line=line) from None

    def to_mapping(self) -> dict[str, Any]:
        """Plain-data form (YAML/JSON): tuples become lists; `vehicle` and `step` only where given (so BARC's
        settings, and the model files that record them, read as before)."""
        values = json.loads(json.dumps(asdict(self)))
        return {k: v for k, v in values.items() if k not in ("vehicle", "step") or v is not None}
