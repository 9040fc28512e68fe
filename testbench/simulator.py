"""The fixed-step co-simulation master: plant + reference + estimator + controller -> trace.

Timing contract, at every communication step k (t_k = k*h, k = 0 .. N-1), one trace row:
1. read the plant outputs at t_k (vx, vy, omega, X, Y, psi: the "true" columns of row k);
2. add measurement noise: y_k = [vx_meas, omega_meas];
3. the estimator gets y_k and u_{k-1} (u_{-1} = u0) and returns x_hat_k;
4. the reference source gives `controller.preview` rows for t_k, t_k + h, ... (row 0 is vx_ref/omega_ref of row k;
   the controller gets the columns it asks for, `testbench.blocks.preview_selector`);
5. the controller gets x_hat_k and the preview and returns u_k = [delta, a] (row k);
6. u_k is set on the plant and held over [t_k, t_k + h): doStep(t_k, h).
ctrl_time_s and est_time_s are the wall times of steps 5 and 3. Blocks' `info` keys become extra columns.

A run may end early on a condition (`StopWhen`, the scenario's `stop_when`): it is checked on each recorded row
and, once it holds, the run ends with that row (the plant is not stepped from it). That is an outcome, not an
error: the trace is simply shorter than the scenario's duration.
"""
from __future__ import annotations

import math
import operator
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from testbench.blocks import DEFAULT_COLUMNS, preview_selector
from testbench.errors import SimulationError
from testbench.trace import COLUMNS, Trace

SIGNALS = ("vx", "vy", "omega", "X", "Y", "psi")
STOP_SIGNALS = COLUMNS[1:16]
"""The trace columns a stop condition may test (everything of a row but the time and the wall times)."""


@dataclass(frozen=True)
class StopWhen:
    """End a run once every signal is inside its bounds (strictly: above < value < below; a missing bound is no
    bound), at a time >= `time_after`, continuously for `hold` seconds (0: at the first such row)."""

    bounds: Mapping[str, tuple[float, float]]
    """Signal (one of STOP_SIGNALS) -> (above, below): the condition holds while above < value < below."""
    time_after: float = 0.0
    hold: float = 0.0

    def __post_init__(self) -> None:
        unknown = sorted(set(self.bounds) - set(STOP_SIGNALS))
        if unknown or not self.bounds:
            raise ValueError(f"stop conditions need signals among {', '.join(STOP_SIGNALS)}, got {sorted(self.bounds)}")

    def describe(self) -> str:
        """'vx < 0.05 from t = 2 s' (the bounds, then the timing)."""
        parts = [(f"{above:g} < " if math.isfinite(above) else "") + name + (f" < {below:g}" if math.isfinite(below)
                                                                            else "")
                 for name, (above, below) in self.bounds.items()]
        return " and ".join(parts) + (f" from t = {self.time_after:g} s" if self.time_after > 0 else "") + (
            f" for {self.hold:g} s" if self.hold > 0 else "")

    def watcher(self, step: float):
        """A function of (k, row) that says whether the run ends at row k (rows as the master records them)."""
        tests = [(COLUMNS.index(name), above, below) for name, (above, below) in self.bounds.items()]
        first = math.ceil(self.time_after / step - 1e-9)
        needed = max(1, math.ceil(self.hold / step - 1e-9) + 1) if self.hold > 0 else 1
        held = 0

        def done(k: int, row: tuple[float, ...]) -> bool:
            nonlocal held
            ok = k >= first and all(above < row[i] < below for i, above, below in tests)
            held = held + 1 if ok else 0
            return held >= needed

        return done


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
    """The reference rows are the plant inputs (delta, a): vx_ref and omega_ref are then NaN in the trace, unless
    the rows go on with the vx and omega to compare with (a replayed recording: [delta, a, vx, omega])."""


class RunAborted(SimulationError):
    """A run stopped early; `trace` holds the rows computed before the failure."""

    def __init__(self, message: str, trace: Trace):
        super().__init__(message)
        self.trace = trace


def simulate(loop: Loop, steps: int, step: float, rng: np.random.Generator, *, seed: int = 0,
             u0: np.ndarray | None = None, time_limit: float | None = None, stop: StopWhen | None = None) -> Trace:
    """Run `steps` communication steps of size `step` (fewer when `stop` ends the run on its condition); raises
    RunAborted (with the partial trace) on failure.

    The loop itself stays cheap next to the blocks (docs/performance.md): rows are collected as tuples of Python
    floats and the blocks' info as dict copies, both turned into columns once at the end."""
    plant, est, ctrl, ref_src = loop.plant, loop.estimator, loop.controller, loop.reference
    out = plant.outputs()
    x0 = np.array([out["vx"], out["vy"], out["omega"]])
    # every output must stay finite; only a pose the plant does not have (NaN from the start) is exempt
    checked = [i for i, s in enumerate(SIGNALS) if i < 3 or math.isfinite(out[s])]
    checked_values = operator.itemgetter(*checked)
    signals = operator.itemgetter(*SIGNALS)
    u_prev = np.zeros(2) if u0 is None else np.asarray(u0, dtype=float)
    for i, block in enumerate((ref_src, est, ctrl)):
        block.reset(seed + i, x0.copy(), u_prev.copy())
    noise = np.array([loop.noise_std.get("vx", 0.0), loop.noise_std.get("omega", 0.0)])
    # drawn up front: the noise never depends on block behaviour
    draws = (rng.standard_normal((steps, 2)) * noise).tolist()
    rows: list[tuple[float, ...]] = []
    infos: list[tuple[dict[str, float], ...]] = []
    preview = int(ctrl.preview)
    select = preview_selector(ref_src, ctrl)
    # the row's references: the source's vx_ref, omega_ref (in an open loop, the columns after the inputs, if any)
    given = tuple(getattr(ref_src, "columns", DEFAULT_COLUMNS))
    refs_at = slice(0, 2) if not loop.open_loop else slice(2, 4) if given[2:4] == DEFAULT_COLUMNS else None
    deadline = None if time_limit is None else time.perf_counter() + time_limit
    perf = time.perf_counter
    done = stop.watcher(step) if stop is not None else None
    k = 0
    try:
        for k in range(steps):
            t = k * step
            truth = signals(plant.outputs())
            if not math.isfinite(sum(checked_values(truth))):  # a sum of finite values is finite (or overflows)
                bad = ", ".join(f"{SIGNALS[i]}={truth[i]}" for i in checked if not math.isfinite(truth[i]))
                if bad:
                    raise SimulationError(f"plant returned non-finite outputs ({bad})")
            noise_vx, noise_omega = draws[k]
            y0, y1 = truth[0] + noise_vx, truth[2] + noise_omega
            t0 = perf()
            x_hat = np.asarray(est.make_step(np.array((y0, y1)), u_prev), dtype=float)
            t1 = perf()
            meas = {"vx": y0, "omega": y1, "X": truth[3], "Y": truth[4], "psi": truth[5]}
            ref = np.asarray(ref_src.make_step(t, meas, preview), dtype=float)
            rows_in = ref if select is None else select(ref)
            t2 = perf()
            u = np.asarray(ctrl.make_step(x_hat, rows_in), dtype=float)
            t3 = perf()
            r0 = ref[0, refs_at].tolist() if refs_at is not None else (math.nan, math.nan)
            row = (t, *truth, y0, y1, *x_hat.tolist(), *r0, *u.tolist(), t3 - t2, t1 - t0)
            rows.append(row)
            infos.append((dict(est.info), dict(ctrl.info), dict(ref_src.info)))
            if done is not None and done(k, row):
                break
            plant.do_step(t, step, u)
            u_prev = u
            if deadline is not None and perf() > deadline:
                raise SimulationError(f"run exceeded its time limit of {time_limit:g} s")
    except Exception as exc:
        reason = str(exc) if isinstance(exc, SimulationError) else f"{type(exc).__name__}: {exc}"
        # row k is kept when it was recorded before the failure
        raise RunAborted(f"{reason} (step {k}, t={k * step:.3f} s)", _trace(rows, infos)) from exc
    return _trace(rows, infos)


def _trace(rows: list[tuple[float, ...]], infos: list[tuple[dict[str, float], ...]]) -> Trace:
    """The trace of the recorded rows: the fixed columns, then every info key in the order first seen (NaN in
    the rows where its block did not report it)."""
    cols = np.array(rows, dtype=float).reshape(len(rows), len(COLUMNS))
    data = {name: cols[:, i] for i, name in enumerate(COLUMNS)}
    info_cols: dict[str, np.ndarray] = {}
    for k, step_infos in enumerate(infos):
        for info in step_infos:
            for key, value in info.items():
                col = info_cols.get(key)
                if col is None:
                    col = info_cols[key] = np.full(len(rows), np.nan)
                col[k] = value
    data.update(info_cols)
    return Trace(data)
