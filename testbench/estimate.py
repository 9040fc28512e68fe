"""`testbench estimate LOG ... --estimator NAME`: an estimator block run over recordings, without a plant.

Each recording is read as the settings' `data:` block says (`testbench.logs`) and played through the bench's
own master (`simulate`): a `LogPlant` whose outputs are the recording's states at each step, the `replay`
reference and the open-loop controller, which apply the recording's inputs. So the estimator gets exactly what
it gets in a run (y_k = the log's [vx, omega], u_k-1 = the log's inputs) and the result is a run folder:
`OUT/<recording>/trace.csv` (`time` on the recording's clock: seconds from its first whole second; `vx`, `vy`,
`omega`: the log's; `vx_hat` ...: the estimate), `metrics.json`
(`rmse_vx_hat`, `rmse_omega_hat` against the log's measurements, `rmse_vy_hat` against its vy: measured, or
where not measured the RTS smoother's reconstruction, `testbench.estimator.smoother`; on the recording's
segments, inside the vehicle envelope: `judged_steps` of them), `summary.json` and
`index.html`, which `testbench export` and the report read as any run's.
"""
from __future__ import annotations

import hashlib
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from testbench.atomic import write_text
from testbench.blocks import BlockContext, resolve
from testbench.columns import counted, declared
from testbench.controller.openloop import OpenLoop
from testbench.errors import InputError
from testbench.logs import Recording
from testbench.metrics import compute_metrics
from testbench.reference.replay import Replay
from testbench.results import RunResult, Status
from testbench.simulator import Loop, RunAborted, simulate
from testbench.trace import Trace
from testbench.version import VERSION
from testbench.vehicle import Vehicle


class LogPlant:
    """A recording as the master's plant: its states at step k are the outputs, the inputs are ignored."""

    def __init__(self, states: np.ndarray):
        self._states = states
        self._k = 0

    def reset(self, initial: Mapping[str, float] | None = None) -> None:
        self._k = 0

    def do_step(self, t: float, h: float, u: np.ndarray) -> None:
        self._k = min(self._k + 1, len(self._states) - 1)

    def outputs(self) -> dict[str, float]:
        vx, vy, omega = self._states[self._k].tolist()
        return {"vx": vx, "vy": vy, "omega": omega, "X": np.nan, "Y": np.nan, "psi": np.nan}

    def close(self) -> None:
        pass


def recording_states(rec: Recording, data: Any) -> np.ndarray:
    """[vx, vy, omega] per step; vy where not measured: the smoother's reconstruction over each segment (NaN
    outside the segments would stop the run: there the estimator's vy is not judged, so 0 holds the place)."""
    from testbench.identify.logs import smooth_recording

    states = rec.states()
    if rec.measures_vy:
        return states
    means, _, _ = smooth_recording(rec, data)
    vy = np.zeros(len(states))
    for (a, b), mean in zip(rec.segments, means):
        vy[a:b] = mean[:, 1]
    states[:, 1] = vy
    return states


def estimate_recording(rec: Recording, data: Any, estimator: Mapping[str, Any], context: BlockContext,
                       seed: int = 0) -> RunResult:
    """One recording through the estimator: the run's result (trace, metrics, provenance)."""
    states = recording_states(rec, data)
    block = resolve("estimator", str(estimator["type"]), "estimator")(estimator, context)
    loop = Loop(plant=LogPlant(states), reference=Replay(rec, 0, rec.step), estimator=block, controller=OpenLoop(),
                noise_std={}, open_loop=True)
    started = time.perf_counter()
    error = None
    try:
        trace = simulate(loop, len(rec.time), rec.step, np.random.default_rng([seed, 0]), seed=seed)
    except RunAborted as exc:
        trace, error = exc.trace, str(exc)
    wall = time.perf_counter() - started
    # on the recording's clock (seconds from its first whole second), so the trace lines up with the log
    trace = Trace({**{c: trace[c] for c in trace.columns}, "time": rec.time[:len(trace)]})
    judged = np.zeros(len(trace), dtype=bool)  # the segments: inside the envelope, where an estimate is judged
    for a, b in rec.segments:
        judged[a:b] = True
    metrics = compute_metrics(trace.select(judged) if judged.any() else trace, step=context.step,
                              vehicle=context.vehicle, flags=counted(declared([block])))
    metrics["judged_steps"] = int(judged.sum())
    reported = getattr(block, "metrics", None)
    if callable(reported):
        metrics.update(reported(trace, 0.0))
    metrics.update(wall_time_s=wall, realtime_factor=len(trace) * rec.step / wall if wall > 0 else float("nan"))
    provenance = {"testbench_version": VERSION, "seed": seed,
                  "logs": [{"file": str(f), "sha256": hashlib.sha256(f.read_bytes()).hexdigest()} for f in rec.files],
                  "recording": rec.describe(),
                  "model": {"file": str(context.model_path) if context.model_path else None},
                  "settings": {"estimator": dict(estimator)}}
    meta = {"description": f"{estimator['type']} over the recording {rec.name}", "tags": ["logs", "estimate"],
            "group": None, "plant": "log", "reference": "replay", "estimator": str(estimator["type"]),
            "controller": "open-loop", "duration": len(rec.time) * rec.step, "step": rec.step, "seed": seed,
            "criteria": {}, "sweep": None, "provenance": provenance}
    return RunResult(_safe(rec.name), Status.ERROR if error else Status.PASSED, error, metrics, [], meta, trace=trace)


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def estimate_main(logs: Sequence[str], estimator: Mapping[str, Any], settings_file: str | None, out: Path,
                  model: str | None, seed: int) -> list[RunResult]:
    """`testbench estimate`: every recording through the estimator, results into `out` (a run folder each,
    summary.json, index.html)."""
    from testbench.identify.logs import recording_files
    from testbench.identify.recordings import DataSettings
    from testbench.identify.settings import IdentifySettings
    from testbench.logs import read_recording
    from testbench.report.suite import write_report
    from testbench.run import write_result

    settings = IdentifySettings.load(settings_file) if settings_file else None
    data = DataSettings.from_mapping({**((settings.data or {}) if settings else {}), "logs": [[p] for p in logs]})
    fmt = data.log_format()
    envelope = Vehicle.from_mapping(getattr(settings, "vehicle", None))
    context = BlockContext(step=float(getattr(settings, "step", None) or BlockContext().step),
                           model_path=Path(model).resolve() if model else None, seed=seed, vehicle=envelope)
    results, texts = [], []
    for k, entry in enumerate(data.logs):
        files = recording_files(entry, Path.cwd())
        rec = read_recording(files, fmt, context.step, envelope, name=f"{k + 1}_{Path(entry[0]).name.split('.')[0]}")
        if not rec.segments and not rec.measures_vy:
            raise InputError("no segment inside the vehicle envelope to reconstruct vy on", file=str(files[0]))
        result = estimate_recording(rec, data, estimator, context, seed)
        results.append(result)
        texts.append(write_result(result, out))
    write_text(out / "summary.json", "[\n" + ",\n".join(t.rstrip("\n") for t in texts) + "\n]\n")
    write_report(out)
    return results
