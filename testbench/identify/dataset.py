"""Identification data: excitation runs on the plant, sampled at the loop step, split by run into train,
check and test sets."""
from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from testbench.envelope import STEP
from testbench.vehicle import BARC, Vehicle
from testbench.identify.settings import IdentifySettings
from testbench.plant.barc import BarcParameters

PARTS = ("train", "check", "test")


class Plant(Protocol):
    """What identification needs from a plant (an FMU plant or `BarcPlant`)."""

    def reset(self, initial: Mapping[str, float] | None = None) -> None: ...

    def do_step(self, t: float, h: float, u: np.ndarray) -> None: ...

    def outputs(self) -> dict[str, float]: ...


PlantFactory = Callable[[], Plant]


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def default_plant() -> tuple[PlantFactory, dict[str, Any]]:
    """The plant identification runs on, and its description for the provenance.

    The BARC FMU (built from its sources if it is not in the cache yet).
    """
    from testbench.plant.build import default_fmu_path
    from testbench.plant.fmuplant import FMUPlant

    path = Path(default_fmu_path())
    return (lambda: FMUPlant(path)), {"kind": "fmu", "file": path.name, "sha256": _sha256(path)}


@dataclass
class Dataset:
    """Excitation runs sampled at `step`: true states, measured (noisy) states and the inputs held over steps."""

    states: np.ndarray
    """(K, T+1, 3) true [vx, vy, omega] at t_0 .. t_T."""
    measured: np.ndarray
    """(K, T+1, 3) the same with measurement noise."""
    inputs: np.ndarray
    """(K, T, 2) [delta, a] held over [t_k, t_k+1)."""
    parts: dict[str, np.ndarray]
    """Run indices of the train / check / test sets."""
    step: float = STEP
    meta: dict = field(default_factory=dict)
    """Seed, noise, plant description, generation time."""

    def pairs(self, part: str, measured: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """One-step pairs of a set: zeta_k = [x_k, u_k] (N, 5) and x_{k+1} (N, 3), noisy or true states."""
        x = (self.measured if measured else self.states)[self.parts[part]]
        u = self.inputs[self.parts[part]]
        zeta = np.concatenate([x[:, :-1], u], axis=2).reshape(-1, 5)
        return zeta, x[:, 1:].reshape(-1, 3)

    def save(self, path: str | Path) -> None:
        arrays: dict[str, Any] = {f"part_{k}": v for k, v in self.parts.items()}
        np.savez_compressed(path, states=self.states, measured=self.measured, inputs=self.inputs, **arrays,
                            step=self.step, meta=json.dumps(self.meta))

    @classmethod
    def load(cls, path: str | Path) -> Dataset:
        with np.load(path) as f:
            parts = {k[5:]: f[k] for k in f.files if k.startswith("part_")}
            return cls(states=f["states"], measured=f["measured"], inputs=f["inputs"], parts=parts,
                       step=float(f["step"]), meta=json.loads(str(f["meta"])))


def _clip(value: float, lo: float, hi: float) -> float:
    return min(max(value, lo), hi)


@dataclass(frozen=True)
class Excitation:
    """The excitation's amplitudes and limits: BARC's (the settings' own values) or scaled to a vehicle envelope."""

    speed_targets: tuple[float, float]
    """Range of the random speed targets [m/s]."""
    start: tuple[float, float]
    """Range of the speed a run starts at [m/s]."""
    speed: tuple[float, float]
    """The envelope's speed range: the dither fades out within `fade` of it [m/s]."""
    fade: float
    accel_dither: float
    feed_forward: float
    """Acceleration that holds the speed on a straight (BARC: its friction mu g; otherwise 0) [m/s^2]."""
    wheelbase: float
    """Steering targets are scaled to |delta| <= wheelbase * yaw-rate limit / vx [m]."""
    yaw_rate: float
    lateral_accel: float | None
    """The yaw-rate limit is min(yaw_rate, lateral_accel / vx) [rad/s, m/s^2]; None: yaw_rate only."""
    u_min: np.ndarray
    u_max: np.ndarray
    du_max: np.ndarray

    @classmethod
    def barc(cls, s: IdentifySettings, h: float) -> Excitation:
        """The BARC excitation of the settings (the shipped model's data)."""
        p = BarcParameters()
        return cls(speed_targets=s.speed_range, start=(0.5, 2.0), speed=BARC.speed, fade=0.5,
                   accel_dither=s.accel_dither, feed_forward=p.mu * p.g, wheelbase=p.lf + p.lr,
                   yaw_rate=s.yaw_rate_limit, lateral_accel=None, u_min=BARC.u_min, u_max=BARC.u_max,
                   du_max=BARC.du_max(h))

    @classmethod
    def of_vehicle(cls, vehicle: Vehicle, h: float) -> Excitation:
        """Scaled to an envelope: speed targets across the speed range, the steering amplitude from the yaw-rate
        limit and a lateral-acceleration limit (the larger acceleration bound, a friction-circle proxy), the
        wheelbase taken as 0.6 of the length, the acceleration dither half the smaller acceleration bound, the
        envelope's input limits and rates."""
        lo, hi = vehicle.speed
        span = hi - lo
        a_lo, a_hi = vehicle.accel
        return cls(speed_targets=(lo + 0.05 * span, hi), start=(lo + 0.15 * span, hi - 0.3 * span), speed=(lo, hi),
                   fade=0.05 * span, accel_dither=0.5 * min(-a_lo, a_hi), feed_forward=0.0,
                   wheelbase=0.6 * vehicle.length, yaw_rate=vehicle.yaw_rate, lateral_accel=max(-a_lo, a_hi),
                   u_min=vehicle.u_min, u_max=vehicle.u_max, du_max=vehicle.du_max(h))


def _excite(plant: Plant, rng: np.random.Generator, s: IdentifySettings, e: Excitation,
            h: float) -> tuple[np.ndarray, ...]:
    """One excitation run: true states (T+1, 3), measured states (T+1, 3), inputs (T, 2).

    Steering: random targets (held steer_hold, scaled by the yaw-rate limit at the measured speed) approached
    by a first-order law with a random gain and a random rate limit <= the steering rate. Acceleration: the P-law
    on a smoothed random speed target plus a random dither, clipped to the input limits and rate-limited. The run
    starts at a random speed, straight, with u = [0, feed-forward].
    """
    (_, a_lo), (d_hi, a_hi), (d_rate, a_rate) = e.u_min.tolist(), e.u_max.tolist(), e.du_max.tolist()
    vx_lo, vx_hi = e.speed
    steps = s.steps
    noise = rng.standard_normal((steps + 1, 3)) * np.asarray(s.noise_std)
    hold = lambda span: max(1, round(rng.uniform(*span) / h))
    v_ref = float(rng.uniform(*e.start))
    plant.reset({"vx": v_ref})
    states = np.empty((steps + 1, 3))
    inputs = np.empty((steps, 2))
    delta, accel = 0.0, e.feed_forward
    next_speed = next_steer = next_dither = 0
    alpha_v = h / 0.5  # low-pass of the speed target, 0.5 s
    for k in range(steps + 1):
        out = plant.outputs()
        states[k] = (out["vx"], out["vy"], out["omega"])
        if k == steps:
            break
        vx = float(states[k, 0] + noise[k, 0])
        if k >= next_speed:
            v_goal, next_speed = rng.uniform(*e.speed_targets), k + hold(s.speed_hold)
        if k >= next_steer:
            steer_goal, steer_gain = rng.uniform(-1.0, 1.0), rng.uniform(*s.steer_gain)
            steer_rate, next_steer = rng.uniform(*s.steer_rate) * d_rate, k + hold(s.steer_hold)
        if k >= next_dither:
            dither, next_dither = rng.uniform(-1.0, 1.0) * e.accel_dither, k + hold(s.steer_hold)
        v_ref += alpha_v * (v_goal - v_ref)
        speed = max(vx, vx_lo)
        yaw = e.yaw_rate if e.lateral_accel is None else min(e.yaw_rate, e.lateral_accel / speed)
        limit = min(d_hi, yaw * e.wheelbase / speed)
        delta += _clip(steer_gain * (steer_goal * limit - delta), -steer_rate, steer_rate)
        fade = _clip(min(vx - vx_lo, vx_hi - vx) / e.fade, 0.0, 1.0)
        a_goal = _clip(e.feed_forward + s.speed_gain * (v_ref - vx) + fade * dither, a_lo, a_hi)
        accel += _clip(a_goal - accel, -a_rate, a_rate)
        inputs[k] = (delta, accel)
        plant.do_step(k * h, h, inputs[k])
    return states, states + noise, inputs


def split_runs(settings: IdentifySettings) -> dict[str, np.ndarray]:
    """The run indices of the train / check / test sets: the settings' split fractions, in run order."""
    n_train = max(1, round(settings.split[0] * settings.trajectories))
    n_check = max(1, round(settings.split[1] * settings.trajectories))
    order = np.arange(settings.trajectories)
    return {"train": order[:n_train], "check": order[n_train:n_train + n_check], "test": order[n_train + n_check:]}


def generate_dataset(settings: IdentifySettings = IdentifySettings(), plant: PlantFactory | None = None,
                     plant_info: dict | None = None, stream: tuple[int, ...] = ()) -> Dataset:
    """Run the excitation on the plant (`default_plant()` if none) at the settings' step and split the runs by
    trajectory. Settings with a `vehicle:` scale the excitation to that envelope (`Excitation.of_vehicle`);
    without, it is BARC's (`Excitation.barc`). Run k draws from the random stream (seed, k, *stream): another
    `stream` gives other runs of the same seed (the held-out data of `testbench.identify.retrain`)."""
    if plant is None:
        plant, plant_info = default_plant()
    h = settings.loop_step
    vehicle = settings.envelope()
    excitation = Excitation.barc(settings, h) if vehicle is None else Excitation.of_vehicle(vehicle, h)
    t0 = time.perf_counter()
    instance = plant()
    try:
        runs = [_excite(instance, np.random.default_rng([settings.seed, k, *stream]), settings, excitation, h)
                for k in range(settings.trajectories)]
    finally:
        if hasattr(instance, "close"):
            instance.close()
    states, measured, inputs = (np.stack(a) for a in zip(*runs))
    parts = split_runs(settings)
    meta = {"seed": settings.seed, **({"stream": list(stream)} if stream else {}), "noise_std": list(settings.noise_std), "plant": plant_info or {"kind": "custom"},
            "trajectories": settings.trajectories, "steps": settings.steps,
            "samples": {k: int(len(v) * settings.steps) for k, v in parts.items()},
            "generation_s": time.perf_counter() - t0}
    if vehicle is not None:
        meta["vehicle"] = vehicle.to_dict()
    return Dataset(states=states, measured=measured, inputs=inputs, parts=parts, step=h, meta=meta)
