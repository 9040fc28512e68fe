"""Pure-numpy reference of the BARC_HiFi plant equations (`fmus/barc_hifi`), as one ODE for an adaptive solver.

The FMU integrates the vehicle by RK4 and the actuators in closed form; this module writes the whole plant as
one first-order ODE (actuators included as states), so an adaptive solver (scipy's DOP853) gives an
independent check of the FMU. State s = [vx, vy, omega, X, Y, psi, delta_act, a_act], command
u = [delta_cmd, a_cmd]; the parameter names are the FMU's (see fmus/barc_hifi/README.md). The low-speed
treatment is BARC's (`testbench.plant.barc.slip_angles`, `held_at_rest`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from testbench.plant.barc import held_at_rest, slip_angles


@dataclass(frozen=True)
class HifiParameters:
    """Parameters of BARC_HiFi with its start values (docs/model.md plus actuators, load transfer, ellipse)."""

    mass: float = 1.98
    yaw_inertia: float = 0.03
    l_front: float = 0.125
    l_rear: float = 0.125
    tyre_b: float = 6.0
    tyre_c: float = 1.6
    tyre_d: float = 7.76
    """Peak force per axle at the static normal load [N]."""
    rolling_resistance: float = 0.1
    gravity: float = 9.81
    h_cg: float = 0.05
    """Centre-of-gravity height [m] (longitudinal load transfer)."""
    tau_steer: float = 0.05
    """Steering servo time constant [s]; here tau_steer and tau_motor must be > 0 (the ODE has no instant actuator)."""
    steer_rate_max: float = 3.0
    tau_motor: float = 0.1
    drive_split: float = 0.5
    """Front share of the drive force."""
    combined_slip: float = 1.0
    """1: friction ellipse (traction limit, lateral force reduced by the drive force); 0: pure slip."""
    v_long_low: float = 0.05
    """Low-speed threshold [m/s] of the slip angles (as BARC's vx_low)."""


def normal_loads(a_act: np.ndarray, p: HifiParameters, vx: np.ndarray | float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Front and rear normal loads [N] under the longitudinal specific force a_act - rolling_resistance*gravity
    (at rest, vx <= 0, a braking specific force is 0: the car held by the brake does not decelerate)."""
    wheelbase = p.l_front + p.l_rear
    ax = a_act - p.rolling_resistance * p.gravity
    ax = np.where((np.asarray(vx) <= 0.0) & (ax < 0.0), 0.0, ax)
    return (p.mass * (p.gravity * p.l_rear - ax * p.h_cg) / wheelbase,
            p.mass * (p.gravity * p.l_front + ax * p.h_cg) / wheelbase)


def derivatives(s: np.ndarray, u: np.ndarray, p: HifiParameters) -> np.ndarray:
    """Time derivative of the 8-entry state under the command u = [delta_cmd, a_cmd]; broadcasts over (..., 8)."""
    vx, vy, om, psi, delta, a_act = s[..., 0], s[..., 1], s[..., 2], s[..., 5], s[..., 6], s[..., 7]
    fzf, fzr = normal_loads(a_act, p, vx)
    static = p.mass * p.gravity / (p.l_front + p.l_rear)
    peak_f, peak_r = p.tyre_d * fzf / (static * p.l_rear), p.tyre_d * fzr / (static * p.l_front)
    fxf, fxr = p.drive_split * p.mass * a_act, (1.0 - p.drive_split) * p.mass * a_act
    if p.combined_slip:
        fxf, fxr = np.clip(fxf, -peak_f, peak_f), np.clip(fxr, -peak_r, peak_r)
        peak_f, peak_r = np.sqrt(peak_f**2 - fxf**2), np.sqrt(peak_r**2 - fxr**2)
    alpha_f, alpha_r = slip_angles(vx, vy, om, delta, p.l_front, p.l_rear, p.v_long_low)
    fyf = peak_f * np.sin(p.tyre_c * np.arctan(p.tyre_b * alpha_f))
    fyr = peak_r * np.sin(p.tyre_c * np.arctan(p.tyre_b * alpha_r))
    cd, sd, cp, sp = np.cos(delta), np.sin(delta), np.cos(psi), np.sin(psi)
    rates = [
        held_at_rest(vx, (fxf + fxr - fyf * sd) / p.mass - p.rolling_resistance * p.gravity + om * vy),
        (fyf * cd + fyr) / p.mass - om * vx,
        (fyf * p.l_front * cd - fyr * p.l_rear) / p.yaw_inertia,
        vx * cp - vy * sp,
        vx * sp + vy * cp,
        om,
        np.clip((u[..., 0] - delta) / p.tau_steer, -p.steer_rate_max, p.steer_rate_max),
        (u[..., 1] - a_act) / p.tau_motor,
    ]
    return np.stack(np.broadcast_arrays(*rates), axis=-1)
