"""The fixed-step co-simulation master: plant + reference + estimator + controller -> trace.

Timing contract, at every communication step k (t_k = k*h, k = 0 .. N-1), one trace row:
1. read the plant outputs at t_k (vx, vy, omega, X, Y, psi: the "true" columns of row k);
2. add measurement noise: y_k = [vx_meas, omega_meas];
3. the estimator gets y_k and u_{k-1} (u_{-1} = u0) and returns x_hat_k;
4. the reference source gives `controller.preview` rows for t_k, t_k + h, ... (row 0 is vx_ref/omega_ref of row k);
5. the controller gets x_hat_k and the preview and returns u_k = [delta, a] (row k);
6. u_k is set on the plant and held over [t_k, t_k + h): doStep(t_k, h).
ctrl_time_s and est_time_s are the wall times of steps 5 and 3. Blocks' `info` keys become extra columns.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Protocol

import numpy as np

from testbench.errors import SimulationError
from testbench.trace import COLUMNS, Trace

SIGNALS = ("vx", "vy", "omega", "X", "Y", "psi")


class Plant(Protocol):
    """What the master needs of a plant: `testbench.plant.fmu.FMUPlant` and `testbench.plant.barc.BarcPlant`."""

    def reset(self, initial: Mapping[str, float] | None = None) -> None: ...

    def do_step(self, t: float, h: float, u: np.ndarray) -> None: ...

    def outputs(self) -> dict[str, float]: ...


@dataclass
class Loop:
    """The blocks of one closed (or open) loop and the measurement noise std of vx and omega."""

    plant: Plant
    reference: Any
    estimator: Any
    controller: Any
    noise_std: Mapping[str, float]
    open_loop: bool = False
    """The reference rows are the plant inputs (delta, a): vx_ref and omega_ref are then NaN in the trace."""


class RunAborted(SimulationError):
    """A run stopped early; `trace` holds the rows computed before the failure."""

    def __init__(self, message: str, trace: Trace):
        super().__init__(message)
        self.trace = trace


def simulate(loop: Loop, steps: int, step: float, rng: np.random.Generator, *, seed: int = 0,
             u0: np.ndarray | None = None, time_limit: float | None = None,
             progress: Callable[[int], None] | None = None) -> Trace:
    """Run `steps` communication steps of size `step`; raises RunAborted (with the partial trace) on failure."""
    plant, est, ctrl, ref_src = loop.plant, loop.estimator, loop.controller, loop.reference
    out = plant.outputs()
    x0 = np.array([out["vx"], out["vy"], out["omega"]])
    # every output must stay finite; only a pose the plant does not have (NaN from the start) is exempt
    checked = [i for i, s in enumerate(SIGNALS) if i < 3 or math.isfinite(out[s])]
    u_prev = np.zeros(2) if u0 is None else np.asarray(u0, dtype=float)
    for i, block in enumerate((ref_src, est, ctrl)):
        block.reset(seed + i, x0.copy(), u_prev.copy())
    noise = np.array([loop.noise_std.get("vx", 0.0), loop.noise_std.get("omega", 0.0)])
    draws = rng.standard_normal((steps, 2)) * noise  # drawn up front: the noise never depends on block behaviour
    cols = np.full((steps, len(COLUMNS)), np.nan)
    info_cols: dict[str, np.ndarray] = {}
    preview = int(ctrl.preview)
    deadline = None if time_limit is None else time.perf_counter() + time_limit
    perf = time.perf_counter
    k = 0
    try:
        for k in range(steps):
            t = k * step
            out = plant.outputs()
            truth = [out[s] for s in SIGNALS]
            if not all(math.isfinite(truth[i]) for i in checked):
                bad = ", ".join(f"{SIGNALS[i]}={truth[i]}" for i in checked if not math.isfinite(truth[i]))
                raise SimulationError(f"plant returned non-finite outputs ({bad}) at t={t:.3f} s")
            y = np.array([truth[0], truth[2]]) + draws[k]
            t0 = perf()
            x_hat = np.asarray(est.make_step(y, u_prev), dtype=float)
            t1 = perf()
            meas = {"vx": y[0], "omega": y[1], "X": truth[3], "Y": truth[4], "psi": truth[5]}
            ref = np.asarray(ref_src.make_step(t, meas, preview), dtype=float)
            t2 = perf()
            u = np.asarray(ctrl.make_step(x_hat, ref), dtype=float)
            t3 = perf()
            r0 = (np.nan, np.nan) if loop.open_loop else (ref[0, 0], ref[0, 1])
            cols[k] = (t, *truth, y[0], y[1], x_hat[0], x_hat[1], x_hat[2], *r0, u[0], u[1], t3 - t2, t1 - t0)
            for block in (est, ctrl, ref_src):
                for key, value in block.info.items():
                    if key not in info_cols:
                        info_cols[key] = np.full(steps, np.nan)
                    info_cols[key][k] = value
            plant.do_step(t, step, u)
            u_prev = u
            if progress is not None:
                progress(k)
            if deadline is not None and perf() > deadline:
                raise SimulationError(f"run exceeded its time limit of {time_limit:g} s at t={t + step:.3f} s")
    except Exception as exc:
        reason = str(exc) if isinstance(exc, SimulationError) else f"{type(exc).__name__}: {exc}"
        rows = k + 1 if not np.isnan(cols[k, 0]) else k  # row k is kept when it was recorded before the failure
        raise RunAborted(f"{reason} (step {k}, t={k * step:.3f} s)", _trace(cols, info_cols).head(rows)) from exc
    return _trace(cols, info_cols)


def _trace(cols: np.ndarray, info_cols: Mapping[str, np.ndarray]) -> Trace:
    data = {name: cols[:, i] for i, name in enumerate(COLUMNS)}
    data.update(info_cols)
    return Trace(data)
