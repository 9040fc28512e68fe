"""Pure-Python (numpy) reference of the BARC plant, the same equations and integrator as `fmus/barc`.

Used by the tests as an independent check of the FMU, by the LTV-MPC as its physics model, and for
physics baselines. State s = [vx, vy, omega, X, Y, psi], input u = [delta, a] (docs/model.md).

Low speed (docs/model.md, "Low speed and standstill"): below `vx_low` the slip angles are evaluated at vx_low
with the steering scaled so that the no-slip state is the kinematic bicycle's (`slip_angles`), and the car
never reverses: at rest (vx <= 0) the resistance and the brake (a < 0) hold it, so dvx/dt >= 0 there, and every
RK4 sub-step ends with vx >= 0. At vx >= vx_low the equations are the dynamic model's, operation for operation.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Mapping

import numpy as np

STATE = ("vx", "vy", "omega", "X", "Y", "psi")


@dataclass(frozen=True)
class BarcParameters:
    """Physical parameters of the BARC car (docs/model.md) and the integrator settings of the plant."""

    m: float = 1.98
    I: float = 0.03
    lf: float = 0.125
    lr: float = 0.125
    b: float = 6.0
    c: float = 1.6
    d: float = 7.76
    mu: float = 0.1
    g: float = 9.81
    max_internal_step: float = 1e-3
    """Largest RK4 sub-step inside one communication step [s]."""
    vx_low: float = 0.05
    """Low-speed threshold [m/s]: below it the slip angles are evaluated at this speed (see the module)."""

    def with_values(self, values: Mapping[str, float]) -> "BarcParameters":
        unknown = set(values) - set(asdict(self))
        if unknown:
            raise KeyError(f"unknown BARC parameter(s): {', '.join(sorted(unknown))}")
        return replace(self, **{k: float(v) for k, v in values.items()})


class PlantError(RuntimeError):
    """The plant received or produced a non-finite value."""


def slip_angles(vx: np.ndarray, vy: np.ndarray, om: np.ndarray, delta: np.ndarray, lf: float, lr: float,
                v_low: float) -> tuple[np.ndarray, np.ndarray]:
    """Front and rear slip angles: `delta - atan((vy + lf om)/vx)` and `-atan((vy - lr om)/vx)` at vx >= v_low;
    below, the same at vx = v_low with the steering angle atan(vx tan(delta) / v_low) (vx floored at 0).

    The low-speed form is continuous at v_low and zero on the kinematic bicycle's state (vy + lf om = vx
    tan(delta), vy = lr om), so the tyres hold the car on it, with the relaxation time they have at v_low; at
    rest that state is rest. The common case (every vx >= v_low) takes the dynamic formulas alone."""
    low = vx < v_low
    if np.any(low):
        steer = np.where(low, np.arctan(np.maximum(vx, 0.0) * np.tan(delta) / v_low), delta)
        vx = np.where(low, v_low, vx)
        return steer - np.arctan((vy + lf * om) / vx), -np.arctan((vy - lr * om) / vx)
    return delta - np.arctan((vy + lf * om) / vx), -np.arctan((vy - lr * om) / vx)


REST_RATE = 100.0
"""[1/s] A state below vx = 0 (only a model-exchange host stepping through a stop makes one: co-simulation ends
every sub-step at vx >= 0) returns to rest at this rate, instead of staying there and drifting backwards."""


def held_at_rest(vx: np.ndarray, dvx: np.ndarray) -> np.ndarray:
    """dvx/dt with the car held at rest: where vx <= 0 it cannot become negative (rolling resistance and the
    brake stop the car, they do not reverse it; it moves off when the net drive is positive), and below 0 it
    returns to rest at REST_RATE."""
    return np.where(vx > 0.0, dvx, np.maximum(dvx, 0.0) - vx * REST_RATE) if np.any(vx <= 0.0) else dvx


def derivatives(s: np.ndarray, u: np.ndarray, p: BarcParameters) -> np.ndarray:
    """Time derivative of the state under input (..., 2); broadcasts over leading axes.

    s has 6 entries [vx, vy, omega, X, Y, psi], or 3 [vx, vy, omega] when the pose is not needed.
    """
    vx, vy, om = s[..., 0], s[..., 1], s[..., 2]
    delta, a = u[..., 0], u[..., 1]
    alpha_f, alpha_r = slip_angles(vx, vy, om, delta, p.lf, p.lr, p.vx_low)
    fyf = p.d * np.sin(p.c * np.arctan(p.b * alpha_f))
    fyr = p.d * np.sin(p.c * np.arctan(p.b * alpha_r))
    cd, sd = np.cos(delta), np.sin(delta)
    rates = [
        held_at_rest(vx, a - fyf * sd / p.m - p.mu * p.g + om * vy),
        (fyf * cd + fyr) / p.m - om * vx,
        (fyf * p.lf * cd - fyr * p.lr) / p.I,
    ]
    if s.shape[-1] == 6:
        cp, sp = np.cos(s[..., 5]), np.sin(s[..., 5])
        rates += [vx * cp - vy * sp, vx * sp + vy * cp, om]
    return np.stack(np.broadcast_arrays(*rates), axis=-1)


def substeps(h: float, max_internal_step: float) -> int:
    """Number of equal RK4 sub-steps the plant takes for a communication step h (same rule as the FMU)."""
    return max(1, math.ceil(h / max_internal_step - 1e-9))


def rk4_step(s: np.ndarray, u: np.ndarray, h: float, p: BarcParameters) -> np.ndarray:
    """Advance the state over one communication step h with the input held, by fixed-step RK4; a sub-step
    that ends below vx = 0 (the car stopped inside it) ends at rest, vx = 0."""
    n = substeps(h, p.max_internal_step)
    dt = h / n
    u = np.asarray(u, dtype=float)
    for _ in range(n):
        k1 = derivatives(s, u, p)
        k2 = derivatives(s + 0.5 * dt * k1, u, p)
        k3 = derivatives(s + 0.5 * dt * k2, u, p)
        k4 = derivatives(s + dt * k3, u, p)
        s = s + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        stopped = s[..., 0] < 0.0
        if np.any(stopped):
            s[..., 0] = np.where(stopped, 0.0, s[..., 0])
    return s


@dataclass
class BarcPlant:
    """The BARC plant in Python with the same interface as an FMU plant (`reset`, `do_step`, `outputs`)."""

    params: BarcParameters = field(default_factory=BarcParameters)
    initial: Mapping[str, float] = field(default_factory=lambda: {"vx": 1.0})
    state: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.reset()

    def reset(self, initial: Mapping[str, float] | None = None) -> None:
        if initial is not None:
            self.initial = dict(initial)
        self.state = np.array([float(self.initial.get(k, 0.0)) for k in STATE])
        self._check(self.state, 0.0)

    def outputs(self) -> dict[str, float]:
        return dict(zip(STATE, self.state.tolist()))

    def do_step(self, t: float, h: float, u: np.ndarray) -> None:
        u = np.asarray(u, dtype=float)
        if not np.all(np.isfinite(u)):
            raise PlantError(f"non-finite input {u.tolist()} at t={t:.4f}")
        s = rk4_step(self.state, u, h, self.params)
        self._check(s, t + h)
        self.state = s

    def _check(self, s: np.ndarray, t: float) -> None:
        if not np.all(np.isfinite(s)):
            raise PlantError(f"non-finite state at t={t:.4f}")
        if s[0] < 0.0:
            raise PlantError(f"vx={s[0]:.4g} m/s: the car drives forward only (vx >= 0)")
