"""The car under test: its operating envelope and actuator limits (the scenario's `vehicle:` section).

One typed object every bound comes from: the controllers' input, rate and state bounds, the estimators' region,
the metrics' violation counts and the report's envelope lines. Rates are per second here and per step inside the
blocks (`du_max(step)`). The default is BARC's envelope (testbench/envelope.py, BARC's own definition); an FMU
that declares `min`/`max` on its steering or acceleration input gives the default input limits instead
(`Vehicle.with_input_limits`, applied by `loop.scenario_vehicle`).
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from testbench import envelope as barc

KEYS = ("speed", "lateral_speed", "yaw_rate", "steer", "steer_rate", "accel", "accel_rate", "width", "length")
"""The keys of a `vehicle:` section, in the order the docs list them."""


@dataclass(frozen=True)
class Vehicle:
    """Envelope [m/s, rad/s], input limits [rad, m/s^2], rate limits per second and the body size [m]."""

    speed: tuple[float, float] = (float(barc.X_MIN[0]), float(barc.X_MAX[0]))
    lateral_speed: float = float(barc.X_MAX[1])
    yaw_rate: float = float(barc.X_MAX[2])
    steer: float = float(barc.U_MAX[0])
    steer_rate: float = float(barc.DU_MAX[0] / barc.STEP)
    """[rad/s]; BARC's 0.05 rad per 1/30 s step (1.5 * (1/30) is that double again)."""
    accel: tuple[float, float] = (float(barc.U_MIN[1]), float(barc.U_MAX[1]))
    accel_rate: float = float(barc.DU_MAX[1] / barc.STEP)
    """[m/s^3]; BARC's 0.5 m/s^2 per 1/30 s step."""
    width: float = 0.2
    """BARC's body: a 1/10 car, 0.2 m wide and 0.4 m long (the ISO 3888-2 reference's car_width, car_length)."""
    length: float = 0.4

    @property
    def x_min(self) -> np.ndarray:
        """Lower state bounds [vx, vy, omega]."""
        return np.array([self.speed[0], -self.lateral_speed, -self.yaw_rate])

    @property
    def x_max(self) -> np.ndarray:
        """Upper state bounds [vx, vy, omega]."""
        return np.array([self.speed[1], self.lateral_speed, self.yaw_rate])

    @property
    def u_min(self) -> np.ndarray:
        """Lower input bounds [delta, a]."""
        return np.array([-self.steer, self.accel[0]])

    @property
    def u_max(self) -> np.ndarray:
        """Upper input bounds [delta, a]."""
        return np.array([self.steer, self.accel[1]])

    def du_max(self, step: float) -> np.ndarray:
        """Largest input change [delta, a] over one step of `step` s."""
        return np.array([self.steer_rate * step, self.accel_rate * step])

    def state_range(self) -> np.ndarray:
        """The ranges of [vx, vy, omega] that weights on them are normalised by: the speed span and the largest
        |vy| and |omega|."""
        return np.array([self.speed[1] - self.speed[0], self.lateral_speed, self.yaw_rate])

    def state_scaled(self, tuned: tuple[float, ...], power: int, rows: tuple[int, ...] = (0, 1, 2)
                     ) -> tuple[float, ...]:
        """Values tuned for BARC's envelope on the states `rows` of [vx, vy, omega] that go as range**power
        (a standard deviation 1, a covariance 2, a quadratic weight -2), for this envelope (`rescaled`)."""
        return rescaled(tuned, self.state_range()[list(rows)], BARC.state_range()[list(rows)], power)

    def state_weights(self, tuned: tuple[float, ...]) -> tuple[float, ...]:
        """Quadratic weights on [vx, vy, omega] tuned for BARC's envelope, for this one: the same cost for an
        error of the same fraction of the range."""
        return self.state_scaled(tuned, -2)

    def input_change_weights(self, tuned: tuple[float, ...], step: float) -> tuple[float, ...]:
        """Quadratic weights on the input changes [d delta, d a] per step tuned for BARC's rate limits at its
        1/30 s step, for this vehicle's rate limits at `step`."""
        return rescaled(tuned, self.du_max(step), BARC.du_max(barc.STEP), -2)

    @property
    def size_ratio(self) -> float:
        """This car's length over BARC's: the scale of lengths tuned on BARC (path-following gains, the ISO
        3888-2 course)."""
        return self.length / BARC.length

    def inside(self, values: Mapping[str, np.ndarray]) -> np.ndarray:
        """Per sample of the signals vx, omega, delta, a: inside the speed range and the yaw-rate, steering and
        acceleration bounds (NaN is outside); what a recording keeps."""
        with np.errstate(invalid="ignore"):
            return ((values["vx"] >= self.speed[0]) & (values["vx"] <= self.speed[1])
                    & (np.abs(values["omega"]) <= self.yaw_rate) & (np.abs(values["delta"]) <= self.steer)
                    & (values["a"] >= self.accel[0]) & (values["a"] <= self.accel[1]))

    def to_dict(self) -> dict[str, Any]:
        """The `vehicle:` section this object reads back from (metrics.json's meta, provenance)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, base: Vehicle | None = None,
                     error: Callable[[str, str], Exception] | None = None) -> Vehicle:
        """The keys given in `data` over `base` (default BARC's); a value that makes no envelope raises
        `error(message, key)` (default ValueError), with the key path `vehicle.KEY`."""
        base = base or cls()
        fail = error or (lambda message, key: ValueError(f"{key}: {message}"))
        values: dict[str, Any] = {}
        for key, value in (data or {}).items():
            if key not in KEYS:
                raise fail(f"unknown vehicle key {key!r} (known: {', '.join(KEYS)})", f"vehicle.{key}")
            if key in ("speed", "accel"):
                if not (isinstance(value, (list, tuple)) and len(value) == 2
                        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
                    raise fail(f"must be a pair [low, high] of numbers (got {value!r})", f"vehicle.{key}")
                low, high = float(value[0]), float(value[1])
                if not low < high:
                    raise fail(f"the low end must be below the high end (got [{low:g}, {high:g}])", f"vehicle.{key}")
                if key == "speed" and low < 0:
                    raise fail(f"speeds must be >= 0 m/s (got [{low:g}, {high:g}])", "vehicle.speed")
                if key == "accel" and not low < 0 < high:
                    raise fail(f"the range must hold 0 (braking below, driving above; got [{low:g}, {high:g}])",
                               "vehicle.accel")
                values[key] = (low, high)
            else:
                if not (isinstance(value, (int, float)) and not isinstance(value, bool)) or not value > 0:
                    raise fail(f"must be a number > 0 (got {value!r})", f"vehicle.{key}")
                values[key] = float(value)
        return replace(base, **values)

    def uncovered(self, other: Vehicle) -> list[str]:
        """The keys of `other`'s envelope (speed, lateral speed, yaw rate, steering, acceleration) that reach
        beyond this one's: where a model learned for this envelope would be used outside its data."""
        keys = [k for k in ("lateral_speed", "yaw_rate", "steer") if getattr(other, k) > getattr(self, k) + 1e-12]
        keys += [k for k in ("speed", "accel")
                 if getattr(other, k)[0] < getattr(self, k)[0] - 1e-12 or getattr(other, k)[1] > getattr(self, k)[1] + 1e-12]
        return [k for k in KEYS if k in keys]

    def with_input_limits(self, steer: tuple[float | None, float | None] | None,
                          accel: tuple[float | None, float | None] | None) -> Vehicle:
        """The limits an FMU declares on its steering and acceleration inputs (min, max; None where not declared)
        instead of this vehicle's. A steering range not centred on 0 gives the symmetric one inside it."""
        values: dict[str, Any] = {}
        if steer is not None:
            bounds = [abs(b) for b in steer if b is not None]
            if bounds and min(bounds) > 0:
                values["steer"] = float(min(bounds))
        if accel is not None:
            low = accel[0] if accel[0] is not None and accel[0] < 0 else self.accel[0]
            high = accel[1] if accel[1] is not None and accel[1] > 0 else self.accel[1]
            values["accel"] = (float(low), float(high))
        return replace(self, **values)


BARC = Vehicle()
"""The default vehicle: the BARC 1/10 race car."""


def rescaled(tuned: tuple[float, ...], own: np.ndarray, reference: np.ndarray, power: int) -> tuple[float, ...]:
    """Values tuned where the signals span `reference` that go as span**power, for signals spanning `own`:
    t (own / reference)**power (exactly t where the spans are equal)."""
    return tuple(float(t * (o / r) ** power) for t, o, r in zip(tuned, own, reference))


def learned_for(model: Any) -> Vehicle:
    """The envelope a learned model records (`provenance.vehicle`, written by `testbench identify --plant`), else
    BARC's (the shipped model and every model learned without a vehicle)."""
    recorded = (getattr(model, "provenance", None) or {}).get("vehicle")
    return BARC if recorded is None else Vehicle.from_mapping(recorded)
